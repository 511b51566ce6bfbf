"""Integrate one stance phase of any model until its first guard fires (compiled).

The loop is scipy.integrate.solve_ivp's, specialised: adaptive DOP853 steps, the
guards checked after every accepted step, and a crossing located on that step's
dense output.  Trajectory samples, when asked for, come from the same interpolant.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cpod.models._jit import compiled
from cpod.models.protocol import GuardAction
from cpod.sim.codes import (
    ERR_NONE,
    ERR_NOT_FINITE,
    ERR_STEP_TOO_SMALL,
    ERR_TOO_MANY_STEPS,
    ERR_TRAJECTORY_FULL,
    MAX_STEPS,
    Ending,
)
from cpod.sim.dop853 import (
    N_CONTROLLED,
    ROW_CROSSED,
    ROW_F,
    ROW_F0,
    ROW_G_NEW,
    ROW_G_OLD,
    ROW_GROUND,
    ROW_K,
    ROW_RATE0,
    ROW_REACTION,
    ROW_TMP,
    ROW_Y_NEW,
    attempt_step,
    dense_coefficients,
    dense_state,
    initial_step,
    step_factor,
)
from cpod.sim.events import Step, first_dip, locate_guard_zero
from cpod.sim.stance import (
    StancePhase,
    as_seen,
    guard_crossed,
    note_ground_reaction,
    note_reaction_at,
    stance_rhs,
)


class PhaseEnd(NamedTuple):
    """How a stance phase ended: ``ending`` (cpod.sim.codes.Ending), the ``guard`` that
    fired (with Ending.GUARD; else -1), the time ``t`` [s], the ``steps`` taken, the
    trajectory rows written so far ``n_traj`` (-1: its buffer is full) and, with
    Ending.FAILED, the ``error`` (cpod.sim.codes.SolverError)."""

    ending: int
    guard: int
    t: float
    steps: int
    n_traj: int
    error: int


class Samples(NamedTuple):
    """Where a stance's trajectory samples go: rows of ``traj`` (codes.TRAJ_*), ``dt``
    seconds apart and at every phase end (none when dt <= 0)."""

    traj: np.ndarray
    dt: float


@compiled
def _all_finite(v: np.ndarray) -> bool:
    for i in range(v.shape[0]):  # noqa: SIM110 (a plain loop compiles; a generator does not)
        if not math.isfinite(v[i]):
            return False
    return True


@compiled
def record_sample(samples: Samples, n: int, t: float, st: StancePhase, s: np.ndarray) -> int:
    """Append one trajectory row (absolute x); -1 once the buffer is full."""
    traj = samples.traj
    if n < 0 or n >= traj.shape[0]:
        return -1
    traj[n, 0] = t
    traj[n, 1] = st.x_ref + s[0]
    traj[n, 2] = s[1]
    traj[n, 3] = s[2]
    traj[n, 4] = s[3]
    traj[n, 5] = st.phase
    traj[n, 6] = st.x_ref
    traj[n, 7] = st.c
    return n + 1


@compiled
def liftoff_guard(model) -> int:
    """The index of the model's liftoff guard (GuardAction.LIFTOFF)."""
    for k in range(model.n_guards()):
        if model.guard_action(k) == GuardAction.LIFTOFF:
            return k
    return -1


@compiled
def accepted_step(
    model, st: StancePhase, y: np.ndarray, t: float, t_end: float, h_abs: float, opts, ws
) -> tuple[float, float, float]:
    """Attempt steps from (t, y) until one meets the tolerances: (the time it ends at,
    its size h, the next step size to try); h = 0 where the step size fell below the
    resolution of t."""
    min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
    h_abs = max(h_abs, min_step)
    rejected = False
    while True:
        if h_abs < min_step:
            return t, 0.0, h_abs
        t_new = min(t + h_abs, t_end)
        h = t_new - t
        err = attempt_step(model, st, y, h, opts, ws)
        if not math.isfinite(err):
            # An unusable trial point (no leg configuration there): shrink.
            h_abs *= 0.25
            rejected = True
            continue
        h_abs = h * step_factor(err, rejected)
        if err < 1.0:
            return t_new, h, h_abs
        rejected = True


@compiled
def crossed_guards(model, st: StancePhase, elapsed: float, opts, ws) -> bool:
    """The guards at the accepted step's end (in ws[ROW_G_NEW] from attempt_step) as
    the locator sees them, and in ws[ROW_CROSSED] 1 for each that crossed in its
    direction over the step; whether any did."""
    g_old, g_new = ws[ROW_G_OLD], ws[ROW_G_NEW]
    rate0, crossed = ws[ROW_RATE0], ws[ROW_CROSSED]
    any_crossed = False
    for k in range(model.n_guards()):
        g_new[k] = as_seen(g_new[k], k, elapsed, st.zero_guards, rate0[k])
        hit = model.guard_active(st.phase, k, opts) and guard_crossed(
            model.guard_direction(st.phase, k), g_old[k], g_new[k]
        )
        crossed[k] = 1.0 if hit else 0.0
        any_crossed = any_crossed or hit
    return any_crossed


@compiled
def first_event(model, st: StancePhase, step: Step, dips: bool, ws) -> tuple[int, float]:
    """The earliest guard zero inside an accepted step (its dense output in ``step``):
    (guard, step fraction), guard -1 if none.  With ``dips`` the liftoff guard, quiet
    at both ends, is searched for a dip below zero between them (first_dip)."""
    g_old, g_new = ws[ROW_G_OLD], ws[ROW_G_NEW]
    rate0, crossed = ws[ROW_RATE0], ws[ROW_CROSSED]
    lift = liftoff_guard(model)
    lift_bracket = (0.0, g_old[lift], 1.0, g_new[lift])
    if dips:
        found = first_dip(model, st, lift, step, g_old[lift], rate0[lift])
        if found[2] > 0.0:
            crossed[lift] = 1.0
            lift_bracket = found
    fired = -1
    x_fire = 2.0
    for k in range(model.n_guards()):
        if crossed[k] != 0.0:
            bracket = lift_bracket if k == lift else (0.0, g_old[k], 1.0, g_new[k])
            xk = locate_guard_zero(model, st, k, step, bracket, rate0[k])
            if xk < x_fire:
                x_fire = xk
                fired = k
    return fired, x_fire


@compiled
def record_step_samples(
    samples: Samples, n_traj: int, st: StancePhase, step: Step, t: float, t_stop: float
) -> int:
    """The trajectory samples at multiples of samples.dt in (t, t_stop), from the step's
    dense output (which starts at t)."""
    dt = samples.dt
    k0 = math.floor(t / dt) + 1.0
    while k0 * dt < t_stop:
        dense_state(step.F, step.y_old, (k0 * dt - t) / step.h, step.tmp, N_CONTROLLED)
        n_traj = record_sample(samples, n_traj, k0 * dt, st, step.tmp)
        k0 += 1.0
    return n_traj


@compiled
def start_phase(
    model, st: StancePhase, t0: float, y: np.ndarray, samples: Samples, n_traj: int, ws
) -> tuple[bool, int]:
    """f(y) into ws[ROW_F0], the guards' values (and rates, where they are 0 by
    construction) at the phase start, its first sample and ground reaction, the
    deflection rate into ws[ROW_REACTION][2]: (whether f(y) is finite, n_traj)."""
    f, rate0, g_old = ws[ROW_F0], ws[ROW_RATE0], ws[ROW_G_OLD]
    stance_rhs(model, st, y, f)
    if not _all_finite(f):
        return False, n_traj
    values = model.guard_values(st.phase, st.c, st.p, st.fall_y, (y[0], y[1], y[2], y[3]))
    for k in range(model.n_guards()):
        # (a guard's rate is asked only where it is 0 by construction: desingularized)
        zero = st.zero_guards & (1 << k)
        rate0[k] = model.guard_rate(st.phase, k, st.c, st.p, y) if zero else 0.0
        g_old[k] = as_seen(values[k], k, 0.0, st.zero_guards, rate0[k])
    if samples.dt > 0.0:
        n_traj = record_sample(samples, n_traj, t0, st, y)
    ws[ROW_REACTION, 2] = note_reaction_at(model, st, y, ws[ROW_GROUND])
    return True, n_traj


@compiled(inline=True)
def step_event(
    model, st: StancePhase, step: Step, elapsed: float, lift_rate: float, rec, opts, ws
) -> tuple[int, float, float]:
    """The earliest guard that fires within an accepted step, ``elapsed`` [s] after
    the phase start at its end: (guard or -1, its step fraction, d delta/dt at the
    step's end).  The step's dense output is built where a guard crossed, a
    trajectory is recorded (``rec``) or the deflection may have dipped below zero:
    its rate turned from < 0 (``lift_rate``, at the step's start) to > 0 (a liftoff
    the step's ends do not show)."""
    reaction = ws[ROW_REACTION]
    any_crossed = crossed_guards(model, st, elapsed, opts, ws)
    dips = ws[ROW_CROSSED, liftoff_guard(model)] == 0.0 and lift_rate < 0.0 < reaction[2]
    fired, x_fire = -1, 2.0
    if any_crossed or rec.dt > 0.0 or dips:
        dense_coefficients(model, st, step.y_old, step.h, ws)
        fired, x_fire = first_event(model, st, step, dips, ws)
    return fired, x_fire, reaction[2]


@compiled(inline=True)
def end_at_event(
    model, st: StancePhase, step: Step, x_fire: float, t_stop: float, rec, n_traj: int, ws
) -> int:
    """Set the step's start state ``step.y_old`` to the state where a guard fired,
    at step fraction ``x_fire`` (time ``t_stop`` [s]), note the ground reaction and
    record the sample; returns the trajectory rows written (< 0: it is full)."""
    y = step.y_old
    dense_state(step.F, y, x_fire, step.tmp, y.shape[0])
    for i in range(y.shape[0]):
        y[i] = step.tmp[i]
    note_reaction_at(model, st, y, ws[ROW_GROUND])
    if rec.dt > 0.0:
        n_traj = record_sample(rec, n_traj, t_stop, st, y)
    return n_traj


@compiled(inline=True)
def take_step(model, st: StancePhase, y: np.ndarray, ws) -> None:
    """Move to an accepted step's end: the state, its derivative and the guards, and
    note the ground reaction there."""
    f, K, y_new, reaction = ws[ROW_F0], ws[ROW_K:ROW_F], ws[ROW_Y_NEW], ws[ROW_REACTION]
    g_old, g_new = ws[ROW_G_OLD], ws[ROW_G_NEW]
    note_ground_reaction(ws[ROW_GROUND], reaction[0], reaction[1])
    for i in range(y.shape[0]):
        y[i] = y_new[i]
        f[i] = K[12, i]
    for k in range(model.n_guards()):
        g_old[k] = g_new[k]


@compiled
def integrate_stance(
    model, st: StancePhase, t0: float, t_end: float, y: np.ndarray, opts, samples, ws
) -> PhaseEnd:
    """Integrate stance phase ``st`` from (t0, y) until a guard fires or t_end.

    ``samples`` is (Samples, rows written so far).  ``ws`` is scratch space from
    new_workspace; its ROW_GROUND keeps the extremes of the ground reaction at the
    phase's start, at every accepted step and where the phase ends
    (note_ground_reaction).  ``y`` is overwritten with the state at the end.
    """
    rec, n_traj = samples
    recording = rec.dt > 0.0
    finite, n_traj = start_phase(model, st, t0, y, rec, n_traj, ws)
    if not finite:
        return PhaseEnd(Ending.FAILED, -1, t0, 0, n_traj, ERR_NOT_FINITE)
    h_abs = initial_step(model, st, y, ws[ROW_F0], t_end - t0, opts, ws)
    F, tmp = ws[ROW_F:ROW_TMP], ws[ROW_TMP]
    t = t0
    steps = 0
    lift_rate = ws[ROW_REACTION, 2]  # d delta/dt at the step's start
    while True:
        if t >= t_end:
            return PhaseEnd(Ending.REACHED_END, -1, t, steps, n_traj, ERR_NONE)
        if steps >= MAX_STEPS:
            return PhaseEnd(Ending.FAILED, -1, t, steps, n_traj, ERR_TOO_MANY_STEPS)
        t_new, h, h_abs = accepted_step(model, st, y, t, t_end, h_abs, opts, ws)
        if h == 0.0:
            return PhaseEnd(Ending.FAILED, -1, t, steps, n_traj, ERR_STEP_TOO_SMALL)
        steps += 1
        step = Step(F, y, tmp, t - t0, h)
        fired, x_fire, lift_rate = step_event(model, st, step, t_new - t0, lift_rate, rec, opts, ws)
        t_stop = t_new if fired < 0 else t + x_fire * h
        if recording:
            n_traj = record_step_samples(rec, n_traj, st, step, t, t_stop)
        if fired >= 0:
            n_traj = end_at_event(model, st, step, x_fire, t_stop, rec, n_traj, ws)
            if n_traj < 0:
                return PhaseEnd(Ending.FAILED, -1, t_stop, steps, n_traj, ERR_TRAJECTORY_FULL)
            return PhaseEnd(Ending.GUARD, fired, t_stop, steps, n_traj, ERR_NONE)
        take_step(model, st, y, ws)
        t = t_new
        if recording and n_traj < 0:
            return PhaseEnd(Ending.FAILED, -1, t, steps, n_traj, ERR_TRAJECTORY_FULL)
