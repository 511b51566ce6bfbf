"""Castigliano stiffness and rest length of the half-circular leg (paper, section 3)."""

from __future__ import annotations

import math

from cpod.models._jit import compiled

# Below this central angle the closed form of the denominator of eq. (2) loses more
# than ~1e-13 of its relative accuracy to cancellation (it is ~theta^5/60 while its
# terms are ~3 theta), so the series is used instead.
_SERIES_BELOW = 1.0


@compiled
def castigliano_denominator_trig(theta: float, sin_theta: float, cos_theta: float) -> float:
    """Denominator of eq. (2): -3 sin(theta) + (cos(theta) + 2) theta, theta = l/r,
    given sin(theta) and cos(theta).

    For small theta the terms cancel (the value is theta^5/60 - theta^7/1260 + ...),
    so there it is summed from its Taylor series, whose terms are
    (-1)^n (2n - 2) theta^(2n+1) / (2n+1)! for n >= 2.
    """
    if abs(theta) >= _SERIES_BELOW:
        return -3.0 * sin_theta + (cos_theta + 2.0) * theta
    t2 = theta * theta
    total = 0.0
    term = theta  # theta^(2n+1)/(2n+1)!, built up from n = 0
    for n in range(1, 12):
        term *= -t2 / ((2.0 * n) * (2.0 * n + 1.0))  # now (-1)^n theta^(2n+1)/(2n+1)!
        total += (2.0 * n - 2.0) * term
    return total


@compiled
def castigliano_denominator(theta: float) -> float:
    """Denominator of eq. (2), -3 sin(theta) + (cos(theta) + 2) theta (see _trig)."""
    return castigliano_denominator_trig(theta, math.sin(theta), math.cos(theta))


@compiled
def castigliano_stiffness_trig(
    r: float, theta: float, sin_theta: float, cos_theta: float, EI: float
) -> float:
    """Eq. (2), k = (2 EI / r^3) / denominator(theta), theta = l / r, given its trig."""
    return (2.0 * EI / (r * r * r)) / castigliano_denominator_trig(theta, sin_theta, cos_theta)


@compiled
def castigliano_stiffness(r: float, l: float, EI: float) -> float:
    """Instantaneous leg stiffness k(r, l) of eq. (2) [N/m].

    k = (2 EI / r^3) / (-3 sin(l/r) + (cos(l/r) + 2) l/r), for a compressed arc of
    radius r and arc length l.
    """
    theta = l / r
    return castigliano_stiffness_trig(r, theta, math.sin(theta), math.cos(theta), EI)


@compiled
def rest_leg_length(l: float, r0: float) -> float:
    """Rest length rho_c0 of the virtual leg, eq. (3): the chord 2 r0 sin(l / (2 r0)).

    The distance from hip to contact that an uncompressed leg (radius r0) would have
    for the same compressed arc length l.  In toe stance l = l0 = pi r0, so it is 2 r0.
    """
    return 2.0 * r0 * math.sin(l / (2.0 * r0))


@compiled
def leg_force(stiffness: float, rest_length: float, rho_c: float) -> float:
    """Leg force F = k (rho_c0 - rho_c) along the hip-contact line (section 3), the
    deflection delta = rho_c0 - rho_c times the stiffness k(r, l) of eq. (2).

    Positive in compression (the leg pushes the hip away from the contact).
    """
    return stiffness * (rest_length - rho_c)
