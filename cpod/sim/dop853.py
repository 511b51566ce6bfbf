"""Dormand-Prince 8(5,3) with its 7th-order dense output, compiled for the stance ODE.

The same method, step-size control and dense output as scipy.integrate's DOP853
(Hairer, Norsett & Wanner, Solving ODEs I, II.10), written as plain loops over a
preallocated workspace so that a stance runs with no Python objects and no
allocation per step.  The Butcher tableau is scipy's (cpod.sim._dop853_tableau).  Like
scipy.integrate, it keeps solver (``attempt_step``), dense output
(``dense_coefficients``/``dense_state``) and events (cpod.sim.events) apart.
"""

from __future__ import annotations

import math

import numpy as np

from cpod.models._jit import compiled
from cpod.sim import _dop853_tableau as _tableau
from cpod.sim.stance import StancePhase, stance_rhs

N_STAGES = _tableau.N_STAGES  # 12
N_STAGES_EXTENDED = _tableau.N_STAGES_EXTENDED  # 16
N_DENSE = _tableau.INTERPOLATOR_POWER  # 7
A, B, C, D = _tableau.A, _tableau.B, _tableau.C, _tableau.D
E3, E5 = _tableau.E3, _tableau.E5

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # error estimator of order 7
N_STATE = 9  # (xi, y, vx, vy) and the energy ledger's five integrals (codes.S_*)
# The step size is controlled on the motion alone; the ledger rides along as a
# quadrature (as CVODES's quadratures without error control), so a lossless stride
# takes the steps it took before the ledger existed.
N_CONTROLLED = 4


# Rows of the one scratch array a stride's integration works in (allocated once per
# stride, or once per batch in a sweep): stages K, dense-output coefficients F, then
# one row each for the vectors below.
ROW_K = 0
ROW_F = ROW_K + N_STAGES_EXTENDED
ROW_TMP = ROW_F + N_DENSE
ROW_F0 = ROW_TMP + 1
ROW_Y_NEW = ROW_TMP + 2
ROW_G_OLD = ROW_TMP + 3
ROW_G_NEW = ROW_TMP + 4
ROW_RATE0 = ROW_TMP + 5
ROW_CROSSED = ROW_TMP + 6
ROW_SCALE = ROW_TMP + 7
ROW_Y1 = ROW_TMP + 8
ROW_STATE = ROW_TMP + 9
ROW_REACTION = ROW_TMP + 10  # (F_y, |F_x / F_y|, d delta/dt) at the last step end
ROW_GROUND = ROW_TMP + 11  # the stance's smallest F_y and largest |F_x / F_y| so far
N_ROWS = ROW_TMP + 12


@compiled
def new_workspace() -> np.ndarray:
    """Scratch space for one stride's integration (rows as ROW_*)."""
    return np.zeros((N_ROWS, N_STATE))


@compiled
def rms_norm(v: np.ndarray, scale: np.ndarray) -> float:
    total = 0.0
    for i in range(N_CONTROLLED):
        w = v[i] / scale[i]
        total += w * w
    return math.sqrt(total / N_CONTROLLED)


@compiled
def initial_step(
    model, st: StancePhase, y0: np.ndarray, f0: np.ndarray, interval: float, opts, ws
) -> float:
    """First step size by Hairer's heuristic (as scipy's select_initial_step), on the
    controlled components; ``ws`` is the workspace (new_workspace)."""
    rtol, atol = opts.rtol, opts.atol
    scale, y1, work = ws[ROW_SCALE], ws[ROW_Y1], ws[ROW_TMP]
    n = N_CONTROLLED
    for i in range(n):
        scale[i] = atol + abs(y0[i]) * rtol
    d0 = rms_norm(y0, scale)
    d1 = rms_norm(f0, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        y1[i] = y0[i] + h0 * f0[i]
    stance_rhs(model, st, y1, work)
    for i in range(n):
        work[i] -= f0[i]
    d2 = rms_norm(work, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, interval)


@compiled(inline=True)
def _stage(
    model, st: StancePhase, y: np.ndarray, h: float, K: np.ndarray, row: int, spring: bool
) -> None:
    """Stage ``row``: K[row] = f(y + h sum_j A[row, j] K[j]), in scalars (f depends on
    the motion alone, not on the ledger); ``spring``: the model's lossless."""
    s0 = s1 = s2 = s3 = 0.0
    for j in range(row):
        a = A[row, j]
        s0 += a * K[j, 0]
        s1 += a * K[j, 1]
        s2 += a * K[j, 2]
        s3 += a * K[j, 3]
    y0, y1, y2, y3 = y[0] + h * s0, y[1] + h * s1, y[2] + h * s2, y[3] + h * s3
    if spring:  # (constant flags: each combination is compiled apart, and inlined)
        d = model.derivatives(st.phase, st.c, st.p, (y0, y1, y2, y3), False, False)
    else:
        d = model.derivatives(st.phase, st.c, st.p, (y0, y1, y2, y3), True, False)
    # (the state's 9 rates; the lossless leg's ledger rates are 0)
    K[row, 0], K[row, 1], K[row, 2], K[row, 3], K[row, 4] = d[:5]
    K[row, 5], K[row, 6], K[row, 7], K[row, 8] = d[5:9]


@compiled
def attempt_step(model, st: StancePhase, y: np.ndarray, h: float, opts, ws) -> float:
    """One DOP853 step of size h from (y, ws[ROW_F0]): writes ws[ROW_Y_NEW], its
    derivative in K[12], the normal force, friction ratio and deflection rate there in
    ws[ROW_REACTION][:3], the guards there in ws[ROW_G_NEW], and returns the scaled
    error norm of the motion (< 1 means the step is accepted)."""
    f, K, y_new, reaction = ws[ROW_F0], ws[ROW_K:ROW_F], ws[ROW_Y_NEW], ws[ROW_REACTION]
    for i in range(N_STATE):
        K[0, i] = f[i]
    spring = model.lossless(st.phase, st.p)
    for s in range(1, N_STAGES):
        _stage(model, st, y, h, K, s, spring)
    integrated = N_CONTROLLED if spring else N_STATE  # (the lossless leg's ledger is 0)
    for i in range(integrated):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        y_new[i] = y[i] + h * acc
    for i in range(integrated, N_STATE):
        y_new[i] = y[i]
    motion = (y_new[0], y_new[1], y_new[2], y_new[3])
    f_new, guards = model.step_end(st.phase, st.c, st.p, st.fall_y, motion)
    for i in range(N_STATE):
        K[N_STAGES, i] = f_new[i]
    reaction[0], reaction[1], reaction[2] = f_new[9], f_new[10], f_new[11]
    g_new = ws[ROW_G_NEW]  # (the guards at y_new, for the event check if it is accepted)
    for k in range(model.n_guards()):
        g_new[k] = guards[k]
    return error_norm(K, y, y_new, h, opts.rtol, opts.atol)


@compiled(inline=True)
def error_norm(
    K: np.ndarray, y: np.ndarray, y_new: np.ndarray, h: float, rtol: float, atol: float
) -> float:
    """The step's scaled error norm on the motion, DOP853's blend of its 5th- and
    3rd-order estimates (as scipy's)."""
    err5 = 0.0
    err3 = 0.0
    for i in range(N_CONTROLLED):
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES + 1):
            e5 += E5[j] * K[j, i]
            e3 += E3[j] * K[j, i]
        scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        err5 += (e5 / scale) ** 2
        err3 += (e3 / scale) ** 2
    if err5 == 0.0 and err3 == 0.0:
        return 0.0
    return abs(h) * err5 / math.sqrt((err5 + 0.01 * err3) * N_CONTROLLED)


@compiled
def step_factor(error_norm: float, rejected_before: bool) -> float:
    """Step-size change after an attempt (scipy's RungeKutta controller)."""
    if error_norm < 1.0:
        factor = (
            MAX_FACTOR
            if error_norm == 0.0
            else min(MAX_FACTOR, SAFETY * error_norm**ERROR_EXPONENT)
        )
        return min(1.0, factor) if rejected_before else factor
    return max(MIN_FACTOR, SAFETY * error_norm**ERROR_EXPONENT)


@compiled
def dense_coefficients(model, st: StancePhase, y_old: np.ndarray, h: float, ws) -> None:
    """Three extra stages and the coefficients ws[ROW_F:ROW_TMP] of the 7th-order
    interpolant over the step just accepted from ``y_old`` to ws[ROW_Y_NEW] (K[12] must
    hold f(y_new))."""
    y_new, K, F = ws[ROW_Y_NEW], ws[ROW_K:ROW_F], ws[ROW_F:ROW_TMP]
    n = y_old.shape[0]
    spring = model.lossless(st.phase, st.p)
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        _stage(model, st, y_old, h, K, s, spring)
    if spring:  # (the lossless leg's ledger stays 0 over the step)
        n = N_CONTROLLED
        for i in range(N_CONTROLLED, y_old.shape[0]):
            for k in range(N_DENSE):
                F[k, i] = 0.0
    for i in range(n):
        dy = y_new[i] - y_old[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
        for k in range(N_DENSE - 3):
            acc = 0.0
            for j in range(N_STAGES_EXTENDED):
                acc += D[k, j] * K[j, i]
            F[3 + k, i] = h * acc


@compiled
def dense_state(F: np.ndarray, y_old: np.ndarray, x: float, out: np.ndarray, n: int) -> None:
    """Interpolated state at the fraction x in [0, 1] of the step, its first ``n``
    components (N_CONTROLLED: the motion, all a guard or a sample reads)."""
    for i in range(n):
        acc = 0.0
        for m in range(N_DENSE):
            acc += F[N_DENSE - 1 - m, i]
            acc *= x if m % 2 == 0 else 1.0 - x
        out[i] = acc + y_old[i]
