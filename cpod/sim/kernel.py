"""The compiled stride kernel: apex -> flight -> stance phases -> liftoff -> apex,
and the batch loop that sweeps run inside each worker."""

from __future__ import annotations

import numpy as np

from cpod.model._jit import compiled
from cpod.sim import codes
from cpod.sim.hybrid import append_phase, begin_stride, cross_boundary, finish_at_apex
from cpod.sim.integrate import FAILED, REACHED_END, integrate_stance
from cpod.sim.stance import GUARD_FALL, GUARD_LIFTOFF


@compiled
def run_stride(
    height: float, speed: float, angle_deg: float, x0: float, p: np.ndarray,
    opts: np.ndarray, out: np.ndarray, traj: np.ndarray, traj_dt: float,
) -> int:
    """Simulate one stride from the apex (x0, height) with horizontal speed ``speed``
    and touchdown leg angle ``angle_deg``; p = (mass, r0, EI, g), opts as in
    cpod.sim.codes.  Fills ``out`` (codes.N_OUT columns); returns the number of stance
    rows written to ``traj`` (sampled every traj_dt seconds; none when traj_dt <= 0).
    """
    toe_to_rolling = opts[codes.OPT_TOE_TO_ROLLING] != 0.0
    fall_y = opts[codes.OPT_FALL_HEIGHT] * p[1]
    s = np.empty(4)
    going, phase, c, x_ref, t, n_sw = begin_stride(
        height, speed, angle_deg, x0, p, toe_to_rolling, out, s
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
        switch_active = phase == codes.ROLLING or toe_to_rolling
        what, t, n, n_traj, err = integrate_stance(
            phase, c, p, fall_y, switch_active, t, t_end, s,
            opts[codes.OPT_RTOL], opts[codes.OPT_ATOL], traj, n_traj, traj_dt, x_ref,
        )
        steps += n
        if what == FAILED:
            out[codes.STATUS] = codes.ERROR
            out[codes.ERR_CODE] = err
            out[codes.ERR_TIME] = t
            break
        if what == REACHED_END:
            out[codes.STATUS] = codes.NO_LIFTOFF
            break
        if what == GUARD_FALL:
            out[codes.STATUS] = codes.FALL
            break
        if what == GUARD_LIFTOFF:
            out[codes.T_STANCE] = t - t_td
            finish_at_apex(out, x_ref + s[0], s, t, p[0], p[3])
            break
        phase, c, shift, n_sw = cross_boundary(phase, c, s, p[1], toe_to_rolling, n_sw)
        x_ref += shift
        if n_sw > codes.MAX_SWITCHES:
            out[codes.STATUS] = codes.ZENO
            break
    out[codes.PHASES] = code
    out[codes.N_SWITCHES] = n_sw
    out[codes.N_STEPS] = steps
    return max(n_traj, 0)


@compiled
def run_strides(
    ics: np.ndarray, params: np.ndarray, opts: np.ndarray, out: np.ndarray
) -> None:
    """Strides for rows of initial conditions (height, speed, angle_deg) and of
    parameters (mass, r0, EI, g) into rows of ``out``: the sweep's inner loop."""
    no_traj = np.empty((0, codes.N_TRAJ))
    for i in range(ics.shape[0]):
        run_stride(ics[i, 0], ics[i, 1], ics[i, 2], 0.0, params[i], opts, out[i], no_traj, 0.0)
