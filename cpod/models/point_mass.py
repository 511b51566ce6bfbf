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
def bounded_by_half_plane(lo: float, hi: float, a: float, b: float) -> tuple[float, float]:
    """The interval [lo, hi] of T cut to a T <= b (empty: lo > hi)."""
    if a > 0.0:
        return lo, min(hi, b / a)
    if a < 0.0:
        return max(lo, b / a), hi
    if b < 0.0:
        return math.inf, -math.inf
    return lo, hi


@compiled
def friction_cone_bounds(
    force: float, ux: float, uy: float, along: float, mu: float
) -> tuple[float, float]:
    """The tangential forces T in [min(0, T_hip), max(0, T_hip)] (T_hip = ``along`` =
    tau / rho_c) that keep R = F u + T t in the friction cone |R_x| <= mu R_y
    (docs/model.md, *Contact*): R_x = F u_x + T u_y, R_y = F u_y - T u_x, so the cone
    is T (u_y + mu u_x) <= F (mu u_y - u_x) and T (u_y - mu u_x) >= -F (mu u_y + u_x);
    with mu = inf, R_y >= 0: T u_x <= F u_y.  Returns (lo, hi), lo > hi if none."""
    lo, hi = min(0.0, along), max(0.0, along)
    if mu == math.inf:
        return bounded_by_half_plane(lo, hi, ux, force * uy)
    lo, hi = bounded_by_half_plane(lo, hi, uy + mu * ux, force * (mu * uy - ux))
    return bounded_by_half_plane(lo, hi, mu * ux - uy, force * (mu * uy + ux))


@compiled
def slip_margin(force: float, ux: float, uy: float, along: float, mu: float) -> float:
    """How far [rad] the reaction can stay inside the friction cone: atan(mu) minus the
    smallest angle from the vertical of any R = F u + T t with T between 0 and the
    hip's T_hip = ``along``; slip where it falls below 0.  R's angle from the vertical
    is theta + atan2(T, F), theta = atan2(u_x, u_y), so the reachable angles are an
    interval; with F >= 0 it stays defined as F falls to 0 (a guard that does not
    vanish with F)."""
    theta = math.atan2(ux, uy)
    turn = math.atan2(along, max(force, 0.0))
    low, high = theta + min(0.0, turn), theta + max(0.0, turn)
    nearest = 0.0 if low <= 0.0 <= high else min(abs(low), abs(high))
    return math.atan(mu) - nearest


@compiled
def traction_limited_torque(
    force: float, vc_x: float, vc_y: float, rho_c: float, torque: float, mu: float
) -> float:
    """tau_eff [N m]: the hip torque in [min(0, tau), max(0, tau)] nearest to ``torque``
    that keeps the ground reaction in the friction cone (friction_cone_bounds); the
    motor loses torque to what the ground holds, never gains it.  Where no torque does
    (slip), the bound nearest the cone."""
    if torque == 0.0:
        return 0.0
    ux, uy = -vc_x / rho_c, -vc_y / rho_c
    along = torque / rho_c
    lo, hi = friction_cone_bounds(force, ux, uy, along, mu)
    if lo <= along <= hi:
        return torque
    return min(max(along, lo), hi) * rho_c


@compiled
def stance_slip_margin(load: tuple[float, float, float, float, float], p) -> float:
    """slip_margin of a model's stance ``load`` (F, v_c,x, v_c,y, rho_c, rate) with the
    hip torque p.hip_torque and friction p.friction; +1 without a friction limit."""
    if p.friction == math.inf:
        return 1.0
    force, vc_x, vc_y, rho_c, _ = load
    ux, uy = -vc_x / rho_c, -vc_y / rho_c
    return slip_margin(force, ux, uy, p.hip_torque / rho_c, p.friction)


@compiled
def point_mass_derivatives(
    load: tuple[float, float, float, float, float], vx: float, vy: float, p, extras: bool
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """d/dt (xi, y, vx, vy) and of the ledger (W_damping, W_torque, the spring's and
    the damper's power beyond W_damping, the time the torque is limited) of a point
    mass on a leg whose ``load`` is (F, v_c,x, v_c,y, rho_c, d delta/dt) (a model's
    stance load: force along v_c, spring and damper, deflection rate), with the hip
    torque p.hip_torque cut to the friction cone of p.friction
    (traction_limited_torque); then, with ``extras``, the normal force F_y, the
    friction ratio |F_x / F_y| of the reaction applied (mu where the limit acts) and
    the rate; without, those three are 0.  ``p`` has mass, g, damping, hip_torque,
    friction.

    The ledger's powers (docs/model.md, *Energy ledger*): with u . v the hip's speed
    along the leg, the spring's (F - c delta') u . v and the damper's c delta' u . v
    + c delta'^2, which is 0 where the contact is fixed (u . v = -delta')."""
    force, vc_x, vc_y, rho_c, rate = load
    torque = p.hip_torque
    if torque != 0.0:
        torque = traction_limited_torque(force, vc_x, vc_y, rho_c, torque, p.friction)
    limited = 1.0 if torque != p.hip_torque else 0.0
    ax, ay = stance_acceleration(vc_x, vc_y, rho_c, force, torque, p.mass, p.g)
    fy = ratio = 0.0
    if extras:
        fx, fy = ground_reaction(vc_x, vc_y, rho_c, force, torque)
        ratio = p.friction if limited != 0.0 else friction_ratio(fx, fy, vc_x, vc_y)
        # (within the cone by construction, but for rounding where F reaches 0 and
        # where a slip is located)
        ratio, fy = min(ratio, p.friction), max(fy, 0.0)
    power = torque_power(vc_x, vc_y, rho_c, torque, vx, vy) if torque != 0.0 else 0.0
    along_leg = -(vc_x * vx + vc_y * vy) / rho_c  # u . v
    damper = p.damping * rate
    dissipation = damper * rate if p.damping != 0.0 else 0.0
    spring_power = (force - damper) * along_leg
    damper_power = damper * along_leg + dissipation
    return (vx, vy, ax, ay, dissipation, power, spring_power, damper_power, limited,
            fy, ratio, rate)  # fmt: skip
