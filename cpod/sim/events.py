"""Event location on the dense output of an accepted step.

A guard that changed sign over a step is solved for its zero on the step's
7th-order interpolant by Brent's method to a few ulps in the step fraction, so an
event is placed to the integrator's own accuracy and never at a step end.  A guard
that dips below zero and back within one step (a liftoff the leg only just makes)
is found by first_dip, on the same interpolant.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cpod.models._jit import compiled
from cpod.sim.dop853 import N_CONTROLLED, dense_state
from cpod.sim.stance import StancePhase, phase_guard

_XTOL = 4.0 * 2.220446049250313e-16


N_DIP_SAMPLES = 16  # fractions of a step searched for a guard's dip below zero


class Step(NamedTuple):
    """An accepted step as the event locator reads it: its dense-output coefficients
    ``F``, the state ``y_old`` at its start, scratch ``tmp``, the time ``since`` the
    phase start at its start [s] and its size ``h`` [s]."""

    F: np.ndarray
    y_old: np.ndarray
    tmp: np.ndarray
    since: float
    h: float


@compiled
def guard_on_step(
    model, st: StancePhase, k: int, step: Step, x: float, rate_at_start: float
) -> float:
    """Guard k (as cpod.sim.stance.phase_guard) at the fraction x of the step."""
    dense_state(step.F, step.y_old, x, step.tmp, N_CONTROLLED)
    return phase_guard(model, st, k, step.tmp, step.since + x * step.h, rate_at_start)


@compiled
def first_dip(
    model, st: StancePhase, k: int, step: Step, g_start: float, rate_at_start: float
) -> tuple[float, float, float, float]:
    """A bracket (x_a, g_a, x_b, g_b) of the first zero of guard k inside a step whose
    ends are both on its quiet side (> 0), from N_DIP_SAMPLES fractions of the step;
    x_b < 0 if none of them is <= 0."""
    xa, ga = 0.0, g_start
    for j in range(1, N_DIP_SAMPLES):
        xb = j / N_DIP_SAMPLES
        gb = guard_on_step(model, st, k, step, xb, rate_at_start)
        if gb <= 0.0:
            return xa, ga, xb, gb
        xa, ga = xb, gb
    return 0.0, g_start, -1.0, 0.0


@compiled(inline=True)
def brent_interpolation(
    xa: float, xb: float, xc: float, fa: float, fb: float, fc: float, m: float
) -> tuple[float, float]:
    """Brent's trial step p / q from the best point xb, as (p, q) with p >= 0: the
    secant through xa, xb where xa == xc, else inverse quadratic interpolation
    through the three points; m is half the bracket's width (xc - xb) / 2."""
    s = fb / fa
    if xa == xc:
        pn = 2.0 * m * s
        qd = 1.0 - s
    else:
        qa = fa / fc
        r = fb / fc
        pn = s * (2.0 * m * qa * (qa - r) - (xb - xa) * (r - 1.0))
        qd = (qa - 1.0) * (r - 1.0) * (s - 1.0)
    if pn > 0.0:
        qd = -qd
    else:
        pn = -pn
    return pn, qd


@compiled
def locate_guard_zero(
    model,
    st: StancePhase,
    k: int,
    step: Step,
    bracket: tuple[float, float, float, float],
    rate_at_start: float,
) -> float:
    """Step fraction in (x_start, x_end] where guard k (as cpod.sim.stance.phase_guard)
    crosses zero, given ``bracket`` = (x_start, g_start, x_end, g_end), its values
    there of opposite sign or zero at the end.  Brent's method, as
    scipy.optimize.brentq, with xtol = rtol = 4 eps."""
    x_start, g_start, x_end, g_end = bracket
    xa, xb = x_start, x_end
    fa, fb = g_start, g_end
    if fb == 0.0:
        return xb
    xc, fc = xa, fa
    d = e = xb - xa
    for _ in range(200):
        if (fb > 0.0) == (fc > 0.0):
            xc, fc = xa, fa
            d = e = xb - xa
        if abs(fc) < abs(fb):
            xa, xb, xc = xb, xc, xb
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * _XTOL * abs(xb) + 0.5 * _XTOL
        m = 0.5 * (xc - xb)
        if abs(m) <= tol or fb == 0.0:
            break
        if abs(e) >= tol and abs(fa) > abs(fb):
            pn, qd = brent_interpolation(xa, xb, xc, fa, fb, fc, m)
            if 2.0 * pn < min(3.0 * m * qd - abs(tol * qd), abs(e * qd)):
                e = d
                d = pn / qd
            else:
                d = m
                e = m
        else:
            d = m
            e = m
        xa, fa = xb, fb
        if abs(d) > tol:
            xb += d
        else:
            xb += tol if m > 0.0 else -tol
        fb = guard_on_step(model, st, k, step, xb, rate_at_start)
    return min(max(xb, x_start), x_end)
