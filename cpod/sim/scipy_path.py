"""The cross-check path: the same stride with scipy.integrate.solve_ivp (DOP853)
doing the stance integration and event location.

Only the continuous part differs from the compiled kernel: the right-hand side, the
guards and every discrete decision (touchdown, switches, scuff, apex) are the very
functions the kernel calls.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from cpod.sim import codes
from cpod.sim.dop853 import N_CONTROLLED, N_STATE
from cpod.sim.events import N_DIP_SAMPLES
from cpod.sim.hybrid import (
    append_phase,
    begin_stride,
    end_of_stance_phase,
    fall_level,
    switch_guard_active,
)
from cpod.sim.kernel import check_layout
from cpod.sim.stance import (
    GUARD_LIFTOFF,
    GUARD_SWITCH,
    N_GUARDS,
    guard_direction,
    note_ground_reaction,
    phase_guard,
    stance_ground_reaction,
    stance_guard_rate,
    stance_rhs,
)


def _stance_events(
    phase: int,
    c: float,
    r0: float,
    fall_y: float,
    switch_active: bool,
    zero_at_start: int,
    t0: float,
    s0: np.ndarray,
) -> tuple[list, list[int]]:
    events, which = [], []
    for k in range(N_GUARDS):
        if k == GUARD_SWITCH and not switch_active:
            continue
        rate0 = stance_guard_rate(phase, k, c, r0, s0)

        def event(t: float, y: np.ndarray, k: int = k, rate0: float = rate0) -> float:
            return phase_guard(phase, k, c, r0, fall_y, y, t - t0, zero_at_start, rate0)

        event.terminal = True
        event.direction = guard_direction(phase, k)
        events.append(event)
        which.append(k)
    return events, which


def _integrate_stance_scipy(
    phase: int,
    c: float,
    p: np.ndarray,
    fall_y: float,
    switch_active: bool,
    zero_at_start: int,
    t0: float,
    t_end: float,
    s: np.ndarray,
    rtol: float,
    atol: float,
    ground: np.ndarray,
) -> tuple[int, float, int, int]:
    """One stance phase by solve_ivp: (what, t, steps, error) as integrate_stance.

    The energy ledger is integrated (and error-controlled, unlike the compiled path)
    only where the model has damping or a hip torque; it is 0 otherwise."""
    n = N_STATE if (p[4] != 0.0 or p[5] != 0.0) else N_CONTROLLED

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(N_STATE)
        stance_rhs(phase, c, p, y, out)
        return out[:n]

    events, which = _stance_events(
        phase, c, float(p[1]), fall_y, switch_active, zero_at_start, t0, s.copy()
    )
    sol = solve_ivp(
        rhs,
        (t0, t_end),
        s[:n],
        method="DOP853",
        rtol=rtol,
        atol=atol,
        events=events,
        dense_output=True,
    )
    dip = _liftoff_dip(sol, events[which.index(GUARD_LIFTOFF)], phase, c, p)
    if dip is not None:  # a liftoff inside a step, before whatever solve_ivp stopped at
        t_dip, steps = dip
        s[:n] = sol.sol(t_dip)
        for state in (*sol.y.T[: steps + 1], s):
            note_ground_reaction(ground, *stance_ground_reaction(phase, c, p, state), p[5])
        return GUARD_LIFTOFF, t_dip, steps + 1, 0
    steps = len(sol.t) - 1
    # the ground reaction at the start, at every step and where the phase ends
    for state in sol.y.T:
        note_ground_reaction(ground, *stance_ground_reaction(phase, c, p, state), p[5])
    if sol.status == -1:
        return codes.FAILED, float(sol.t[-1]), steps, codes.ERR_STEP_TOO_SMALL
    if sol.status == 0:
        s[:n] = sol.y[:, -1]
        return codes.REACHED_END, float(sol.t[-1]), steps, 0
    fired = min((float(te[0]), k) for te, k in zip(sol.t_events, which, strict=True) if len(te))
    index = which.index(fired[1])
    s[:n] = sol.y_events[index][0]
    return fired[1], fired[0], steps, 0


def _liftoff_dip(sol, guard, phase: int, c: float, p: np.ndarray) -> tuple[float, int] | None:
    """The first zero of the liftoff guard inside a step whose ends are both above
    zero (delta's rate turning from < 0 to > 0 shows a minimum there), found as the
    compiled path finds it (cpod.sim.events.first_dip): (time, index of the step)."""
    times = sol.t
    rates = [stance_guard_rate(phase, GUARD_LIFTOFF, c, float(p[1]), y) for y in sol.y.T]
    for i in range(len(times) - 1):
        a, b = float(times[i]), float(times[i + 1])
        if not (rates[i] < 0.0 < rates[i + 1]):
            continue
        g_a = guard(a, sol.sol(a))
        if not (g_a > 0.0 and guard(b, sol.sol(b)) > 0.0):
            continue
        for j in range(1, N_DIP_SAMPLES):
            t = a + (b - a) * j / N_DIP_SAMPLES
            g_t = guard(t, sol.sol(t))
            if g_t <= 0.0:
                t_dip = brentq(lambda u: guard(u, sol.sol(u)), a, t, xtol=1e-15, rtol=8.9e-16)
                return t_dip, i
            a, g_a = t, g_t
    return None


def run_stride_scipy(
    height: float,
    speed: float,
    angle_deg: float,
    x0: float,
    p: np.ndarray,
    opts: np.ndarray,
    out: np.ndarray,
) -> None:
    """cpod.sim.kernel.run_stride with solve_ivp for the stance phases."""
    check_layout(p, opts, out)
    fall_y = float(fall_level(p, opts))
    s = np.empty(N_STATE)
    ground = np.empty(3)
    going, phase, c, x_ref, t, n_sw, zero_at_start = begin_stride(
        height, speed, angle_deg, x0, p, opts, out, s, ground
    )
    if not going:
        return
    t_td = t
    t_end = t_td + float(opts[codes.OPT_T_MAX])
    code, n_tokens, last = 0.0, 0, codes.FLIGHT
    steps = 0
    while True:
        code, n_tokens, last = append_phase(code, n_tokens, last, phase)
        switch_active = bool(switch_guard_active(phase, opts))
        what, t, n, err = _integrate_stance_scipy(
            phase,
            c,
            p,
            fall_y,
            switch_active,
            zero_at_start,
            t,
            t_end,
            s,
            float(opts[codes.OPT_RTOL]),
            float(opts[codes.OPT_ATOL]),
            ground,
        )
        steps += n
        done, phase, c, x_ref, n_sw, zero_at_start = end_of_stance_phase(
            what, err, t, t_td, phase, c, s, x_ref, p, opts, n_sw, code, steps, ground, out
        )
        if done:
            break
