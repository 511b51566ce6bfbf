"""The compiled stride kernel, generic over models: apex -> flight -> stance phases ->
liftoff -> apex, and the batch loop that sweeps run inside each worker.

Every entry takes the model's compiled face (cpod.models.protocol.ModelKernel, a
model module's KERNEL) as its first argument: numba compiles the kernel once per
model, with that model's functions inlined.
"""

from __future__ import annotations

import numpy as np

from cpod.models._jit import compiled
from cpod.models.protocol import FLIGHT
from cpod.sim import codes
from cpod.sim.dop853 import ROW_GROUND, ROW_STATE, new_workspace
from cpod.sim.hybrid import (
    append_phase,
    begin_stride,
    end_of_stance_phase,
    phase_base,
    record_stance,
)
from cpod.sim.integrate import Samples, integrate_stance
from cpod.sim.stance import StancePhase


@compiled
def check_row(out: np.ndarray) -> None:
    """ValueError unless ``out`` is an output row (compiled code does not check its
    indices: a short array would be written past its end)."""
    if out.shape[0] != codes.N_OUT:
        raise ValueError("out is not of the kernel's length N_OUT")


@compiled
def run_stride_in(
    model, apex: tuple[float, float, float, float], p, opts, out: np.ndarray, samples, work
) -> int:
    """run_stride in the scratch space ``work`` (cpod.sim.dop853.new_workspace)."""
    s = work[ROW_STATE]
    ground = work[ROW_GROUND]
    start = begin_stride(model, apex, p, opts, out, s, ground)
    if start.done:
        return 0
    at = start.contact
    t = t_td = out[codes.T_TOUCHDOWN]
    t_end = t_td + opts.t_max
    fall_y = model.fall_level(p, opts)
    base = phase_base(model)
    code, n_tokens, last = 0.0, 0, FLIGHT
    steps = 0
    n_traj = 0
    while True:
        code, n_tokens, last = append_phase(code, n_tokens, last, at.phase, base)
        st = StancePhase(at.phase, at.c, p, fall_y, at.zero_guards, at.x_ref)
        end = integrate_stance(model, st, t, t_end, s, opts, (samples, n_traj), work)
        t, n_traj = end.t, end.n_traj
        steps += end.steps
        record_stance(out, s, ground, code, steps, at.n_switches)
        following = end_of_stance_phase(model, end, t_td, at, s, p, opts, out)
        if following.done:
            break
        at = following.contact
    return max(n_traj, 0)


@compiled
def run_stride(
    model, apex: tuple[float, float, float, float], p, opts, out: np.ndarray, samples
) -> int:
    """Simulate one stride of ``model`` from the apex (height [m], speed [m/s],
    touchdown angle [deg], x0 [m]) with parameter record ``p`` and options ``opts``
    (cpod.sim.options.KernelOptions).  Fills ``out`` (codes.N_OUT columns); returns
    the number of stance rows written to ``samples`` (a cpod.sim.integrate.Samples;
    none when its dt <= 0)."""
    check_row(out)
    return run_stride_in(model, apex, p, opts, out, samples, new_workspace())


@compiled
def run_strides(model, ics: np.ndarray, params: np.ndarray, opts, out: np.ndarray) -> None:
    """Strides for rows of initial conditions (height, speed, angle_deg) and of
    parameters (the model's parameter fields in order) into rows of ``out``: the
    sweep's inner loop."""
    no_samples = Samples(np.empty((0, codes.N_TRAJ)), 0.0)
    work = new_workspace()
    if ics.shape[0] > 0:
        check_row(out[0])
    for i in range(ics.shape[0]):
        apex = (ics[i, 0], ics[i, 1], ics[i, 2], 0.0)
        run_stride_in(model, apex, model.record_of_row(params[i]), opts, out[i], no_samples, work)
