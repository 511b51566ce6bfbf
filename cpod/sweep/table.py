"""Kernel output rows as the sweep's results table (strides.parquet / strides.csv)."""

from __future__ import annotations

import numpy as np
import pandas as pd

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
N_ROW = N_INPUT + codes.N_OUT  # a stored row: the inputs, then the kernel's output


def _by_code(values: np.ndarray, label) -> pd.Categorical:
    """A categorical column from integer codes, labelling each distinct code once."""
    uniques, inverse = np.unique(values, return_inverse=True)
    labels = [label(int(u)) for u in uniques]
    categories = sorted(set(labels))
    position = {c: i for i, c in enumerate(categories)}
    return pd.Categorical.from_codes(
        np.array([position[x] for x in labels], dtype=np.int32)[inverse], categories
    )


def strides_frame(rows: np.ndarray, options: StrideOptions) -> pd.DataFrame:
    """The results table of stored rows (inputs + kernel output), in row order."""
    out = rows[:, N_INPUT:]
    data: dict[str, object] = {name: rows[:, j] for j, name in enumerate(INPUT_COLUMNS)}
    data["toe_to_rolling"] = np.full(len(rows), options.toe_to_rolling)
    status = out[:, codes.STATUS].astype(np.int64)
    data["status"] = _by_code(status, lambda k: codes.STATUS_NAMES[k])
    phases = out[:, codes.PHASES].astype(np.int64)
    data["phases"] = _by_code(phases, codes.decode_phases)
    ok_phases = np.where(status == codes.OK, phases, -1)
    data["stride_class"] = _by_code(
        ok_phases, lambda k: codes.stride_class(codes.decode_phases(k)) if k >= 0 else ""
    )
    for name, column in _FLOAT_OUTPUTS.items():
        data[name] = out[:, column]
    messages = np.empty(len(rows), dtype=object)
    for k in np.unique(status):
        where = np.flatnonzero(status == k)
        if k == codes.ERROR:  # the message names the failure and its time
            for i in where:
                messages[i] = stride_message(out[i], options)
        else:
            messages[where] = stride_message(out[where[0]], options)
    data["message"] = pd.Categorical(messages)
    return pd.DataFrame(data, columns=list(RESULT_COLUMNS))
