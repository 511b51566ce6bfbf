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

from cpod.models._jit import entry_point
from cpod.sim import codes
from cpod.sim.codes import Ending
from cpod.sim.dop853 import N_CONTROLLED, N_STATE
from cpod.sim.events import N_DIP_SAMPLES
from cpod.sim.hybrid import (
    append_phase,
    begin_stride,
    end_of_stance_phase,
    phase_base,
    record_stance,
)
from cpod.sim.integrate import PhaseEnd, liftoff_guard
from cpod.sim.kernel import check_row
from cpod.sim.stance import (
    StancePhase,
    note_ground_reaction,
    phase_guard,
    stance_ground_reaction,
    stance_rhs,
)


def _state(y: np.ndarray) -> np.ndarray:
    """A state from solve_ivp as the compiled functions' entry points take it (they
    were chosen for a contiguous float array, and do not check)."""
    return np.ascontiguousarray(y, dtype=np.float64)


def _stance_events(model, st: StancePhase, opts, t0: float, s0: np.ndarray) -> tuple[list, list]:
    events, which = [], []
    for k in range(model.n_guards()):
        if not model.guard_active(st.phase, k, opts):
            continue
        rate0 = float(model.guard_rate(st.phase, k, st.c, st.p, s0))
        guard = entry_point(phase_guard, (model, st, k, s0, 0.0, rate0))

        def event(t: float, y: np.ndarray, k: int = k, rate0: float = rate0, guard=guard) -> float:
            return guard(model, st, k, _state(y), t - t0, rate0)

        event.terminal = True
        event.direction = model.guard_direction(st.phase, k)
        events.append(event)
        which.append(k)
    return events, which


def _note_reactions(model, st: StancePhase, states, ground: np.ndarray) -> None:
    states = [_state(state) for state in states]
    reaction = entry_point(stance_ground_reaction, (model, st, states[0]))
    for state in states:
        fy, ratio, _ = reaction(model, st, state)
        note_ground_reaction(ground, fy, ratio)


def _integrate_stance_scipy(
    model, st: StancePhase, t0: float, t_end: float, s: np.ndarray, opts, ground: np.ndarray
) -> PhaseEnd:
    """One stance phase by solve_ivp: a PhaseEnd, as integrate_stance.

    The energy ledger is integrated (and error-controlled, unlike the compiled path)
    only where the model has damping or a hip torque; it is 0 otherwise."""
    p = st.p
    n = N_STATE if (p.damping != 0.0 or p.hip_torque != 0.0) else N_CONTROLLED

    derivatives = entry_point(stance_rhs, (model, st, s.copy(), np.empty(N_STATE)))

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        out = np.empty(N_STATE)
        derivatives(model, st, _state(y), out)
        return out[:n]

    events, which = _stance_events(model, st, opts, t0, s.copy())
    sol = solve_ivp(
        rhs,
        (t0, t_end),
        s[:n],
        method="DOP853",
        rtol=opts.rtol,
        atol=opts.atol,
        events=events,
        dense_output=True,
    )
    lift = int(liftoff_guard(model))
    dip = _liftoff_dip(sol, events[which.index(lift)], model, st)
    if dip is not None:  # a liftoff inside a step, before whatever solve_ivp stopped at
        t_dip, steps = dip
        s[:n] = sol.sol(t_dip)
        _note_reactions(model, st, (*sol.y.T[: steps + 1], s), ground)
        return PhaseEnd(Ending.GUARD, lift, t_dip, steps + 1, 0, 0)
    steps = len(sol.t) - 1
    # the ground reaction at the start, at every step and where the phase ends
    _note_reactions(model, st, sol.y.T, ground)
    if sol.status == -1:
        return PhaseEnd(Ending.FAILED, -1, float(sol.t[-1]), steps, 0, codes.ERR_STEP_TOO_SMALL)
    if sol.status == 0:
        s[:n] = sol.y[:, -1]
        return PhaseEnd(Ending.REACHED_END, -1, float(sol.t[-1]), steps, 0, 0)
    fired = min((float(te[0]), k) for te, k in zip(sol.t_events, which, strict=True) if len(te))
    index = which.index(fired[1])
    s[:n] = sol.y_events[index][0]
    return PhaseEnd(Ending.GUARD, fired[1], fired[0], steps, 0, 0)


def _liftoff_dip(sol, guard, model, st: StancePhase) -> tuple[float, int] | None:
    """The first zero of the liftoff guard inside a step whose ends are both above
    zero (delta's rate turning from < 0 to > 0 shows a minimum there), found as the
    compiled path finds it (cpod.sim.events.first_dip): (time, index of the step)."""
    times = sol.t
    states = [_state(y) for y in sol.y.T]
    reaction = entry_point(stance_ground_reaction, (model, st, states[0]))
    rates = [reaction(model, st, y)[2] for y in states]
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


def run_stride_scipy(model, apex: tuple[float, float, float, float], p, opts, out) -> None:
    """cpod.sim.kernel.run_stride with solve_ivp for the stance phases."""
    check_row(out)
    s = np.empty(N_STATE)
    ground = np.empty(2)
    start = begin_stride(model, apex, p, opts, out, s, ground)
    if start.done:
        return
    at = start.contact
    t = t_td = float(out[codes.T_TOUCHDOWN])
    t_end = t_td + opts.t_max
    fall_y = float(model.fall_level(p, opts))
    base = phase_base(model)
    code, n_tokens, last = 0.0, 0, 0
    steps = 0
    while True:
        code, n_tokens, last = append_phase(code, n_tokens, last, at.phase, base)
        st = StancePhase(at.phase, at.c, p, fall_y, at.zero_guards, at.x_ref)
        end = _integrate_stance_scipy(model, st, t, t_end, s, opts, ground)
        t = end.t
        steps += end.steps
        record_stance(out, s, ground, code, steps, at.n_switches)
        following = end_of_stance_phase(model, end, t_td, at, s, p, opts, out)
        if following.done:
            break
        at = following.contact
