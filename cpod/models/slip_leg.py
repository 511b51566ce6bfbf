"""The SLIP baseline: a point mass on a massless telescoping leg, the model the
paper contrasts its half-circular leg with (docs/model.md, *SLIP*).

Functions take the hip position relative to the foot (x - x_f, y) and, where the
damper needs it, the hip velocity; lengths in m, forces in N.
"""

from __future__ import annotations

import math

from cpod.models._jit import compiled


@compiled
def slip_touchdown_height(phi_td: float, leg_length: float) -> float:
    """Hip height at which the leg at angle phi_td (from the vertical) meets the
    ground: y = L cos phi_td."""
    return leg_length * math.cos(phi_td)


@compiled
def slip_foot_offset(phi_td: float, leg_length: float) -> float:
    """Foot x relative to the hip at touchdown, L sin phi_td (> 0: ahead)."""
    return leg_length * math.sin(phi_td)


@compiled
def slip_leg_length_rate(xi: float, y: float, vx: float, vy: float) -> tuple[float, float]:
    """The leg's length rho = |hip - foot| and its rate d rho/dt: (rho, rho')."""
    rho = math.sqrt(xi * xi + y * y)  # (lengths of order 1 m: no hypot scaling needed)
    return rho, (xi * vx + y * vy) / rho


@compiled
def slip_stance_load(
    xi: float,
    y: float,
    vx: float,
    vy: float,
    leg_length: float,
    stiffness: float,
    damping: float,
) -> tuple[float, float, float, float, float]:
    """Leg force F = k (L - rho) + c (-rho'), the virtual leg v_c = foot - hip and
    the compression rate: (F, v_c,x, v_c,y, rho, d delta/dt) with delta = L - rho."""
    rho, rho_rate = slip_leg_length_rate(xi, y, vx, vy)
    force = stiffness * (leg_length - rho)
    if damping != 0.0:
        force -= damping * rho_rate
    return force, -xi, -y, rho, -rho_rate


@compiled
def slip_small_compression_stance_time(mass: float, stiffness: float) -> float:
    """Stance time of a SLIP bouncing vertically with a vanishing compression: half
    the spring-mass period, pi sqrt(m / k) [s]."""
    return math.pi * math.sqrt(mass / stiffness)
