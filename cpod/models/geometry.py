"""Kinematics of the half-circular leg (paper, section 2 and Table 1).

Conventions (docs/model.md derives each one):

* The leg angle phi is the angle between the vertical and the diameter of the leg
  circle through the hip; phi > 0 puts the contact point ahead (+x) of the hip.
* A point of the leg circle (radius r, centre O = hip + r (sin phi, -cos phi)) is named
  by its circle angle psi: P(psi) = O + r (sin psi, -cos psi), so psi = 0 is the
  circle's lowest point.  The hip is at psi = phi - pi and the leg runs from there
  (backwards, +psi) over its whole arc length l0 to the toe at psi = phi - pi + l0/r.
* In both stance phases the compressed arc (hip to contact) has central angle
  theta = l / r.  We solve for half of it, the *half arc angle* (u = (pi - phi)/2 in
  rolling stance, s = l0 / (2 r) in toe stance): the half-angle forms stay exact where
  phi -> pi, and both root problems become monotone in it.
"""

from __future__ import annotations

import math

import numpy as np

from cpod.models import _inverse_tables as _tab
from cpod.models._jit import compiled

PI = math.pi
HALF_PI = 0.5 * math.pi

_ROLLING = 0
_TOE = 1


@compiled
def angle_minus_known_sine(w: float, sin_w: float) -> float:
    """w - sin(w) given sin(w); from its Taylor series for |w| < 0.5, where the two
    terms cancel."""
    if abs(w) >= 0.5:
        return w - sin_w
    w2 = w * w
    total = 0.0
    term = w
    for n in range(1, 10):  # (-1)^(n+1) w^(2n+1) / (2n+1)!
        term *= -w2 / ((2.0 * n) * (2.0 * n + 1.0))
        total -= term
    return total


@compiled
def angle_minus_sine(w: float) -> float:
    """w - sin(w), exact also for small w (see angle_minus_known_sine)."""
    return angle_minus_known_sine(w, math.sin(w))


@compiled
def double_angle(sin_x: float, cos_x: float) -> tuple[float, float]:
    """(sin 2x, cos 2x) from (sin x, cos x)."""
    return 2.0 * sin_x * cos_x, (cos_x - sin_x) * (cos_x + sin_x)


@compiled
def rolling_constraint_ratio(u: float) -> float:
    """(pi - phi - sin phi) / (1 + cos phi) in half-angle form, u = (pi - phi)/2.

    Eq. (1) divided by y (1 + cos phi) reads D / y = this ratio, with
    D = x_h - x_c,td + l_td; in u it is (2u - sin 2u) / (2 sin^2 u), which rises
    strictly from 0 (u -> 0, phi -> pi) to +inf (u -> pi, phi -> -pi).
    """
    s = math.sin(u)
    return angle_minus_sine(2.0 * u) / (2.0 * s * s)


@compiled
def _residual_and_slope(
    kind: int, x: float, sin_x: float, cos_x: float, target: float
) -> tuple[float, float]:
    """Residual of one of the two leg-angle equations and its derivative in x.

    Both residuals are negative left of their root and positive right of it on the
    search interval, which is what the bracketing in _solve_bracketed relies on.
    """
    if kind == _ROLLING:
        n = angle_minus_known_sine(2.0 * x, 2.0 * sin_x * cos_x)
        return (
            n / (2.0 * sin_x * sin_x) - target,
            2.0 - n * cos_x / (sin_x * sin_x * sin_x),
        )
    # toe stance: sin(s)/s = rho_c/l0 = target, written as target*s - sin(s)
    return target * x - sin_x, target - cos_x


_ROLLING_U = _tab.ROLLING_U
_ROLLING_DU = _tab.ROLLING_DU
_TOE_S = _tab.TOE_S
_TOE_DS = _tab.TOE_DS
_N_INTERVALS = _tab.N_NODES - 1
# Quadratic convergence: after a Newton step of relative size <= this, what is left
# of the error is of order its square, far below the last bit.
_CONVERGED_STEP = 1.0e-9


@compiled
def _hermite(values: np.ndarray, slopes: np.ndarray, lo: float, hi: float, x: float) -> float:
    """Cubic Hermite interpolation of tabulated (value, slope) pairs on [lo, hi]."""
    h = (hi - lo) / _N_INTERVALS
    position = (x - lo) * (_N_INTERVALS / (hi - lo))
    i = min(int(position), _N_INTERVALS - 1)
    t = position - i
    t2 = t * t
    t3 = t2 * t
    return (
        (2.0 * t3 - 3.0 * t2 + 1.0) * values[i]
        + (t3 - 2.0 * t2 + t) * h * slopes[i]
        + (-2.0 * t3 + 3.0 * t2) * values[i + 1]
        + (t3 - t2) * h * slopes[i + 1]
    )


@compiled
def _solve_bracketed(kind: int, target: float, x: float) -> tuple[float, float, float]:
    """Newton's method kept inside the shrinking bracket (0, pi), bisecting when a
    Newton step would leave it; done after a Newton step of relative size below
    _CONVERGED_STEP (or when the bracket has collapsed).

    Returns (root, sin root, cos root).  After the last Newton step d the sine and
    cosine come from those at the previous iterate by their Taylor series to d^2
    (error ~ d^3 / 6 < 1e-27): the root's trig functions cost nothing more.
    """
    lo = 0.0
    hi = PI
    x = min(max(x, 1e-300), PI * (1.0 - 1e-16))
    for _ in range(200):
        s = math.sin(x)
        c = math.cos(x)
        f, slope = _residual_and_slope(kind, x, s, c, target)
        if f == 0.0:
            return x, s, c
        if f < 0.0:
            lo = x
        else:
            hi = x
        x_new = x - f / slope if slope > 0.0 else -1.0
        if lo < x_new < hi:
            d = x_new - x
            if abs(d) <= _CONVERGED_STEP * x_new:
                half_d2 = 0.5 * d * d
                return x_new, s + d * c - half_d2 * s, c - d * s - half_d2 * c
        else:
            x_new = 0.5 * (lo + hi)
        if hi - lo <= 4.0e-16 * hi:
            return x_new, math.sin(x_new), math.cos(x_new)
        x = x_new
    return x, math.sin(x), math.cos(x)


@compiled
def rolling_half_arc(
    x_h: float, y_h: float, x_ctd: float, l_td: float
) -> tuple[float, float, float]:
    """Half the central angle of the compressed arc in rolling stance, u = (pi - phi)/2,
    with its sine and cosine: (u, sin u, cos u).

    The unique root in (0, pi) of eq. (1), y_h (sin phi - pi + phi) + (1 + cos phi) D = 0
    with D = x_h - x_c,td + l_td (the no-slip constraint l - l_td = x_c - x_c,td).  The
    spurious root phi = pi (u = 0) is excluded by solving D / y_h = ratio(u) instead.
    NaN when D <= 0 (no rolling configuration exists).
    """
    d = x_h - x_ctd + l_td
    q = d / y_h
    if not (q > 0.0) or not math.isfinite(q):
        return math.nan, math.nan, math.nan
    w = d / (d + y_h)  # q / (1 + q)
    if w < _tab.W_MAX:
        guess = _hermite(_ROLLING_U, _ROLLING_DU, 0.0, _tab.W_MAX, w)
    else:
        guess = PI - math.sqrt(PI / q)  # the asymptote as phi -> -pi
    return _solve_bracketed(_ROLLING, q, guess)


@compiled
def rolling_half_arc_angle(x_h: float, y_h: float, x_ctd: float, l_td: float) -> float:
    """u = (pi - phi)/2 in rolling stance, from eq. (1) (see rolling_half_arc)."""
    return rolling_half_arc(x_h, y_h, x_ctd, l_td)[0]


@compiled
def rolling_leg_angle(x_h: float, y_h: float, x_ctd: float, l_td: float) -> float:
    """Leg angle phi during rolling stance: the root of eq. (1) in (-pi, pi)."""
    return PI - 2.0 * rolling_half_arc_angle(x_h, y_h, x_ctd, l_td)


@compiled
def rolling_radius(y_h: float, sin_u: float) -> float:
    """Table 1: r = y_h / (1 + cos phi), as y_h / (2 sin^2 u) with u = (pi - phi)/2."""
    return y_h / (2.0 * sin_u * sin_u)


@compiled
def compressed_arc_length(r: float, u: float) -> float:
    """Table 1: l = (pi - phi) r = 2 u r, the arc from the hip to the contact point."""
    return 2.0 * u * r


@compiled
def rolling_contact_x(l: float, l_td: float, x_ctd: float) -> float:
    """Table 1 / no-slip constraint: x_c = l - l_td + x_c,td."""
    return l - l_td + x_ctd


@compiled
def rolling_contact_offset(r: float, sin_u: float, cos_u: float) -> float:
    """x_c - x_h = r sin phi = 2 r sin u cos u: the contact lies below the circle's
    centre, hip + r (sin phi, -cos phi)."""
    return 2.0 * r * sin_u * cos_u


@compiled
def rolling_virtual_leg_length(y_h: float, sin_u: float) -> float:
    """Table 1: rho_c = 2 r cos(phi/2) = y_h / sin u (hip to contact point)."""
    return y_h / sin_u


@compiled
def rolling_virtual_leg_angle(u: float) -> float:
    """Table 1: phi_c = phi / 2 = pi/2 - u (angle of hip-to-contact from the vertical)."""
    return HALF_PI - u


@compiled
def virtual_leg_length(x_h: float, y_h: float, x_c: float, y_c: float) -> float:
    """Section 2: rho_c = |v_c|, v_c = [x_c, y_c] - [x_h, y_h]."""
    return math.hypot(x_c - x_h, y_c - y_h)


@compiled
def virtual_leg_angle(x_h: float, y_h: float, x_c: float, y_c: float) -> float:
    """Section 2: phi_c = atan2(v_c(1), -v_c(2)), v_c = [x_c, y_c] - [x_h, y_h]."""
    return math.atan2(x_c - x_h, -(y_c - y_h))


@compiled
def toe_half_arc(rho_c: float, l0: float) -> tuple[float, float, float]:
    """Half the leg's central angle in toe stance, s = l0 / (2 r) = beta + pi/2, with
    its sine and cosine: (s, sin s, cos s).

    Section 2's pi + 2 (phi_c - phi) - 2 l0 cos(phi_c - phi) / rho_c = 0, with
    beta = phi_c - phi and s = beta + pi/2, is sin(s) / s = rho_c / l0: the chord of an
    arc of length l0.  sin(s)/s falls strictly on (0, pi), so the root is unique there
    (the spurious root beta = -pi/2, s = 0, is excluded).  NaN unless 0 < rho_c < l0.
    """
    a = rho_c / l0
    if not (0.0 < a < 1.0):
        return math.nan, math.nan, math.nan
    if _tab.A_MIN <= a <= _tab.A_MAX:
        guess = _hermite(_TOE_S, _TOE_DS, _tab.A_MIN, _tab.A_MAX, a)
    elif a > _tab.A_MAX:
        guess = math.sqrt(6.0 * (1.0 - a))  # sin(s)/s ~ 1 - s^2/6
    else:
        guess = PI * (1.0 - a)  # sin(s)/s ~ (pi - s)/pi
    return _solve_bracketed(_TOE, a, guess)


@compiled
def toe_half_arc_angle(rho_c: float, l0: float) -> float:
    """s = l0 / (2 r) in toe stance (see toe_half_arc)."""
    return toe_half_arc(rho_c, l0)[0]


@compiled
def toe_stance_leg_angle(phi_c: float, s: float) -> float:
    """Leg angle in toe stance, phi = phi_c - beta with beta = s - pi/2 (section 2)."""
    return phi_c - (s - HALF_PI)


@compiled
def toe_stance_radius(l0: float, s: float) -> float:
    """Leg radius in toe stance, r = rho_c / (2 cos beta) = l0 / (2 s) (section 2)."""
    return l0 / (2.0 * s)


@compiled
def toe_circle_angle(phi: float, r: float, l0: float) -> float:
    """Circle angle of the toe, psi_T = phi - pi + l0 / r (0 at the circle's bottom).

    In rolling stance psi_T > 0 (the toe lies beyond the contact); it falls to 0 exactly
    when l reaches l0.  In toe stance psi_T = phi_c + beta; psi_T > 0 there means the
    leg's arc passes below the ground.
    """
    return phi - PI + l0 / r


@compiled
def rolling_toe_circle_angle_half(u: float, r: float, l0: float) -> float:
    """psi_T = phi - pi + l0 / r in rolling stance's half-angle form, -2u + l0 / r
    (phi = pi - 2u; exact where phi - pi would round)."""
    return -2.0 * u + l0 / r


@compiled
def leg_circle_centre(x_h: float, y_h: float, phi: float, r: float) -> tuple[float, float]:
    """Centre O = hip + r (sin phi, -cos phi) of the leg circle."""
    return x_h + r * math.sin(phi), y_h - r * math.cos(phi)


@compiled
def toe_position(x_h: float, y_h: float, phi: float, r: float, l0: float) -> tuple[float, float]:
    """Toe of a leg of arc length l0 bent to radius r: P(psi_T) on the leg circle.

    For the uncompressed leg (r = r0) this is hip + 2 r0 (sin phi, -cos phi).
    """
    ox, oy = leg_circle_centre(x_h, y_h, phi, r)
    psi = toe_circle_angle(phi, r, l0)
    return ox + r * math.sin(psi), oy - r * math.cos(psi)


@compiled
def leg_angle_of_virtual_leg_angle(phi_c: float) -> float:
    """The touchdown leg angle phi whose hip-contact line is at phi_c (Table 1): a leg
    landing on its arc (phi >= 0) has phi_c = phi / 2, one landing on its toe
    (phi < 0) phi_c = phi; so phi = 2 phi_c for phi_c >= 0, phi_c otherwise."""
    return 2.0 * phi_c if phi_c >= 0.0 else phi_c


@compiled
def touchdown_height(phi_td: float, r0: float) -> float:
    """Hip height at which the uncompressed leg at angle phi_td meets the ground.

    phi_td >= 0: the circle's lowest point lies on the leg, y = r0 (1 + cos phi_td);
    phi_td < 0: the toe is the leg's lowest point, y = 2 r0 cos phi_td.
    """
    if phi_td >= 0.0:
        return r0 * (1.0 + math.cos(phi_td))
    return 2.0 * r0 * math.cos(phi_td)
