"""Kernel output rows as the sweep's results table (strides.parquet / strides.csv).

Built as an Arrow table straight from the float rows (string columns from a handful
of distinct labels), for Parquet; the CSV text comes from the same rows and labels
through cpod.sweep.csv_rows, byte for byte what Arrow would write, at less cost.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sim.stride import stride_message
from cpod.sweep.csv_rows import FLOAT, LABEL, csv_field, csv_lines
from cpod.sweep.points import INPUT_COLUMNS, N_INPUT

RESULT_COLUMNS = (
    *INPUT_COLUMNS,
    "toe_to_rolling",
    "status",
    "phases",
    "stride_class",
    "E0",
    "E1",
    "PE",
    "apex_height_next",
    "apex_speed_next",
    "t_stance",
    "message",
)
_FLOAT_OUTPUTS = {
    "E0": codes.E0,
    "E1": codes.E1,
    "PE": codes.PE,
    "apex_height_next": codes.APEX_HEIGHT_NEXT,
    "apex_speed_next": codes.APEX_SPEED_NEXT,
    "t_stance": codes.T_STANCE,
}
STRING_COLUMNS = ("status", "phases", "stride_class", "message")
# A stored row: the inputs, then the kernel outputs the table is made of (the rest of
# the kernel's row, touchdown and liftoff states, is not in the table: not sent from
# the workers nor stored in chunk files, a third of the size).
ROW_OUTPUTS = (
    codes.STATUS,
    codes.PHASES,
    *_FLOAT_OUTPUTS.values(),
    codes.ERR_CODE,
    codes.ERR_TIME,
)
N_ROW = N_INPUT + len(ROW_OUTPUTS)
ROW_COLUMN = {code: N_INPUT + i for i, code in enumerate(ROW_OUTPUTS)}  # kernel column -> row
ROW_LAYOUT = (*INPUT_COLUMNS, *(f"out[{code}]" for code in ROW_OUTPUTS))  # for resume checks


def stored_rows(inputs: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Stored rows from the strides' inputs and the kernel's full output rows."""
    rows = np.empty((len(inputs), N_ROW))
    rows[:, :N_INPUT] = inputs
    rows[:, N_INPUT:] = out[:, ROW_OUTPUTS]
    return rows


def kernel_row(row: np.ndarray) -> np.ndarray:
    """A stored row's outputs back in the kernel's layout (NaN where not stored)."""
    out = np.full(codes.N_OUT, np.nan)
    out[list(ROW_OUTPUTS)] = row[N_INPUT:]
    return out


SCHEMA = pa.schema(
    [
        pa.field(
            name,
            pa.string()
            if name in STRING_COLUMNS
            else pa.bool_()
            if name == "toe_to_rolling"
            else pa.float64(),
        )
        for name in RESULT_COLUMNS
    ]
)


# strides_table's schema: SCHEMA with the string columns dictionary-encoded.
ENCODED_SCHEMA = pa.schema(
    [
        pa.field(f.name, pa.dictionary(pa.int32(), pa.string())) if f.name in STRING_COLUMNS else f
        for f in SCHEMA
    ]
)


def _floats(values: np.ndarray) -> pa.Array:
    """A float column; NaN (a value the stride did not reach) is stored as null, an
    empty field in the CSV.  The values are not copied (they stay under the nulls,
    which no reader sees), and the validity bitmap is numpy's: several times quicker
    than Arrow's own conversion, which looks at each value in turn."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    missing = np.isnan(values)
    n_missing = int(np.count_nonzero(missing))
    if not n_missing:
        return pa.Array.from_buffers(pa.float64(), len(values), [None, pa.py_buffer(values)])
    valid = np.packbits(~missing, bitorder="little")
    buffers = [pa.py_buffer(valid), pa.py_buffer(values)]
    return pa.Array.from_buffers(pa.float64(), len(values), buffers, null_count=n_missing)


# Arrow arrays made from their buffers, as _floats: pa.array() would import pandas
# (to look for pandas objects), a third of a second of CPU in the parent while the
# workers compute, and an import that swallows an interrupt (a SIGTERM then lost).


def _flags(values: np.ndarray) -> pa.Array:
    """A boolean column."""
    bits = np.packbits(np.asarray(values, dtype=bool), bitorder="little")
    return pa.Array.from_buffers(pa.bool_(), len(values), [None, pa.py_buffer(bits)])


def _indices(index: np.ndarray) -> pa.Array:
    """Dictionary indices (int32)."""
    index = np.ascontiguousarray(index, dtype=np.int32)
    return pa.Array.from_buffers(pa.int32(), len(index), [None, pa.py_buffer(index)])


def _strings(texts: list[str]) -> pa.Array:
    """A string column."""
    encoded = [text.encode() for text in texts]
    offsets = np.zeros(len(encoded) + 1, np.int32)
    np.cumsum([len(text) for text in encoded], out=offsets[1:])
    buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]
    return pa.Array.from_buffers(pa.string(), len(encoded), buffers)


def _label_keys(keys: np.ndarray, label) -> tuple[np.ndarray, list[str]]:
    """(index of each row's label, the distinct labels, in key order) from integer
    keys, calling ``label`` once per distinct key."""
    keys = keys.astype(np.int64).ravel()
    if not len(keys):
        return np.zeros(0, np.int32), []
    low = int(keys.min())
    span = int(keys.max()) - low + 1
    if span <= 4 * len(keys) + 64:  # keys in a small range (always, here): count, no sort
        present = np.bincount(keys - low, minlength=span) > 0
        uniques = np.flatnonzero(present) + low
        inverse = (np.cumsum(present) - 1)[keys - low]
    else:
        uniques, inverse = np.unique(keys, return_inverse=True)
    # Distinct keys may share a text (two solver failures at the same time): one
    # entry per text, else Parquet's dictionary page would repeat them (and Arrow then
    # writes part of that page from uninitialised memory).
    distinct: dict[str, int] = {}
    remap = np.array([distinct.setdefault(label(int(u)), len(distinct)) for u in uniques])
    return remap.astype(np.int32)[inverse], list(distinct)


def row_labels(rows: np.ndarray, options: StrideOptions) -> dict[str, tuple[np.ndarray, list]]:
    """The string columns of stored rows, each as (label index per row, labels)."""
    status = rows[:, ROW_COLUMN[codes.STATUS]].astype(np.int64)
    phases = rows[:, ROW_COLUMN[codes.PHASES]].astype(np.int64)
    # The message depends on the status alone, but for solver failures (their time).
    error = status == codes.ERROR
    message_key = np.where(error, -1 - np.arange(len(rows)), status)
    return {
        "status": _label_keys(status, lambda k: codes.STATUS_NAMES[k]),
        "phases": _label_keys(phases, codes.decode_phases),
        "stride_class": _label_keys(
            np.where(status == codes.OK, phases, -1),
            lambda k: codes.stride_class(codes.decode_phases(k)) if k >= 0 else "",
        ),
        "message": _label_keys(
            message_key,
            lambda k: stride_message(
                kernel_row(rows[-1 - k] if k < 0 else _row_of(rows, status, k)), options
            ),
        ),
    }


def strides_table(rows: np.ndarray, options: StrideOptions, labels: dict | None = None) -> pa.Table:
    """The results table (SCHEMA) of stored rows (inputs + kernel output), in order;
    ``labels`` from row_labels, if already made.  The string columns are
    dictionary-encoded (what Parquet stores anyway); ``.cast(SCHEMA)`` gives plain
    strings."""
    labels = row_labels(rows, options) if labels is None else labels
    columns: dict[str, pa.Array] = {
        name: _floats(rows[:, j]) for j, name in enumerate(INPUT_COLUMNS)
    }
    columns["toe_to_rolling"] = _flags(np.full(len(rows), options.toe_to_rolling))
    for name, (index, names) in labels.items():
        columns[name] = pa.DictionaryArray.from_arrays(_indices(index), _strings(names))
    for name, column in _FLOAT_OUTPUTS.items():
        columns[name] = _floats(rows[:, ROW_COLUMN[column]])
    return pa.table([columns[name] for name in RESULT_COLUMNS], schema=ENCODED_SCHEMA)


def strides_csv(rows: np.ndarray, options: StrideOptions, labels: dict | None = None) -> memoryview:
    """The strides.csv lines (no header) of stored rows, byte for byte what Arrow's
    CSV writer makes of strides_table(rows) (quoting style "needed"), as a buffer."""
    labels = row_labels(rows, options) if labels is None else labels
    rendered = [b"true" if options.toe_to_rolling else b"false"]
    ids = np.zeros((len(rows), 1 + len(labels)), np.int64)
    label_column = {"toe_to_rolling": 0}
    for j, (name, (index, names)) in enumerate(labels.items(), start=1):
        ids[:, j] = index + len(rendered)
        rendered.extend(csv_field(text) for text in names)
        label_column[name] = j
    float_column = dict(zip(INPUT_COLUMNS, range(N_INPUT), strict=True))
    float_column.update({name: ROW_COLUMN[code] for name, code in _FLOAT_OUTPUTS.items()})
    layout = [
        (FLOAT, float_column[name]) if name in float_column else (LABEL, label_column[name])
        for name in RESULT_COLUMNS
    ]
    return csv_lines(rows, layout, ids, rendered)


def csv_header() -> bytes:
    """The header line of strides.csv, as Arrow writes it (the names quoted)."""
    return b",".join(csv_field(name) for name in RESULT_COLUMNS) + b"\n"


def _row_of(rows: np.ndarray, status: np.ndarray, k: int) -> np.ndarray:
    return rows[int(np.flatnonzero(status == k)[0])]
