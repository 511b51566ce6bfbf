"""A sweep's results folder read back for a report, checked before use: the table
against the size and CRC-32 the manifest records, then against the schema a sweep
writes and the row and status counts the manifest claims."""

from __future__ import annotations

import zlib
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from cpod.models import MODEL_NAMES
from cpod.output_folder import CSV, MANIFEST, PARQUET, read_manifest
from cpod.sim.codes import STATUS_NAMES
from cpod.sweep.initial_conditions import input_columns
from cpod.sweep.tables import SCHEMA as STRIDES_SCHEMA
from cpod.sweep.tables import SCHEMAS, STRING_COLUMNS


class ReportError(ValueError):
    """A results folder that cannot be reported on (one line for the user)."""


# Never null in a sweep's table (the outputs are, where a stride did not get that far).
NOT_NULL = (
    *(name for kind in MODEL_NAMES for name in input_columns(kind)),
    "toe_to_rolling",
    *STRING_COLUMNS,
)
# What Fig. 2 needs of the manifest's config to simulate a stride again as the sweep did.
CONFIG_FIELDS = {
    "model": {
        "kind": (str,),
        "touchdown_angle": (str,),
        "fall_height": (int, float),
        "t_max": (int, float),
    },
    "solver": {"integrator": (str,), "rtol": (int, float), "atol": (int, float)},
}


def _read_manifest(results_dir: Path) -> dict:
    path = results_dir / MANIFEST
    if not path.exists():
        raise ReportError(f"{results_dir}: no {MANIFEST} (run cpod sweep first)")
    manifest = read_manifest(results_dir)
    if manifest is None:
        raise ReportError(f"{path}: not a whole cpod sweep manifest")
    config = manifest["config"]
    for section, fields in CONFIG_FIELDS.items():
        values = config.get(section)
        for key, types in fields.items():
            value = values.get(key) if isinstance(values, dict) else None
            if not isinstance(value, types) or isinstance(value, bool):
                raise ReportError(f"{path}: the config has no valid {section}.{key}")
    if config["model"]["kind"] not in MODEL_NAMES:
        raise ReportError(f"{path}: the config has no valid model.kind")
    return manifest


def model_kind(manifest: dict) -> str:
    """The model a (checked) manifest's sweep ran: 'cpod' or 'slip'."""
    return manifest["config"]["model"]["kind"]


def _read_checked(path: Path, record: dict, schema: pa.Schema = STRIDES_SCHEMA) -> pa.Table:
    """The table in ``path`` if its bytes are, to the byte, those the manifest records
    (the size and CRC-32 of file_record); parsed from the bytes checked, so that a file
    replaced meanwhile cannot slip in."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ReportError(f"{path}: cannot be read: {error.strerror}") from None
    problem = None
    if len(data) != record["bytes"]:
        problem = f"{len(data)} bytes where the manifest records {record['bytes']}"
    elif (crc := f"{zlib.crc32(data):08x}") != record["crc32"]:
        problem = f"CRC-32 {crc} where the manifest records {record['crc32']}"
    if problem:
        raise ReportError(f"{path}: {problem}: damaged or changed since the sweep wrote it")
    try:
        if path.name == PARQUET:
            return pq.read_table(pa.BufferReader(data))
        return pa_csv.read_csv(
            pa.BufferReader(data),
            convert_options=pa_csv.ConvertOptions(
                column_types=schema,
                null_values=[""],
                true_values=["true"],
                false_values=["false"],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except Exception as error:  # pyarrow raises many kinds
        raise ReportError(f"{path}: cannot be read: {error}".splitlines()[0]) from None


def _check_schema(path: Path, table: pa.Table, schema: pa.Schema = STRIDES_SCHEMA) -> pa.Table:
    """The table as ``schema`` (dictionary-encoded strings decoded), or refused."""
    names = table.column_names
    if names != schema.names:
        missing = [n for n in schema.names if n not in names]
        extra = [n for n in names if n not in schema.names]
        what = (
            f"has no {missing[0]!r} column"
            if missing
            else f"has an unknown column {extra[0]!r}"
            if extra
            else "has its columns in another order"
        )
        raise ReportError(f"{path}: the table {what}")
    for field in schema:
        found = table.schema.field(field.name).type
        if pa.types.is_dictionary(found):
            found = found.value_type
        if found != field.type:
            raise ReportError(f"{path}: column {field.name!r} is {found}, not {field.type}")
        if field.name in NOT_NULL and table[field.name].null_count:
            raise ReportError(f"{path}: column {field.name!r} has empty values")
    return table.cast(schema)


def _check_rows(path: Path, strides: pd.DataFrame, manifest: dict) -> None:
    if len(strides) != manifest["n_strides"]:
        raise ReportError(
            f"{path}: {len(strides)} strides where the manifest records {manifest['n_strides']}"
        )
    counts = strides["status"].value_counts().to_dict()
    unknown = sorted(set(counts) - set(STATUS_NAMES))
    if unknown:
        raise ReportError(f"{path}: unknown status {unknown[0]!r}")
    claimed = {status: n for status, n in manifest["status_counts"].items() if n}
    for status in sorted(set(counts) | set(claimed)):
        if counts.get(status, 0) == claimed.get(status, 0):
            continue
        raise ReportError(
            f"{path}: {counts.get(status, 0)} strides of status {status!r} where the "
            f"manifest records {claimed.get(status, 0)}"
        )


def load_results(results_dir: Path) -> tuple[pd.DataFrame, dict]:
    """A sweep's strides (strides.parquet, else strides.csv) and its manifest, each
    checked (see the module docstring); ReportError names the file and the problem."""
    if not results_dir.is_dir():
        raise ReportError(f"{results_dir}: no such folder")
    path = next((results_dir / n for n in (PARQUET, CSV) if (results_dir / n).exists()), None)
    if path is None:
        raise ReportError(f"{results_dir}: no {PARQUET} or {CSV} (run cpod sweep first)")
    manifest = _read_manifest(results_dir)
    schema = SCHEMAS[model_kind(manifest), int("run" in manifest["config"])]
    table = _check_schema(path, _read_checked(path, manifest["outputs"][path.name], schema), schema)
    strides = table.to_pandas()
    _check_rows(path, strides, manifest)
    return strides, manifest
