"""A point mass on a massless leg in stance: what every planar model of cpod shares
(the body's acceleration, the ground reaction, the ledger's power terms, the energy).

The leg pushes along its virtual leg v_c (contact - hip) with force F and, with a hip
torque tau, perpendicular to it with tau / rho_c (docs/model.md, section 7).
"""

from __future__ import annotations

import math

from cpod.models._jit import compiled


@compiled
def stance_acceleration(
    vc_x: float, vc_y: float, rho_c: float, force: float, torque: float, mass: float, g: float
) -> tuple[float, float]:
    """Section 3 with the hip torque of TD-SLIP: a = (F u + (tau / rho_c) t) / m - g e_y,
    u = -v_c / rho_c the unit virtual leg from the contact to the hip and
    t = (u_y, -u_x) perpendicular to it (docs/model.md, *Hip torque*)."""
    scale = force / (mass * rho_c)
    ax, ay = -vc_x * scale, -vc_y * scale - g
    if torque != 0.0:  # (skipped, the lossless leg's arithmetic is the paper's exactly)
        turn = torque / (mass * rho_c * rho_c)
        ax -= vc_y * turn
        ay += vc_x * turn
    return ax, ay


@compiled
def ground_reaction(
    vc_x: float, vc_y: float, rho_c: float, force: float, torque: float
) -> tuple[float, float]:
    """The ground's force on the leg (and so on the body), F u + (tau / rho_c) t [N]:
    (F_x, F_y), F_y the normal force."""
    ux, uy = -vc_x / rho_c, -vc_y / rho_c
    along = torque / rho_c
    return force * ux + along * uy, force * uy - along * ux


@compiled
def torque_power(
    vc_x: float, vc_y: float, rho_c: float, torque: float, vx: float, vy: float
) -> float:
    """Power of the hip torque on the body, (tau / rho_c) t . v [W] (eq. of W_torque)."""
    return torque * (vc_x * vy - vc_y * vx) / (rho_c * rho_c)


@compiled
def mechanical_energy(y: float, vx: float, vy: float, mass: float, g: float) -> float:
    """Section 4: E = m (vx^2 + vy^2) / 2 + m g y, ground at y = 0 (no spring energy)."""
    return 0.5 * mass * (vx * vx + vy * vy) + mass * g * y


@compiled
def friction_ratio(fx: float, fy: float, vc_x: float, vc_y: float) -> float:
    """|F_x / F_y|, the friction coefficient the contact needs; inf where F_y = 0 but
    F_x is not.  Where the whole reaction vanishes (the undamped leg at liftoff) its
    limit without torque, the virtual leg's slope |v_c,x / v_c,y|."""
    if fy != 0.0:
        return abs(fx / fy)
    if fx != 0.0:
        return math.inf
    return abs(vc_x / vc_y)


@compiled
def point_mass_derivatives(
    force: float,
    vc_x: float,
    vc_y: float,
    rho_c: float,
    rate: float,
    vx: float,
    vy: float,
    p,
    extras: bool,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """d/dt (xi, y, vx, vy, W_damping, W_torque) of a point mass on a leg of force
    ``force`` along v_c (deflection rate ``rate``) and the hip torque p.hip_torque,
    then, with ``extras``, the normal force F_y, the friction ratio |F_x / F_y| and
    ``rate``; without, those three are 0.  ``p`` has mass, g, damping, hip_torque."""
    torque = p.hip_torque
    ax, ay = stance_acceleration(vc_x, vc_y, rho_c, force, torque, p.mass, p.g)
    fy = ratio = 0.0
    if extras:
        fx, fy = ground_reaction(vc_x, vc_y, rho_c, force, torque)
        ratio = friction_ratio(fx, fy, vc_x, vc_y)
    power = torque_power(vc_x, vc_y, rho_c, torque, vx, vy) if torque != 0.0 else 0.0
    dissipation = p.damping * rate * rate if p.damping != 0.0 else 0.0
    return vx, vy, ax, ay, dissipation, power, fy, ratio, rate
