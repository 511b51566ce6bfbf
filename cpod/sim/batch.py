"""Many strides, or many runs, in one compiled call: the entry a sweep's workers use.

Inputs are tables: rows of initial conditions (height [m], speed [m/s], touchdown
angle [deg]) and rows of the model's parameters (its Params fields in order); the
output is the kernel's rows (cpod.sim.codes' columns).
"""

from __future__ import annotations

import numpy as np

from cpod.models import model_module
from cpod.sim import codes
from cpod.sim.options import StrideOptions


def stride_rows(ics: np.ndarray, params: np.ndarray, options: StrideOptions) -> np.ndarray:
    """The kernel's output row of each stride: ``ics`` (n x 3) and ``params`` (n x the
    model's parameter count) row by row, under ``options`` (its model among them).

    Returns
    -------
    numpy.ndarray
        n x codes.N_OUT.
    """
    model = model_module(options.model)
    ics, params = _checked(ics, params, model)
    out = np.empty((len(ics), codes.N_OUT))
    if options.integrator == "scipy":
        from cpod.sim.scipy_path import run_stride_scipy

        opts = options.as_record()
        for i in range(len(ics)):
            p = model.Record(*map(float, params[i]))
            run_stride_scipy(model.KERNEL, (*map(float, ics[i]), 0.0), p, opts, out[i])
        return out
    from cpod.sim.kernel import run_strides

    run_strides(model.KERNEL, ics, params, options.as_record(), out)
    return out


def run_rows(
    ics: np.ndarray,
    params: np.ndarray,
    options: StrideOptions,
    controller: np.ndarray,
    strides: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Runs of up to ``strides`` strides under a compiled controller row
    (cpod.sim.run_kernel): each run's first stride's output row and its summary
    (cpod.sim.run_kernel's RUN_* columns)."""
    from cpod.sim.run_kernel import N_RUN, run_runs

    model = model_module(options.model)
    ics, params = _checked(ics, params, model)
    out = np.empty((len(ics), codes.N_OUT))
    summary = np.empty((len(ics), N_RUN))
    controller = np.ascontiguousarray(controller, dtype=float)
    run_runs(model.KERNEL, ics, params, options.as_record(), controller, strides, out, summary)
    return out, summary


def _checked(ics: np.ndarray, params: np.ndarray, model) -> tuple[np.ndarray, np.ndarray]:
    """The two tables as contiguous float arrays of the kernel's widths (compiled code
    does not check its indices)."""
    ics = np.ascontiguousarray(ics, dtype=float)
    params = np.ascontiguousarray(params, dtype=float)
    width = len(model.Record._fields)
    if ics.ndim != 2 or ics.shape[1] != 3 or params.shape != (len(ics), width):
        raise ValueError(f"ics must be n x 3 and params n x {width}")
    return ics, params
