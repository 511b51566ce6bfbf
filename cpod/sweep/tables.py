"""The results table (a chunk's kernel output rows as an Arrow table), and the files a
sweep writes of it in row order, strides.parquet and strides.csv.  Row order alone
decides their bytes: CSV is formatted row by row, Parquet gets ROW_GROUP_ROWS-row groups."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from cpod.models import MODEL_NAMES, model_module
from cpod.output_folder import CSV, PARQUET, file_record, temporary_path
from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sim.stride import stride_message
from cpod.sweep.initial_conditions import input_columns

LEDGER_COLUMNS = codes.LEDGER_COLUMNS
_FLOATS = ("E0", "E1", "PE", "apex_height_next", "apex_speed_next", "t_stance", *LEDGER_COLUMNS)
FLOAT_OUTPUTS = {name: getattr(codes, name.upper()) for name in _FLOATS}  # name: codes' column
STRING_COLUMNS = ("status", "phases", "stride_class", "message")


RUN_COLUMNS = ("n_ok", "final_status", "final_height", "final_speed")  # a sweep of runs'


def result_columns(kind: str, run: bool = False) -> tuple[str, ...]:
    """The columns of a results table of model ``kind`` ('cpod' or 'slip'); a sweep of
    runs adds RUN_COLUMNS (the other columns then describe each run's first stride)."""
    labels = ("status", "phases", "stride_class")
    strides = (*input_columns(kind), "toe_to_rolling", *labels, *FLOAT_OUTPUTS, "message")
    return (*strides, *RUN_COLUMNS) if run else strides


def schema_for(kind: str, run: bool = False) -> pa.Schema:
    """The results table's schema for model ``kind`` (of runs: ``run``)."""
    strings = (*STRING_COLUMNS, "final_status")
    types = {name: pa.string() for name in strings} | {"toe_to_rolling": pa.bool_()}
    types["n_ok"] = pa.int64()
    columns = result_columns(kind, run)
    return pa.schema([(name, types.get(name, pa.float64())) for name in columns])


RESULT_COLUMNS = result_columns("cpod")
SCHEMA = schema_for("cpod")
SCHEMAS = {(kind, run): schema_for(kind, run) for kind in MODEL_NAMES for run in (0, 1)}
ROW_GROUP_ROWS = 16_384  # rows per Parquet row group
# Raise when the tables' bytes change (columns, Parquet settings): results are recomputed.
TABLES_VERSION = 5


def _floats(values: np.ndarray) -> pa.Array:
    """A float column; NaN (a value the stride did not reach) is null: an empty CSV field."""
    return pa.array(values, pa.float64(), mask=np.isnan(values))


def _labels(keys: np.ndarray, label) -> pa.Array:
    """A string column from integer keys, calling ``label(key)`` once per distinct key."""
    uniques, index = np.unique(keys, return_inverse=True)
    texts = pa.array([label(int(key)) for key in uniques], pa.string())
    return texts.take(pa.array(index.astype(np.int32).ravel()))


def results_table(
    inputs: np.ndarray, out: np.ndarray, options: StrideOptions, runs: np.ndarray | None = None
) -> pa.Table:
    """The results table (schema_for) of strides ``inputs`` (rows of input_columns) whose
    kernel output rows are ``out`` (cpod.sim.codes' columns); with ``runs``, the runs'
    summaries (cpod.sim.run_kernel's RUN_* columns) too."""
    n = len(inputs)
    status = out[:, codes.STATUS].astype(np.int64)
    phases = out[:, codes.PHASES].astype(np.int64)
    # A solver failure's message names its time: one key per failed row.
    message_keys = np.where(status == codes.ERROR, -1 - np.arange(n), status)

    model = model_module(options.model)

    def phase_names(k: int) -> str:
        return codes.decode_phases(k, model.PHASE_NAMES)

    def stride_class(k: int) -> str:
        return model.stride_class(phase_names(k)) if k >= 0 else ""

    def message(k: int) -> str:
        if k < 0:
            return stride_message(out[-1 - k], options)
        row = np.zeros(codes.N_OUT)
        row[codes.STATUS] = k
        return stride_message(row, options)

    columns = [
        *(_floats(inputs[:, j]) for j in range(inputs.shape[1])),
        pa.array(np.full(n, options.toe_to_rolling, dtype=bool)),
        _labels(status, lambda k: codes.STATUS_NAMES[k]),
        _labels(phases, phase_names),
        _labels(np.where(status == codes.OK, phases, -1), stride_class),
        *(_floats(out[:, code]) for code in FLOAT_OUTPUTS.values()),
        _labels(message_keys, message),
    ]
    if runs is not None:
        from cpod.sim import run_kernel as rk

        final = runs[:, rk.RUN_STATUS].astype(np.int64)
        columns += [
            pa.array(runs[:, rk.RUN_N_OK].astype(np.int64)),
            _labels(final, lambda k: codes.STATUS_NAMES[k]),
            _floats(runs[:, rk.RUN_HEIGHT]),
            _floats(runs[:, rk.RUN_SPEED]),
        ]
    return pa.Table.from_arrays(columns, schema=SCHEMAS[options.model, int(runs is not None)])


def failed_table(inputs: np.ndarray, options: StrideOptions, run: bool = False) -> pa.Table:
    """Rows for strides (runs) whose worker failed every time: status error, a message."""
    from cpod.sim import run_kernel as rk

    out = np.full((len(inputs), codes.N_OUT), np.nan)
    out[:, codes.STATUS] = codes.ERROR
    out[:, codes.ERR_CODE] = codes.ERR_WORKER_DIED
    out[:, [codes.PHASES, codes.ERR_TIME]] = 0.0
    runs = np.zeros((len(inputs), rk.N_RUN)) if run else None
    if run:  # none of the run reached an apex; it ended in the worker's failure
        runs[:, rk.RUN_STATUS] = codes.ERROR
        runs[:, rk.RUN_HEIGHT], runs[:, rk.RUN_SPEED] = inputs[:, 0], inputs[:, 1]
    return results_table(inputs, out, options, runs)


class TableWriter:
    """Writes tables of ``schema``, in row order, to temporary strides.parquet and .csv."""

    def __init__(self, folder: Path, schema: pa.Schema = SCHEMA) -> None:
        self.counts: dict[str, int] = {}
        self.paths = {PARQUET: temporary_path(folder, PARQUET), CSV: temporary_path(folder, CSV)}
        self._pending: list[pa.Table] = []
        self._held = 0
        # (OSFile: a local path, never read as a URI)
        self._files = {name: pa.OSFile(str(path), "wb") for name, path in self.paths.items()}
        self._parquet = pq.ParquetWriter(
            self._files[PARQUET],
            schema,
            compression="snappy",
            # (dictionaries and statistics where they help: the labels, the numbers)
            use_dictionary=list(STRING_COLUMNS),
            write_statistics=[n for n in schema.names if n not in STRING_COLUMNS],
        )
        self._csv = pa_csv.CSVWriter(self._files[CSV], schema)

    def write(self, table: pa.Table) -> None:
        """Append the rows of ``table`` (of the writer's schema)."""
        self._csv.write_table(table)
        for item in table.column("status").value_counts().to_pylist():
            self.counts[item["values"]] = self.counts.get(item["values"], 0) + item["counts"]
        self._pending.append(table)
        self._held += len(table)
        while self._held >= ROW_GROUP_ROWS:
            self._write_row_group(ROW_GROUP_ROWS)

    def _write_row_group(self, size: int) -> None:
        rows = pa.concat_tables(self._pending)
        # One array per column, so that Parquet's pages depend on the rows alone.
        block = rows.slice(0, size).combine_chunks()
        self._parquet.write_table(block, row_group_size=size)
        rest = rows.slice(size)
        self._pending, self._held = ([rest] if len(rest) else []), len(rest)

    def finish(self) -> tuple[dict[str, Path], dict[str, dict], dict[str, int]]:
        """Write the rest, close both files; returns their temporary paths, their records
        (output_folder.file_record) and the counts per status, sorted by name."""
        if self._held:
            self._write_row_group(self._held)
        self._close()
        records = {name: file_record(path) for name, path in self.paths.items()}
        return self.paths, records, {k: self.counts[k] for k in sorted(self.counts)}

    def _close(self) -> None:
        try:
            self._parquet.close()
            self._csv.close()
        finally:
            for file in self._files.values():
                file.close()

    def abort(self) -> None:
        """Close and remove both temporary files."""
        try:
            self._close()
        finally:
            for path in self.paths.values():
                path.unlink(missing_ok=True)
