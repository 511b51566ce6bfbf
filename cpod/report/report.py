"""cpod report: Table 2, Fig. 3 and Fig. 2 rebuilt from a sweep's results folder.

What is read is checked before it is used: the table against the size and CRC-32
the sweep's manifest records, then against the schema a sweep writes and the row
and status counts the manifest claims.  What is written goes only where it replaces
nothing but files an earlier report wrote (those its folder's report.json names).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from cpod.report.fig3 import save_fig3
from cpod.report.representative import representative_stride, save_fig2
from cpod.report.table2 import ledger_table, split_by, status_counts, table2, table2_markdown
from cpod.sim.codes import STATUS_NAMES
from cpod.sweep.config import IC_NAMES
from cpod.sweep.folder import (
    CSV,
    MANIFEST,
    PARQUET,
    REPORT_RECORD,
    FolderLock,
    FolderRefused,
    inside_chunks,
    is_plain_file,
    read_manifest,
    read_report_record,
    write_atomic,
    write_report_record,
)
from cpod.sweep.initial_conditions import input_columns
from cpod.sweep.tables import SCHEMA as STRIDES_SCHEMA
from cpod.sweep.tables import SCHEMAS, STRING_COLUMNS


class ReportError(ValueError):
    """A results folder that cannot be reported on (one line for the user)."""


@dataclass(frozen=True)
class Report:
    """What make_report made: from which folder, into which, the files, Table 2."""

    results_dir: Path
    out_dir: Path
    files: list[Path]
    markdown: str


# Never null in a sweep's table (the outputs are, where a stride did not get that far).
NOT_NULL = (*input_columns("cpod"), *input_columns("slip"), "toe_to_rolling", *STRING_COLUMNS)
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


# --- reading a results folder ----------------------------------------------------------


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
    if config["model"]["kind"] not in SCHEMAS:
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
    schema = SCHEMAS[model_kind(manifest)]
    table = _check_schema(path, _read_checked(path, manifest["outputs"][path.name], schema), schema)
    strides = table.to_pandas()
    _check_rows(path, strides, manifest)
    return strides, manifest


# --- writing a report -----------------------------------------------------------------


def _check_ownership(out_dir: Path, names: list[str]) -> list[str]:
    """What ``out_dir``'s report.json records; refuses if writing ``names`` there would
    replace a file that no report of cpod's wrote."""
    record_path = out_dir / REPORT_RECORD
    recorded = read_report_record(out_dir)
    if recorded is None and (record_path.exists() or record_path.is_symlink()):
        raise ReportError(f"{record_path}: not a cpod report record; move it away or use --out")
    recorded = recorded or []
    removed = ["fig2.png"] if "fig2.png" in recorded and "fig2.png" not in names else []
    for name in [*names, *removed]:  # (an earlier report's Fig. 2 may be removed)
        path = out_dir / name
        if not (path.exists() or path.is_symlink()):
            continue
        if name not in recorded:
            raise ReportError(
                f"{path}: not written by cpod report (not in {REPORT_RECORD}); "
                "move it away or use --out"
            )
        if not is_plain_file(path):  # (cpod writes no folders or links)
            raise ReportError(f"{path}: not a plain file, where the report writes one")
    return recorded


def make_report(
    results_dir: Path, out_dir: Path | None = None, by: str | None = None, groups: bool = False
) -> Report:
    """Write Table 2, the status counts, the energy ledger, Fig. 3 and Fig. 2 of one
    results folder (for a SLIP sweep, Table 2 has the one group ``all``).

    The files are table2.csv, table2.md (with the counts and the ledger),
    status_counts.csv, ledger.csv, fig3.png and fig2.png (Fig. 2 only if the sweep
    has an ok stride); with ``by``, the same names with ``-by-<by>``, and no Fig. 2.
    Their names are added to ``out_dir``'s report.json before they are written.

    Parameters
    ----------
    results_dir : Path
        A sweep's results folder: manifest.json and strides.parquet (or, without
        it, strides.csv), each checked before use (see load_results).
    out_dir : Path, optional
        Where to write, made if missing; by default ``results_dir``.  Any file the
        report replaces there must be one an earlier report wrote (in report.json).
    by : str, optional
        A parameter of the sweep's model that the sweep varies: the tables and
        Fig. 3 are split by its values.
    groups : bool
        Fig. 3 gets a series for each stride group too.

    Returns
    -------
    Report
        The folders, the files written (in the order written) and Table 2 as Markdown.

    Raises
    ------
    ReportError
        One line naming the file and the problem, before anything is written: the
        folder has no results or they fail a check, ``by`` is not a swept parameter,
        ``out_dir`` cannot be written, or a file there is not a report's.
    """
    out_dir = results_dir if out_dir is None else out_dir
    if inside_chunks(Path(os.path.realpath(out_dir))):
        raise ReportError(f"{out_dir}: is inside the chunks folder of a sweep")
    # The results are read, and the report written, with no sweep writing them.
    results_lock = FolderLock(results_dir)
    try:
        if read_manifest(results_dir) is not None:  # (a folder of cpod's results)
            results_lock.acquire(required=False)  # (none where cpod may only read them)
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    try:
        return _report_locked(results_dir, out_dir, by, groups)
    finally:
        results_lock.release()


def _report_locked(results_dir: Path, out_dir: Path, by: str | None, groups: bool) -> Report:
    strides, manifest = load_results(results_dir)
    params = input_columns(model_kind(manifest))[len(IC_NAMES) :]
    if by is not None and by not in params:
        model = f"the sweep's model ({model_kind(manifest)})"
        raise ReportError(f"--by {by}: must be a parameter of {model}: {', '.join(params)}")
    values = strides[by].unique() if by is not None else ()
    if by is not None and len(values) < 2:
        every = f" (every stride has {by} = {values[0]:g})" if len(values) else ""
        raise ReportError(f"--by {by}: not swept in {results_dir}{every}")
    suffix = "" if by is None else f"-by-{by}"
    names = [
        f"table2{suffix}.csv",
        f"status_counts{suffix}.csv",
        f"ledger{suffix}.csv",
        f"table2{suffix}.md",
    ]
    names.append(f"fig3{suffix}.png")
    with_fig2 = by is None and representative_stride(strides) is not None
    if with_fig2:
        names.append("fig2.png")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ReportError(f"{out_dir}: cannot write the report there: {error.strerror}") from None
    _check_ownership(out_dir, names)  # (before writing anything there, the lock included)
    lock = FolderLock(out_dir)  # (a sweep there would remove a report's temporary files)
    try:
        if os.path.realpath(out_dir) != os.path.realpath(results_dir):  # (else it is held)
            lock.acquire()
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    try:
        recorded = _check_ownership(out_dir, names)
        try:
            # Recorded first: a run killed midway leaves only files that report.json names.
            write_report_record(out_dir, names)
        except OSError as error:
            raise ReportError(f"{out_dir}: cannot write the report there: {error}") from None
        files, markdown = _write_report(strides, manifest, out_dir, by, groups, with_fig2)
        if not with_fig2 and by is None and "fig2.png" in recorded:
            # An earlier report's Fig. 2 would pass for a stride of these results.
            (out_dir / "fig2.png").unlink(missing_ok=True)
    finally:
        lock.release()
    return Report(results_dir, out_dir, files, markdown)


def _write_report(
    strides: pd.DataFrame, manifest: dict, out_dir: Path, by: str | None, groups: bool,
    with_fig2: bool,
) -> tuple[list[Path], str]:  # fmt: skip
    name = manifest.get("name", out_dir.name)
    kind = model_kind(manifest)
    suffix = "" if by is None else f"-by-{by}"
    title = f"Table 2 from {name}" if kind == "cpod" else f"PE of the SLIP sweep {name}"

    def tables(part: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
        return table2(part, kind), status_counts(part), ledger_table(part, kind)

    if by is None:
        table, counts, ledger = tables(strides)
        markdown = _markdown(table, counts, ledger, title)
    else:
        table = split_by(strides, by, lambda part: table2(part, kind))
        counts = split_by(strides, by, status_counts)
        ledger = split_by(strides, by, lambda part: ledger_table(part, kind))
        markdown = "".join(
            _markdown(*tables(part), f"{title}, {by} = {v:g}") + "\n"
            for v, part in strides.groupby(by, sort=True)
        )
    files = []
    frames = ((f"table2{suffix}", table), (f"status_counts{suffix}", counts))
    for stem, frame in (*frames, (f"ledger{suffix}", ledger)):
        text = frame.to_csv(index=False, lineterminator="\n")
        files.append(_write_text(out_dir / f"{stem}.csv", text))
    files.append(_write_text(out_dir / f"table2{suffix}.md", markdown))
    fig3 = out_dir / f"fig3{suffix}.png"
    files.append(save_fig3(strides, fig3, name, by=by, groups=groups and kind == "cpod"))
    if with_fig2:
        files.append(save_fig2(strides, manifest["config"], out_dir / "fig2.png")[0])
    return files, markdown


def _markdown(table: pd.DataFrame, counts: pd.DataFrame, ledger: pd.DataFrame, title: str) -> str:
    return table2_markdown(table, counts, title, ledger)


def make_reports(
    folders: Sequence[Path], out: Path | None = None, by: str | None = None, groups: bool = False
) -> list[Report]:
    """make_report for each results folder, into ``out`` if one folder is given, into
    ``out/<folder name>`` if several, into each folder itself without ``out``.

    Raises ReportError, before anything is written, if two of them would write into
    the same folder (the same folder given twice, or two of the same name with
    ``out``), as well as make_report's, folder by folder."""
    targets = [
        folder if out is None else out if len(folders) == 1 else out / folder.name
        for folder in folders
    ]
    seen: dict[Path, Path] = {}
    for folder, target in zip(folders, targets, strict=True):
        key = target.resolve()
        if key not in seen:
            seen[key] = folder
            continue
        first = seen[key]
        if first.resolve() == folder.resolve():
            raise ReportError(f"{folder}: given twice")
        raise ReportError(
            f"{first} and {folder}: both would be reported into {target}; "
            "report them one at a time, each with its own --out"
        )
    return [make_report(f, t, by=by, groups=groups) for f, t in zip(folders, targets, strict=True)]


def _write_text(path: Path, text: str) -> Path:
    write_atomic(path, lambda handle: handle.write(text.encode()))
    return path


def results_folders(root: Path = Path("results")) -> list[Path]:
    """Every folder under ``root`` that holds sweep results."""
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if (p / PARQUET).exists() or (p / CSV).exists())
