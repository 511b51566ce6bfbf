"""Integrate one stance phase until its first guard fires (compiled).

The loop is scipy.integrate.solve_ivp's, specialised: adaptive DOP853 steps, the
guards checked after every accepted step, and a crossing located on that step's
dense output.  Trajectory samples, when asked for, come from the same interpolant.
"""

from __future__ import annotations

import math

import numpy as np

from cpod.model._jit import compiled
from cpod.sim.codes import (
    ERR_NOT_FINITE,
    ERR_STEP_TOO_SMALL,
    ERR_TOO_MANY_STEPS,
    ERR_TRAJECTORY_FULL,
    FAILED,
    MAX_STEPS,
    REACHED_END,
)
from cpod.sim.dop853 import (
    ROW_CROSSED,
    ROW_F,
    ROW_F0,
    ROW_G_NEW,
    ROW_G_OLD,
    ROW_GROUND,
    ROW_K,
    ROW_RATE0,
    ROW_REACTION,
    ROW_SCALE,
    ROW_TMP,
    ROW_Y1,
    ROW_Y_NEW,
    attempt_step,
    dense_coefficients,
    dense_state,
    initial_step,
    step_factor,
)
from cpod.sim.events import first_dip, locate_guard_zero
from cpod.sim.stance import (
    GUARD_LIFTOFF,
    GUARD_SWITCH,
    N_GUARDS,
    as_seen,
    guard_crossed,
    guard_direction,
    note_ground_reaction,
    phase_guard,
    stance_ground_reaction,
    stance_guard_rate,
    stance_guards,
    stance_rhs,
)


@compiled
def _all_finite(v: np.ndarray) -> bool:
    for i in range(v.shape[0]):  # noqa: SIM110 (a plain loop compiles; a generator does not)
        if not math.isfinite(v[i]):
            return False
    return True


@compiled
def record_sample(
    traj: np.ndarray, n: int, t: float, x_ref: float, s: np.ndarray, phase: int, c: float
) -> int:
    """Append one trajectory row (absolute x); -1 once the buffer is full."""
    if n < 0 or n >= traj.shape[0]:
        return -1
    traj[n, 0] = t
    traj[n, 1] = x_ref + s[0]
    traj[n, 2] = s[1]
    traj[n, 3] = s[2]
    traj[n, 4] = s[3]
    traj[n, 5] = phase
    traj[n, 6] = x_ref
    traj[n, 7] = c
    return n + 1


@compiled
def integrate_stance(
    phase: int,
    c: float,
    p: np.ndarray,
    fall_y: float,
    switch_active: bool,
    zero_at_start: int,
    t0: float,
    t_end: float,
    y: np.ndarray,
    rtol: float,
    atol: float,
    traj: np.ndarray,
    n_traj: int,
    traj_dt: float,
    x_ref: float,
    work: np.ndarray,
) -> tuple[int, float, int, int, int]:
    """Integrate stance ``phase`` from (t0, y) until a guard fires or t_end.

    Bit k of ``zero_at_start`` marks guard k as zero by construction at t0 (see
    cpod.sim.stance.phase_guard).  ``work`` is scratch space from new_workspace; its
    ROW_GROUND keeps the extremes of the ground reaction at the phase's start, at
    every accepted step and where the phase ends (note_ground_reaction).

    ``y`` is overwritten with the state at the end.  Returns (what, t, steps, n_traj,
    error) where ``what`` is the guard index that fired, REACHED_END or FAILED (then
    ``error`` is an ERR_* code).
    """
    r0 = p[1]
    K = work[ROW_K:ROW_F]
    F = work[ROW_F:ROW_TMP]
    tmp = work[ROW_TMP]
    f = work[ROW_F0]
    y_new = work[ROW_Y_NEW]
    g_old = work[ROW_G_OLD, :N_GUARDS]
    g_new = work[ROW_G_NEW, :N_GUARDS]
    rate0 = work[ROW_RATE0, :N_GUARDS]
    crossed = work[ROW_CROSSED, :N_GUARDS]
    reaction = work[ROW_REACTION]
    ground = work[ROW_GROUND]
    n = y.shape[0]
    recording = traj_dt > 0.0
    stance_rhs(phase, c, p, y, f)
    if not _all_finite(f):
        return FAILED, t0, 0, n_traj, ERR_NOT_FINITE
    for k in range(N_GUARDS):
        rate0[k] = stance_guard_rate(phase, k, c, r0, y)
        g_old[k] = phase_guard(phase, k, c, r0, fall_y, y, 0.0, zero_at_start, rate0[k])
    if recording:
        n_traj = record_sample(traj, n_traj, t0, x_ref, y, phase, c)
    fy, ratio = stance_ground_reaction(phase, c, p, y)
    note_ground_reaction(ground, fy, ratio, p[5])
    h_abs = initial_step(
        phase, c, p, y, f, t_end - t0, rtol, atol, work[ROW_SCALE], work[ROW_Y1], tmp
    )
    t = t0
    steps = 0
    lift_rate = rate0[GUARD_LIFTOFF]  # d delta/dt at the step's start
    while True:
        if t >= t_end:
            return REACHED_END, t, steps, n_traj, 0
        if steps >= MAX_STEPS:
            return FAILED, t, steps, n_traj, ERR_TOO_MANY_STEPS
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                return FAILED, t, steps, n_traj, ERR_STEP_TOO_SMALL
            t_new = min(t + h_abs, t_end)
            h = t_new - t
            err = attempt_step(phase, c, p, y, f, h, rtol, atol, K, y_new, reaction)
            if not math.isfinite(err):
                # An unusable trial point (no leg configuration there): shrink.
                h_abs *= 0.25
                rejected = True
                continue
            factor = step_factor(err, rejected)
            h_abs = h * factor
            if err < 1.0:
                break
            rejected = True
        steps += 1
        any_crossed = False
        stance_guards(phase, c, r0, fall_y, y_new, g_new)
        for k in range(N_GUARDS):
            g_new[k] = as_seen(g_new[k], k, t_new - t0, zero_at_start, rate0[k])
            hit = (k != GUARD_SWITCH or switch_active) and guard_crossed(
                guard_direction(phase, k), g_old[k], g_new[k]
            )
            crossed[k] = 1.0 if hit else 0.0
            any_crossed = any_crossed or hit
        # delta has a minimum inside the step (its rate turns from < 0 to > 0): it may
        # have dipped below zero and back, a liftoff the step's ends do not show.
        dips = crossed[GUARD_LIFTOFF] == 0.0 and lift_rate < 0.0 < reaction[2]
        lift_rate = reaction[2]
        if any_crossed or recording or dips:
            dense_coefficients(phase, c, p, y, y_new, h, K, F, tmp)
        x_a, g_a, x_b, g_b = 0.0, g_old[GUARD_LIFTOFF], 1.0, g_new[GUARD_LIFTOFF]
        if dips:
            k = GUARD_LIFTOFF
            x_a, g_a, x_b, g_b = first_dip(
                phase, k, c, r0, fall_y, F, y, g_a, tmp, t - t0, h, zero_at_start, rate0[k]
            )
            if x_b > 0.0:
                crossed[k] = 1.0
            else:
                x_a, g_a, x_b, g_b = 0.0, g_old[k], 1.0, g_new[k]
        fired = -1
        x_fire = 2.0
        for k in range(N_GUARDS):
            if crossed[k] != 0.0:
                lift = k == GUARD_LIFTOFF
                xk = locate_guard_zero(
                    phase,
                    k,
                    c,
                    r0,
                    fall_y,
                    F,
                    y,
                    x_a if lift else 0.0,
                    g_a if lift else g_old[k],
                    x_b if lift else 1.0,
                    g_b if lift else g_new[k],
                    tmp,
                    t - t0,
                    h,
                    zero_at_start,
                    rate0[k],
                )
                if xk < x_fire:
                    x_fire = xk
                    fired = k
        t_stop = t_new if fired < 0 else t + x_fire * h
        if recording:
            k0 = math.floor(t / traj_dt) + 1.0
            while k0 * traj_dt < t_stop:
                dense_state(F, y, (k0 * traj_dt - t) / h, tmp)
                n_traj = record_sample(traj, n_traj, k0 * traj_dt, x_ref, tmp, phase, c)
                k0 += 1.0
        if fired >= 0:
            dense_state(F, y, x_fire, tmp)
            for i in range(n):
                y[i] = tmp[i]
            fy, ratio = stance_ground_reaction(phase, c, p, y)
            note_ground_reaction(ground, fy, ratio, p[5])
            if recording:
                n_traj = record_sample(traj, n_traj, t_stop, x_ref, y, phase, c)
                if n_traj < 0:
                    return FAILED, t_stop, steps, n_traj, ERR_TRAJECTORY_FULL
            return fired, t_stop, steps, n_traj, 0
        note_ground_reaction(ground, reaction[0], reaction[1], p[5])
        for i in range(n):
            y[i] = y_new[i]
            f[i] = K[12, i]
        for k in range(N_GUARDS):
            g_old[k] = g_new[k]
        t = t_new
        if recording and n_traj < 0:
            return FAILED, t, steps, n_traj, ERR_TRAJECTORY_FULL
