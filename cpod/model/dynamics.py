"""Stance dynamics of the C-Pod body (paper, section 3) and the kinematic rates that
decide the phase changes (scuffing, rolling <-> toe).

All functions take the hip state (x, y, vx, vy) and the phase's contact data:
rolling stance the touchdown values (x_c,td, l_td), toe stance the toe position x_t.
"""

from __future__ import annotations

import math

from cpod.model._jit import compiled
from cpod.model.geometry import (
    PI,
    angle_minus_sine,
    compressed_arc_length,
    rolling_half_arc_angle,
    rolling_radius,
    rolling_virtual_leg_length,
    toe_half_arc_angle,
    toe_stance_radius,
)
from cpod.model.stiffness import leg_force, rest_leg_length


@compiled
def stance_acceleration(
    vc_x: float, vc_y: float, rho_c: float, force: float, mass: float, g: float
) -> tuple[float, float]:
    """Section 3: [x'', y''] = -(v_c / rho_c) F / m + [0, -g]."""
    scale = force / (mass * rho_c)
    return -vc_x * scale, -vc_y * scale - g


@compiled
def rolling_stance_force(
    x: float, y: float, x_ctd: float, l_td: float, r0: float, EI: float
) -> tuple[float, float, float]:
    """Leg force in rolling stance and the virtual leg v_c = contact - hip.

    Returns (F, v_c,x, v_c,y).  The contact lies on the ground below the circle's
    centre, so v_c = (r sin phi, -y) with sin phi = sin 2u.
    """
    u = rolling_half_arc_angle(x, y, x_ctd, l_td)
    r = rolling_radius(y, u)
    l = compressed_arc_length(r, u)
    rho_c = rolling_virtual_leg_length(y, u)
    return leg_force(r, l, rho_c, EI, r0), r * math.sin(2.0 * u), -y


@compiled
def toe_stance_force(
    x: float, y: float, x_t: float, r0: float, EI: float
) -> tuple[float, float, float]:
    """Leg force in toe stance, where the leg is a radial spring about the fixed toe.

    Returns (F, v_c,x, v_c,y) with v_c = [x_t, 0] - [x, y]; the compressed arc is the
    whole leg, l = l0 = pi r0.
    """
    l0 = PI * r0
    vc_x = x_t - x
    rho_c = math.hypot(vc_x, y)
    s = toe_half_arc_angle(rho_c, l0)
    return leg_force(toe_stance_radius(l0, s), l0, rho_c, EI, r0), vc_x, -y


@compiled
def rolling_stance_rates(
    x: float, y: float, vx: float, vy: float, x_ctd: float, l_td: float, r0: float
) -> tuple[float, float]:
    """Time derivatives in rolling stance of the deflection delta = rho_c0 - rho_c and
    of the toe's circle angle psi_T, by implicit differentiation of eq. (1).

    With q = D / y = ratio(u): u' = q' / ratio'(u), ratio'(u) = 2 - N cos u / sin^3 u,
    N = 2u - sin 2u; then r = y / (2 sin^2 u), l = 2 u r, rho_c = y / sin u,
    psi_T = -2u + l0 / r are differentiated directly.
    """
    l0 = PI * r0
    u = rolling_half_arc_angle(x, y, x_ctd, l_td)
    s = math.sin(u)
    c = math.cos(u)
    d = x - x_ctd + l_td
    q_rate = (vx * y - d * vy) / (y * y)
    u_rate = q_rate / (2.0 - angle_minus_sine(2.0 * u) * c / (s * s * s))
    r = y / (2.0 * s * s)
    r_rate = vy / (2.0 * s * s) - y * c * u_rate / (s * s * s)
    l = 2.0 * u * r
    l_rate = 2.0 * (u_rate * r + u * r_rate)
    rho_rate = vy / s - y * c * u_rate / (s * s)
    deflection_rate = math.cos(l / (2.0 * r0)) * l_rate - rho_rate
    psi_rate = -2.0 * u_rate - l0 * r_rate / (r * r)
    return deflection_rate, psi_rate


@compiled
def toe_stance_rates(
    x: float, y: float, vx: float, vy: float, x_t: float, r0: float
) -> tuple[float, float]:
    """Time derivatives in toe stance of rho_c and of the toe's circle angle
    psi_T = phi_c + s - pi/2 (s from sin s / s = rho_c / l0)."""
    l0 = PI * r0
    dx = x_t - x
    rho2 = dx * dx + y * y
    rho_c = math.sqrt(rho2)
    rho_rate = (-dx * vx + y * vy) / rho_c
    phi_c_rate = (-vx * y - dx * vy) / rho2
    s = toe_half_arc_angle(rho_c, l0)
    s_rate = rho_rate * s * s / (l0 * (s * math.cos(s) - math.sin(s)))
    return rho_rate, phi_c_rate + s_rate


@compiled
def rolling_deflection(x: float, y: float, x_ctd: float, l_td: float, r0: float) -> float:
    """delta = rho_c0 - rho_c in rolling stance; the leg lifts off when it falls to 0."""
    u = rolling_half_arc_angle(x, y, x_ctd, l_td)
    return rest_leg_length(compressed_arc_length(rolling_radius(y, u), u), r0) - (
        rolling_virtual_leg_length(y, u)
    )


@compiled
def rolling_toe_circle_angle(x: float, y: float, x_ctd: float, l_td: float, r0: float) -> float:
    """psi_T = -2u + l0 / r in rolling stance (> 0 while the toe is beyond the contact)."""
    u = rolling_half_arc_angle(x, y, x_ctd, l_td)
    return -2.0 * u + PI * r0 / rolling_radius(y, u)


@compiled
def toe_stance_toe_circle_angle(x: float, y: float, x_t: float, r0: float) -> float:
    """psi_T = phi_c + beta in toe stance (> 0 once the arc would pass below the ground)."""
    dx = x_t - x
    s = toe_half_arc_angle(math.hypot(dx, y), PI * r0)
    return math.atan2(dx, y) + s - 0.5 * PI


@compiled
def mechanical_energy(y: float, vx: float, vy: float, mass: float, g: float) -> float:
    """Section 4: E = m (vx^2 + vy^2) / 2 + m g y, ground at y = 0 (no spring energy)."""
    return 0.5 * mass * (vx * vx + vy * vy) + mass * g * y
