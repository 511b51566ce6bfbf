"""The stance phases as an ODE: right-hand side and guard functions.

During stance the state is (xi, y, vx, vy, W_damping, W_torque), xi = x - x_ref, where
x_ref is the touchdown contact x_c,td (rolling stance), the toe x_t (toe stance) or
the foot (SLIP); the last two are the energy ledger's integrals.  Measuring x
from the contact makes every stance computation independent of where the stride
started, and keeps the tolerance scale (atol + rtol |xi|) the same for every stride.
The phase's only other datum, ``c``, is l_td in rolling stance (unused otherwise).
``p`` holds the model's parameters in the kernel's order: (mass, r0, EI, g, damping,
hip_torque) for the C-Pod, (mass, leg_length, stiffness, g, damping, hip_torque) for
SLIP; the phase says which.

Guards, each a function of the state that the event locator drives to zero:
  0  liftoff   rolling: delta = rho_c0 - rho_c falls to 0;  toe: 2 r0 - rho_c falls to 0;
               SLIP: leg_length - rho falls to 0
  1  switch    rolling: psi_T falls to 0 (l = l0, on to the toe);
               toe: psi_T rises to 0 (arc would pass below ground; only with toe_to_rolling)
               SLIP: none
  2  fall      y - fall_height r0 falls to 0 (SLIP: fall_height leg_length / 2)

A guard that is zero by construction where a phase starts (liftoff at touchdown, the
switch guard after a switch) is only zero to rounding there, and a root finder may
converge onto that spurious root at t0.  Such a guard is *desingularized*: tracked as
g(t) / (t - t0), which has the same sign and the same later roots, and whose value at
t0 is the guard's analytic rate (stance_guard_rate), strictly on the quiet side.
"""

from __future__ import annotations

import math

import numpy as np

from cpod.model._jit import compiled
from cpod.model.dynamics import (
    ground_reaction,
    rolling_guard_values,
    rolling_stance_force,
    rolling_stance_load,
    rolling_stance_rates,
    stance_acceleration,
    toe_stance_force,
    toe_stance_load,
    toe_stance_rates,
    toe_stance_toe_circle_angle,
    torque_power,
)
from cpod.model.slip import slip_leg_length_rate, slip_stance_load
from cpod.sim.codes import ROLLING, SLIP_STANCE, TOE

N_GUARDS = 3
GUARD_LIFTOFF = 0
GUARD_SWITCH = 1
GUARD_FALL = 2


@compiled
def stance_load(
    phase: int,
    c: float,
    p: np.ndarray,
    xi: float,
    y: float,
    vx: float,
    vy: float,
    with_rate: bool,
) -> tuple[float, float, float, float, float]:
    """The phase's leg force (spring and p's damper), virtual leg and deflection rate
    at (xi, y, vx, vy): (F, v_c,x, v_c,y, rho_c, d delta/dt), the model's only part in
    the dynamics.  (Without ``with_rate`` an undamped rolling stance skips the rate:
    it is 0.)"""
    if phase == ROLLING:
        return rolling_stance_load(xi, y, vx, vy, 0.0, c, p[1], p[2], p[4], with_rate)
    if phase == TOE:
        return toe_stance_load(xi, y, vx, vy, 0.0, p[1], p[2], p[4])
    return slip_stance_load(xi, y, vx, vy, p[1], p[2], p[4])


@compiled
def spring_only(phase: int, p: np.ndarray) -> bool:
    """Whether the C-Pod's leg has neither damper nor hip torque: its stance
    right-hand side is the spring's alone (SLIP, four times as fast, takes the full
    path: a third branch there would slow the C-Pod's)."""
    return p[4] == 0.0 and p[5] == 0.0 and phase != SLIP_STANCE


@compiled
def stance_derivatives(
    phase: int,
    c: float,
    p: np.ndarray,
    xi: float,
    y: float,
    vx: float,
    vy: float,
    full: bool,
    extras: bool,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """d/dt (xi, y, vx, vy, W_damping, W_torque) in stance, then, with ``extras``, the
    normal force F_y, the friction ratio |F_x / F_y| (friction_ratio) and the
    deflection rate d delta/dt (the liftoff guard's rate); without, those three are 0.

    Without ``full`` (for a C-Pod leg spring_only says has neither damper nor torque)
    only the spring's force is computed.  Callers pass both flags as constants: numba then
    compiles each combination apart, without the other's code, small enough for the
    spring's functions to be inlined (a run-time test cost the lossless leg a fifth of
    its speed).  Scalars in and out: the inner loop creates no array views.
    """
    mass, g = p[0], p[3]
    if not full:
        if phase == ROLLING:
            force, vc_x, vc_y, rho_c = rolling_stance_force(xi, y, 0.0, c, p[1], p[2])
        else:
            force, vc_x, vc_y, rho_c = toe_stance_force(xi, y, 0.0, p[1], p[2])
        ax, ay = stance_acceleration(vc_x, vc_y, rho_c, force, 0.0, mass, g)
        return vx, vy, ax, ay, 0.0, 0.0, 0.0, 0.0, 0.0
    damping, torque = p[4], p[5]
    force, vc_x, vc_y, rho_c, rate = stance_load(phase, c, p, xi, y, vx, vy, extras)
    ax, ay = stance_acceleration(vc_x, vc_y, rho_c, force, torque, mass, g)
    fy = ratio = 0.0
    if extras:
        fx, fy = ground_reaction(vc_x, vc_y, rho_c, force, torque)
        ratio = friction_ratio(fx, fy, vc_x, vc_y)
    power = torque_power(vc_x, vc_y, rho_c, torque, vx, vy) if torque != 0.0 else 0.0
    dissipation = damping * rate * rate if damping != 0.0 else 0.0
    return vx, vy, ax, ay, dissipation, power, fy, ratio, rate


@compiled
def stance_rhs(phase: int, c: float, p: np.ndarray, s: np.ndarray, out: np.ndarray) -> None:
    """d/dt of the stance state into ``out[:6]`` (stance_derivatives on arrays)."""
    out[0], out[1], out[2], out[3], out[4], out[5], _, _, _ = stance_derivatives(
        phase, c, p, s[0], s[1], s[2], s[3], True, False
    )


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
def stance_ground_reaction(
    phase: int, c: float, p: np.ndarray, s: np.ndarray
) -> tuple[float, float]:
    """The normal force F_y [N] and the friction ratio at stance state ``s``."""
    d = stance_derivatives(phase, c, p, s[0], s[1], s[2], s[3], True, True)
    return d[6], d[7]


@compiled
def note_ground_reaction(ground: np.ndarray, fy: float, ratio: float, torque: float) -> None:
    """Keep the smallest normal force F_y in ground[0] and the largest friction ratio
    in ground[1]; ground[2] is the last F_y noted.

    Without torque F_x / F_y = u_x / u_y is the virtual leg's slope whatever the
    force (so the lossless leg's F = 0 at liftoff is no singularity).  With a torque
    F_x does not vanish with F_y: where F_y changes sign the ratio is unbounded, inf.
    """
    if fy < ground[0]:
        ground[0] = fy
    if torque != 0.0 and ground[2] * fy < 0.0:
        ratio = math.inf
    ground[2] = fy
    if ratio > ground[1]:
        ground[1] = ratio


@compiled
def stance_guard_values(
    phase: int, c: float, r0: float, fall_y: float, xi: float, y: float
) -> tuple[float, float, float]:
    """The three guards (see the module docstring) at hip position (xi, y); ``r0`` is
    p[1] (SLIP: the leg length)."""
    if phase == ROLLING:
        liftoff, switch = rolling_guard_values(xi, y, 0.0, c, r0)
    elif phase == SLIP_STANCE:
        liftoff, switch = r0 - math.sqrt(xi * xi + y * y), 1.0
    else:
        liftoff = 2.0 * r0 - math.hypot(xi, y)
        switch = toe_stance_toe_circle_angle(xi, y, 0.0, r0)
    return liftoff, switch, y - fall_y


@compiled
def stance_guard(phase: int, k: int, c: float, r0: float, fall_y: float, s: np.ndarray) -> float:
    """Value of guard ``k`` at state ``s``."""
    return stance_guard_values(phase, c, r0, fall_y, s[0], s[1])[k]


@compiled
def stance_guards(
    phase: int, c: float, r0: float, fall_y: float, s: np.ndarray, out: np.ndarray
) -> None:
    """All three guards into ``out``."""
    out[0], out[1], out[2] = stance_guard_values(phase, c, r0, fall_y, s[0], s[1])


@compiled
def guard_direction(phase: int, k: int) -> int:
    """+1: the guard fires rising through 0; -1: falling through 0."""
    if phase != ROLLING and k == GUARD_SWITCH:
        return 1
    return -1


@compiled
def guard_crossed(direction: int, before: float, after: float) -> bool:
    """A crossing in ``direction`` during a step.  The value before must be strictly on
    the quiet side: a guard that is zero where a phase starts does not fire there."""
    if direction < 0:
        return before > 0.0 and after <= 0.0
    return before < 0.0 and after >= 0.0


@compiled
def stance_guard_rate(phase: int, k: int, c: float, r0: float, s: np.ndarray) -> float:
    """Time derivative of guard ``k`` at state ``s`` (analytic)."""
    if k == GUARD_FALL:
        return s[3]
    if phase == ROLLING:
        deflection_rate, psi_rate = rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, r0)
        return deflection_rate if k == GUARD_LIFTOFF else psi_rate
    if phase == SLIP_STANCE:
        return -slip_leg_length_rate(s[0], s[1], s[2], s[3])[1] if k == GUARD_LIFTOFF else 0.0
    rho_rate, psi_rate = toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, r0)
    return -rho_rate if k == GUARD_LIFTOFF else psi_rate


@compiled
def desingularized(g: float, elapsed: float, rate_at_start: float) -> float:
    """g / (t - t0) for a guard that is zero at the phase start t0; its limit there,
    the guard's rate, at t = t0."""
    if elapsed > 0.0:
        return g / elapsed
    return rate_at_start


@compiled
def as_seen(g: float, k: int, elapsed: float, zero_at_start: int, rate_at_start: float) -> float:
    """Guard k's value as the event locator sees it: desingularized if bit k of
    ``zero_at_start`` says it was zero by construction at the phase start."""
    if zero_at_start & (1 << k):
        return desingularized(g, elapsed, rate_at_start)
    return g


@compiled
def phase_guard(
    phase: int,
    k: int,
    c: float,
    r0: float,
    fall_y: float,
    s: np.ndarray,
    elapsed: float,
    zero_at_start: int,
    rate_at_start: float,
) -> float:
    """Guard k at state s, as the event locator sees it (see as_seen)."""
    return as_seen(
        stance_guard(phase, k, c, r0, fall_y, s), k, elapsed, zero_at_start, rate_at_start
    )
