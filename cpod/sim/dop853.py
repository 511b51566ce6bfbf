"""Dormand-Prince 8(5,3) with its 7th-order dense output, compiled for the stance ODE.

The same method, step-size control and dense output as scipy.integrate's DOP853
(Hairer, Norsett & Wanner, Solving ODEs I, II.10), written as plain loops over a
preallocated workspace so that a stance runs with no Python objects and no
allocation per step.  The Butcher tableau is scipy's (read once at import).  Like
scipy.integrate, it keeps solver (``attempt_step``), dense output
(``dense_coefficients``/``dense_state``) and events (cpod.sim.events) apart.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _tableau

from cpod.model._jit import compiled
from cpod.sim.stance import stance_rhs

N_STAGES = _tableau.N_STAGES  # 12
N_STAGES_EXTENDED = _tableau.N_STAGES_EXTENDED  # 16
N_DENSE = _tableau.INTERPOLATOR_POWER  # 7
A = np.ascontiguousarray(_tableau.A)
B = np.ascontiguousarray(_tableau.B)
C = np.ascontiguousarray(_tableau.C)
E3 = np.ascontiguousarray(_tableau.E3)
E5 = np.ascontiguousarray(_tableau.E5)
D = np.ascontiguousarray(_tableau.D)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # error estimator of order 7
N_STATE = 4


@compiled
def new_workspace() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stage matrix K, dense-output coefficients F and a scratch state."""
    return (
        np.empty((N_STAGES_EXTENDED, N_STATE)),
        np.empty((N_DENSE, N_STATE)),
        np.empty(N_STATE),
    )


@compiled
def rms_norm(v: np.ndarray, scale: np.ndarray) -> float:
    total = 0.0
    for i in range(v.shape[0]):
        w = v[i] / scale[i]
        total += w * w
    return math.sqrt(total / v.shape[0])


@compiled
def initial_step(
    phase: int, c: float, p: np.ndarray, y0: np.ndarray, f0: np.ndarray,
    interval: float, rtol: float, atol: float, work: np.ndarray,
) -> float:
    """First step size by Hairer's heuristic (as scipy's select_initial_step)."""
    n = y0.shape[0]
    scale = np.empty(n)
    for i in range(n):
        scale[i] = atol + abs(y0[i]) * rtol
    d0 = rms_norm(y0, scale)
    d1 = rms_norm(f0, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, interval)
    y1 = np.empty(n)
    for i in range(n):
        y1[i] = y0[i] + h0 * f0[i]
    stance_rhs(phase, c, p, y1, work)
    for i in range(n):
        work[i] -= f0[i]
    d2 = rms_norm(work, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, interval)


@compiled
def attempt_step(
    phase: int, c: float, p: np.ndarray, y: np.ndarray, f: np.ndarray, h: float,
    rtol: float, atol: float, K: np.ndarray, y_new: np.ndarray, tmp: np.ndarray,
) -> float:
    """One DOP853 step of size h from (y, f): writes y_new, its derivative in K[12],
    and returns the scaled error norm (< 1 means the step is accepted)."""
    n = y.shape[0]
    for i in range(n):
        K[0, i] = f[i]
    for s in range(1, N_STAGES):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += A[s, j] * K[j, i]
            tmp[i] = y[i] + h * acc
        stance_rhs(phase, c, p, tmp, K[s])
    for i in range(n):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        y_new[i] = y[i] + h * acc
    stance_rhs(phase, c, p, y_new, K[N_STAGES])
    err5 = 0.0
    err3 = 0.0
    for i in range(n):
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
    return abs(h) * err5 / math.sqrt((err5 + 0.01 * err3) * n)


@compiled
def step_factor(error_norm: float, rejected_before: bool) -> float:
    """Step-size change after an attempt (scipy's RungeKutta controller)."""
    if error_norm < 1.0:
        factor = MAX_FACTOR if error_norm == 0.0 else min(
            MAX_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT
        )
        return min(1.0, factor) if rejected_before else factor
    return max(MIN_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)


@compiled
def dense_coefficients(
    phase: int, c: float, p: np.ndarray, y_old: np.ndarray, y_new: np.ndarray, h: float,
    K: np.ndarray, F: np.ndarray, tmp: np.ndarray,
) -> None:
    """Three extra stages and the coefficients F of the 7th-order interpolant over the
    step just accepted (K[12] must hold f(y_new))."""
    n = y_old.shape[0]
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += A[s, j] * K[j, i]
            tmp[i] = y_old[i] + h * acc
        stance_rhs(phase, c, p, tmp, K[s])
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
def dense_state(F: np.ndarray, y_old: np.ndarray, x: float, out: np.ndarray) -> None:
    """Interpolated state at the fraction x in [0, 1] of the step."""
    n = y_old.shape[0]
    for i in range(n):
        acc = 0.0
        for m in range(N_DENSE):
            acc += F[N_DENSE - 1 - m, i]
            acc *= x if m % 2 == 0 else 1.0 - x
        out[i] = acc + y_old[i]
