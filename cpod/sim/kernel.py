"""The compiled stride kernel: apex -> flight -> stance phases -> liftoff -> apex,
and the batch loop that sweeps run inside each worker."""

from __future__ import annotations

import numpy as np

from cpod.model._jit import compiled
from cpod.sim import codes
from cpod.sim.dop853 import ROW_GROUND, ROW_STATE, new_workspace
from cpod.sim.hybrid import (
    append_phase,
    begin_stride,
    end_of_stance_phase,
    fall_level,
    switch_guard_active,
)
from cpod.sim.integrate import integrate_stance

N_PARAMS = 6  # (mass, r0 | leg_length, EI | stiffness, g, damping, hip_torque)


@compiled
def check_layout(p: np.ndarray, opts: np.ndarray, out: np.ndarray) -> None:
    """ValueError unless the arrays have the kernel's layout (compiled code does not
    check its indices: a short array would be read past its end)."""
    if p.shape[0] != N_PARAMS or opts.shape[0] != codes.N_OPT or out.shape[0] != codes.N_OUT:
        raise ValueError("p, opts or out is not of the kernel's length (N_PARAMS, N_OPT, N_OUT)")


@compiled
def run_stride_in(
    height: float,
    speed: float,
    angle_deg: float,
    x0: float,
    p: np.ndarray,
    opts: np.ndarray,
    out: np.ndarray,
    traj: np.ndarray,
    traj_dt: float,
    work: np.ndarray,
) -> int:
    """run_stride in the scratch space ``work`` (cpod.sim.dop853.new_workspace)."""
    check_layout(p, opts, out)
    fall_y = fall_level(p, opts)
    s = work[ROW_STATE]
    ground = work[ROW_GROUND]
    going, phase, c, x_ref, t, n_sw, zero_at_start = begin_stride(
        height, speed, angle_deg, x0, p, opts, out, s, ground
    )
    if not going:
        return 0
    t_td = t
    t_end = t_td + opts[codes.OPT_T_MAX]
    code, n_tokens, last = 0.0, 0, codes.FLIGHT
    steps = 0
    n_traj = 0
    while True:
        code, n_tokens, last = append_phase(code, n_tokens, last, phase)
        switch_active = switch_guard_active(phase, opts)
        what, t, n, n_traj, err = integrate_stance(
            phase,
            c,
            p,
            fall_y,
            switch_active,
            zero_at_start,
            t,
            t_end,
            s,
            opts[codes.OPT_RTOL],
            opts[codes.OPT_ATOL],
            traj,
            n_traj,
            traj_dt,
            x_ref,
            work,
        )
        steps += n
        done, phase, c, x_ref, n_sw, zero_at_start = end_of_stance_phase(
            what, err, t, t_td, phase, c, s, x_ref, p, opts, n_sw, code, steps, ground, out
        )
        if done:
            break
    return max(n_traj, 0)


@compiled
def run_stride(
    height: float,
    speed: float,
    angle_deg: float,
    x0: float,
    p: np.ndarray,
    opts: np.ndarray,
    out: np.ndarray,
    traj: np.ndarray,
    traj_dt: float,
) -> int:
    """Simulate one stride from the apex (x0, height) with horizontal speed ``speed``
    and touchdown angle ``angle_deg``; p = the model's parameters (cpod.sim.stance),
    opts as in cpod.sim.codes.  Fills ``out`` (codes.N_OUT columns); returns the number of stance
    rows written to ``traj`` (sampled every traj_dt seconds; none when traj_dt <= 0).
    """
    return run_stride_in(height, speed, angle_deg, x0, p, opts, out, traj, traj_dt, new_workspace())


@compiled
def run_strides(ics: np.ndarray, params: np.ndarray, opts: np.ndarray, out: np.ndarray) -> None:
    """Strides for rows of initial conditions (height, speed, angle_deg) and of
    parameters (cpod.sim.stance's p) into rows of ``out``: the sweep's inner loop."""
    no_traj = np.empty((0, codes.N_TRAJ))
    work = new_workspace()
    for i in range(ics.shape[0]):
        run_stride_in(
            ics[i, 0], ics[i, 1], ics[i, 2], 0.0, params[i], opts, out[i], no_traj, 0.0, work
        )
