"""Kernel output rows as the sweep's results table (strides.parquet / strides.csv).

Built as an Arrow table straight from the float rows (string columns from a handful
of distinct labels), so writing the results costs little beside simulating them.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sim.stride import stride_message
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
N_ROW = N_INPUT + codes.N_OUT  # a stored row: the inputs, then the kernel's output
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


def _floats(values: np.ndarray) -> pa.Array:
    """A float column; NaN (a value the stride did not reach) is stored as null, an
    empty field in the CSV."""
    return pa.array(np.ascontiguousarray(values), from_pandas=True)


def _labelled(keys: np.ndarray, label) -> pa.Array:
    """A string column from integer keys, calling ``label`` once per distinct key."""
    uniques, inverse = np.unique(keys, return_inverse=True)
    labels = pa.array([label(int(u)) for u in uniques], type=pa.string())
    indices = pa.array(inverse.astype(np.int32).ravel())
    return pa.DictionaryArray.from_arrays(indices, labels).dictionary_decode()


def strides_table(rows: np.ndarray, options: StrideOptions) -> pa.Table:
    """The results table (SCHEMA) of stored rows (inputs + kernel output), in order."""
    out = rows[:, N_INPUT:]
    columns: dict[str, pa.Array] = {
        name: _floats(rows[:, j]) for j, name in enumerate(INPUT_COLUMNS)
    }
    columns["toe_to_rolling"] = pa.array(np.full(len(rows), options.toe_to_rolling))
    status = out[:, codes.STATUS].astype(np.int64)
    phases = out[:, codes.PHASES].astype(np.int64)
    columns["status"] = _labelled(status, lambda k: codes.STATUS_NAMES[k])
    columns["phases"] = _labelled(phases, codes.decode_phases)
    columns["stride_class"] = _labelled(
        np.where(status == codes.OK, phases, -1),
        lambda k: codes.stride_class(codes.decode_phases(k)) if k >= 0 else "",
    )
    for name, column in _FLOAT_OUTPUTS.items():
        columns[name] = _floats(out[:, column])
    # The message depends on the status alone, but for solver failures (their time).
    error = status == codes.ERROR
    message_key = np.where(error, -1 - np.arange(len(rows)), status)
    columns["message"] = _labelled(
        message_key,
        lambda k: stride_message(out[-1 - k] if k < 0 else _row_of(out, status, k), options),
    )
    return pa.table([columns[name] for name in RESULT_COLUMNS], schema=SCHEMA)


def _row_of(out: np.ndarray, status: np.ndarray, k: int) -> np.ndarray:
    return out[int(np.flatnonzero(status == k)[0])]
