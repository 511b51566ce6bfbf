"""What a sweep worker runs: one chunk of strides through the compiled kernel's batch
loop (no per-stride Python objects), returned as one array, with its strides.csv
lines: where the workers take every core, they encode the CSV text in parallel, so
that the parent, which only writes it, does not become the bottleneck."""

from __future__ import annotations

import numpy as np

from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sweep.points import N_INPUT
from cpod.sweep.table import N_ROW, strides_csv


def simulate_chunk(
    start: int, inputs: np.ndarray, opts: np.ndarray, integrator: str
) -> tuple[int, np.ndarray]:
    """Simulate rows ``inputs`` (height, speed, angle, mass, r0, EI, g) of a sweep that
    begin at row ``start``.  Returns (start, rows of inputs + kernel output)."""
    n = len(inputs)
    # (fresh, writeable copies go to the compiled code: a read-only view would be
    # another type to it, and another compilation)
    rows = np.empty((n, N_ROW))
    rows[:, :N_INPUT] = inputs
    out = np.empty((n, codes.N_OUT))
    if integrator == "scipy":
        from cpod.sim.scipy_path import run_stride_scipy

        for i in range(n):
            run_stride_scipy(
                inputs[i, 0],
                inputs[i, 1],
                inputs[i, 2],
                0.0,
                np.array(inputs[i, 3:7]),
                opts,
                out[i],
            )
    else:
        from cpod.sim.kernel import run_strides

        run_strides(
            np.ascontiguousarray(inputs[:, :3]), np.ascontiguousarray(inputs[:, 3:7]), opts, out
        )
    rows[:, N_INPUT:] = out
    return start, rows


def sweep_chunk(
    start: int, inputs: np.ndarray, options: StrideOptions, with_csv: bool = True
) -> tuple[int, np.ndarray, bytes | None]:
    """A sweep's task: simulate_chunk, and (``with_csv``) the chunk's strides.csv
    lines, else None."""
    _, rows = simulate_chunk(start, inputs, options.as_array(), options.integrator)
    return start, rows, bytes(strides_csv(rows, options)) if with_csv else None


def failed_rows(inputs: np.ndarray) -> np.ndarray:
    """Rows for strides whose worker failed every time: status error, with a message."""
    rows = np.full((len(inputs), N_ROW), np.nan)
    rows[:, :N_INPUT] = inputs
    out = rows[:, N_INPUT:]
    out[:, codes.STATUS] = codes.ERROR
    out[:, codes.PHASES] = 0.0
    out[:, codes.ERR_CODE] = codes.ERR_WORKER_DIED
    out[:, codes.ERR_TIME] = 0.0
    return rows


def worker_setup() -> None:
    """Pool initializer.  Ctrl-C is the parent's to handle (it stops the pool); SIGTERM
    ends a worker at once (it may have inherited the parent's handler, which turns it
    into an interrupt); and a worker dies with its parent, so that a parent killed
    with SIGKILL leaves no worker behind blocked on a pipe nobody reads."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    except (OSError, AttributeError):  # pragma: no cover (not Linux)
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
