"""The half-circular leg in stance (paper, sections 2-3): its force on the body, and the
kinematic rates that decide the phase changes (scuffing, rolling <-> toe).

All functions take the hip state (x, y, vx, vy) and the phase's contact data:
rolling stance the touchdown values (x_c,td, l_td), toe stance the toe position x_t.
"""

from __future__ import annotations

import math

import numpy as np

from cpod.models._jit import compiled
from cpod.models.geometry import (
    PI,
    angle_minus_known_sine,
    compressed_arc_length,
    double_angle,
    rolling_contact_offset,
    rolling_half_arc,
    rolling_radius,
    rolling_toe_circle_angle_half,
    rolling_virtual_leg_length,
    toe_half_arc,
    toe_stance_radius,
)
from cpod.models.stiffness import castigliano_stiffness_trig, leg_force, rest_leg_length

# Gauss-Legendre nodes on [-1, 1] for the toe stance's spring energy (its force is
# smooth in rho_c: 16 nodes reach rounding over any deflection of a running stride).
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(16)


@compiled(inline=True)
def rolling_leg_shape(
    x: float, y: float, x_ctd: float, l_td: float
) -> tuple[float, float, float, float, float, float]:
    """Rolling stance configuration from the hip (Table 1):
    (u, sin u, cos u, r, l, rho_c) with u = (pi - phi) / 2."""
    u, sin_u, cos_u = rolling_half_arc(x, y, x_ctd, l_td)
    r = rolling_radius(y, sin_u)
    return u, sin_u, cos_u, r, compressed_arc_length(r, u), rolling_virtual_leg_length(y, sin_u)


@compiled(inline=True)
def rolling_spring(
    x: float, y: float, x_ctd: float, l_td: float, r0: float, EI: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """The spring's force in rolling stance and its virtual leg v_c = contact - hip,
    with the half arc u of eq. (1) and the arc's radius and length:
    (F, v_c,x, v_c,y, rho_c, u, sin u, cos u, r, l).

    F = k(r, l) delta with delta = rho_c0(l) - rho_c, eqs. (2)-(3), and the compressed
    arc's central angle l / r = 2u; the contact lies on the ground below the circle's
    centre, so v_c = (r sin phi, -y).
    """
    u, sin_u, cos_u, r, l, rho_c = rolling_leg_shape(x, y, x_ctd, l_td)
    sin_t, cos_t = double_angle(sin_u, cos_u)
    k = castigliano_stiffness_trig(r, 2.0 * u, sin_t, cos_t, EI)
    force = leg_force(k, rest_leg_length(l, r0), rho_c)
    return force, rolling_contact_offset(r, sin_u, cos_u), -y, rho_c, u, sin_u, cos_u, r, l


@compiled(inline=True)
def rolling_load_on_arc(
    x: float, y: float, vx: float, vy: float, x_ctd: float, l_td: float, p, with_rate: bool
) -> tuple[tuple[float, float, float, float, float], float, float, float]:
    """rolling_stance_load's load, then the half arc u, radius r and length l it was
    computed on."""
    damping = p.damping
    force, vc_x, vc_y, rho_c, u, sin_u, cos_u, r, l = rolling_spring(x, y, x_ctd, l_td, p.r0, p.EI)
    rate = 0.0
    if damping != 0.0 or with_rate:
        arc = (u, sin_u, cos_u)
        rate = rolling_rates_on_arc(x, y, vx, vy, x_ctd, l_td, p.r0, arc)[0]
    if damping != 0.0:
        force += damping * rate
    return (force, vc_x, vc_y, rho_c, rate), u, r, l


@compiled
def rolling_stance_load(
    x: float, y: float, vx: float, vy: float, x_ctd: float, l_td: float, p, with_rate: bool
) -> tuple[float, float, float, float, float]:
    """Leg force in rolling stance, its virtual leg v_c = contact - hip and the
    deflection rate: (F, v_c,x, v_c,y, rho_c, d delta/dt).

    F = k(r, l) delta + c d delta/dt (rolling_spring and the damper), with r0, EI and
    c = damping from ``p`` (the C-Pod's parameter record).  The rate is computed
    (through eq. 1) for a damped leg or ``with_rate``; it is 0 otherwise.
    """
    return rolling_load_on_arc(x, y, vx, vy, x_ctd, l_td, p, with_rate)[0]


@compiled
def rolling_load_and_guards(
    x: float, y: float, vx: float, vy: float, x_ctd: float, l_td: float, p
) -> tuple[tuple[float, float, float, float, float], float, float]:
    """rolling_stance_load (with its rate) and the two rolling-stance guards of
    rolling_guard_values, from one solve of eq. (1): (load, delta, psi_T)."""
    load, u, r, l = rolling_load_on_arc(x, y, vx, vy, x_ctd, l_td, p, True)
    return load, rest_leg_length(l, p.r0) - load[3], rolling_toe_circle_angle_half(u, r, PI * p.r0)


@compiled
def rolling_stance_force(
    x: float, y: float, x_ctd: float, l_td: float, r0: float, EI: float
) -> tuple[float, float, float, float]:
    """The undamped leg's (F, v_c,x, v_c,y, rho_c) in rolling stance (rolling_spring)."""
    return rolling_spring(x, y, x_ctd, l_td, r0, EI)[:4]


@compiled(inline=True)
def toe_leg_shape(
    x: float, y: float, x_t: float, l0: float
) -> tuple[float, float, float, float, float]:
    """Toe stance configuration from the hip: (s, sin s, cos s, r, rho_c), with
    s = l0 / (2 r) half the leg's central angle."""
    dx = x_t - x
    rho_c = math.sqrt(dx * dx + y * y)  # lengths of order 0.1 m: no hypot scaling needed
    s, sin_s, cos_s = toe_half_arc(rho_c, l0)
    return s, sin_s, cos_s, toe_stance_radius(l0, s), rho_c


@compiled(inline=True)
def toe_spring(
    x: float, y: float, x_t: float, r0: float, EI: float
) -> tuple[float, float, float, float]:
    """The spring's force in toe stance, where the leg is a radial spring about the
    fixed toe, and its virtual leg v_c = [x_t, 0] - [x, y]: (F, v_c,x, v_c,y, rho_c).

    The compressed arc is the whole leg, l = l0 = pi r0, of central angle 2s, and
    rho_c0 = 2 r0 is constant.
    """
    l0 = PI * r0
    s, sin_s, cos_s, r, rho_c = toe_leg_shape(x, y, x_t, l0)
    sin_t, cos_t = double_angle(sin_s, cos_s)
    k = castigliano_stiffness_trig(r, 2.0 * s, sin_t, cos_t, EI)
    return leg_force(k, rest_leg_length(l0, r0), rho_c), x_t - x, -y, rho_c


@compiled
def toe_stance_load(
    x: float, y: float, vx: float, vy: float, x_t: float, r0: float, EI: float, damping: float
) -> tuple[float, float, float, float, float]:
    """Leg force in toe stance, spring (toe_spring) and damper: (F, v_c,x, v_c,y,
    rho_c, d delta/dt), with d delta/dt = -d rho_c/dt (rho_c0 = 2 r0 is constant)."""
    force, vc_x, vc_y, rho_c = toe_spring(x, y, x_t, r0, EI)
    dx = x_t - x
    rate = (dx * vx - y * vy) / rho_c
    if damping != 0.0:
        force += damping * rate
    return force, vc_x, vc_y, rho_c, rate


@compiled
def toe_stance_force(
    x: float, y: float, x_t: float, r0: float, EI: float
) -> tuple[float, float, float, float]:
    """The undamped leg's (F, v_c,x, v_c,y, rho_c) in toe stance (toe_spring)."""
    return toe_spring(x, y, x_t, r0, EI)


@compiled
def rolling_stance_rates(
    x: float, y: float, vx: float, vy: float, x_ctd: float, l_td: float, r0: float
) -> tuple[float, float]:
    """Time derivatives in rolling stance of the deflection delta = rho_c0 - rho_c and
    of the toe's circle angle psi_T, by implicit differentiation of eq. (1)
    (rolling_rates_on_arc)."""
    return rolling_rates_on_arc(x, y, vx, vy, x_ctd, l_td, r0, rolling_half_arc(x, y, x_ctd, l_td))


@compiled
def rolling_rates_on_arc(
    x: float,
    y: float,
    vx: float,
    vy: float,
    x_ctd: float,
    l_td: float,
    r0: float,
    arc: tuple[float, float, float],
) -> tuple[float, float]:
    """rolling_stance_rates given the half arc of eq. (1), ``arc`` = (u, sin u, cos u).

    With q = D / y = ratio(u): u' = q' / ratio'(u), ratio'(u) = 2 - N cos u / sin^3 u,
    N = 2u - sin 2u; then r = y / (2 sin^2 u), l = 2 u r, rho_c = y / sin u,
    psi_T = -2u + l0 / r are differentiated directly.
    """
    u, s, c = arc
    l0 = PI * r0
    d = x - x_ctd + l_td
    q_rate = (vx * y - d * vy) / (y * y)
    u_rate = q_rate / (2.0 - angle_minus_known_sine(2.0 * u, 2.0 * s * c) * c / (s * s * s))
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
    s, sin_s, cos_s = toe_half_arc(rho_c, l0)
    s_rate = rho_rate * s * s / (l0 * (s * cos_s - sin_s))
    return rho_rate, phi_c_rate + s_rate


@compiled
def rolling_guard_values(
    x: float, y: float, x_ctd: float, l_td: float, r0: float
) -> tuple[float, float]:
    """The two rolling-stance guards from one leg-angle solve: the deflection
    delta = rho_c0 - rho_c (liftoff when it falls to 0) and the toe's circle angle
    psi_T = phi - pi + l0 / r (> 0 while the toe is beyond the contact)."""
    u, _, _, r, l, rho_c = rolling_leg_shape(x, y, x_ctd, l_td)
    return rest_leg_length(l, r0) - rho_c, rolling_toe_circle_angle_half(u, r, PI * r0)


@compiled
def rolling_deflection(x: float, y: float, x_ctd: float, l_td: float, r0: float) -> float:
    """delta = rho_c0 - rho_c in rolling stance; the leg lifts off when it falls to 0."""
    return rolling_guard_values(x, y, x_ctd, l_td, r0)[0]


@compiled
def rolling_toe_circle_angle(x: float, y: float, x_ctd: float, l_td: float, r0: float) -> float:
    """psi_T in rolling stance (> 0 while the toe is beyond the contact)."""
    return rolling_guard_values(x, y, x_ctd, l_td, r0)[1]


@compiled
def toe_stance_toe_circle_angle(x: float, y: float, x_t: float, r0: float) -> float:
    """psi_T = phi_c + beta in toe stance (> 0 once the arc would pass below the ground)."""
    dx = x_t - x
    s = toe_half_arc(math.hypot(dx, y), PI * r0)[0]
    return math.atan2(dx, y) + s - 0.5 * PI


@compiled
def toe_stance_spring_force(rho_c: float, r0: float, EI: float) -> float:
    """The spring's force in toe stance at virtual leg length rho_c [N]: F = k(r, l0)
    (2 r0 - rho_c), eqs. (2)-(3) with l = l0 (toe_spring)."""
    l0 = PI * r0
    s, sin_s, cos_s = toe_half_arc(rho_c, l0)
    sin_t, cos_t = double_angle(sin_s, cos_s)
    k = castigliano_stiffness_trig(toe_stance_radius(l0, s), 2.0 * s, sin_t, cos_t, EI)
    return leg_force(k, rest_leg_length(l0, r0), rho_c)


@compiled
def toe_stance_spring_energy(rho_c: float, r0: float, EI: float) -> float:
    """The toe stance spring's potential energy at rho_c [J]: the integral of its force
    (toe_stance_spring_force) from rho_c to the rest length 2 r0, by 16-point
    Gauss-Legendre quadrature.  The force is radial about the fixed toe and depends on
    rho_c alone, so this is the energy the leg holds exactly (its W_release)."""
    rest = rest_leg_length(PI * r0, r0)
    mid, half = 0.5 * (rest + rho_c), 0.5 * (rest - rho_c)
    total = 0.0
    for i in range(_GAUSS_NODES.shape[0]):
        total += _GAUSS_WEIGHTS[i] * toe_stance_spring_force(mid + half * _GAUSS_NODES[i], r0, EI)
    return half * total


@compiled
def rolling_stance_spring_energy(
    x: float, y: float, x_ctd: float, l_td: float, r0: float, EI: float
) -> float:
    """k delta^2 / 2 at the rolling stance's shape [J], k = k(r, l) of eq. (2) and
    delta = rho_c0(l) - rho_c: the rolling leg's W_release (it has no potential: its
    force field is not conservative, docs/model.md section 4)."""
    force = rolling_spring(x, y, x_ctd, l_td, r0, EI)
    u, sin_u, cos_u, r, l, rho_c = rolling_leg_shape(x, y, x_ctd, l_td)
    return 0.5 * force[0] * (rest_leg_length(l, r0) - rho_c)
