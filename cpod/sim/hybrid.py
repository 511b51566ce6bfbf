"""The hybrid stride's discrete part, shared by the compiled and the scipy paths:
flight to touchdown, choice of the first stance phase, phase switches, the scuff
test and the flight from liftoff to the next apex.  (Section 2 of the paper and the
conventions in docs/model.md.)
"""

from __future__ import annotations

import math

import numpy as np

from cpod.model._jit import compiled
from cpod.model.dynamics import (
    mechanical_energy,
    rolling_leg_shape,
    rolling_stance_rates,
    toe_stance_rates,
)
from cpod.model.geometry import (
    PI,
    leg_angle_of_virtual_leg_angle,
    rolling_contact_x,
    touchdown_height,
)
from cpod.model.slip import slip_foot_offset, slip_leg_length_rate, slip_touchdown_height
from cpod.sim import codes
from cpod.sim.stance import GUARD_FALL, GUARD_LIFTOFF, GUARD_SWITCH

# Touchdown angles this close to 0 [rad] start on the rolling/toe boundary.
BOUNDARY_ANGLE = 1.0e-12


@compiled
def touchdown_leg_angle(angle_deg: float, opts: np.ndarray) -> float:
    """The leg angle phi_td [rad] of a given touchdown angle: the angle itself, or,
    for the C-Pod with the virtual-leg reading, the leg angle whose hip-contact line
    is at that angle (leg_angle_of_virtual_leg_angle)."""
    phi = math.radians(angle_deg)
    if opts[codes.OPT_MODEL] == codes.CPOD and opts[codes.OPT_VIRTUAL_LEG_ANGLE] != 0.0:
        return leg_angle_of_virtual_leg_angle(phi)
    return phi


@compiled
def fall_level(p: np.ndarray, opts: np.ndarray) -> float:
    """Hip height at which the body has fallen [m]: fall_height r0 for the C-Pod,
    fall_height leg_length / 2 for SLIP (the same height for the equivalent SLIP)."""
    unit = p[1] if opts[codes.OPT_MODEL] == codes.CPOD else 0.5 * p[1]
    return opts[codes.OPT_FALL_HEIGHT] * unit


@compiled
def first_stance(phi_td: float, p: np.ndarray, opts: np.ndarray) -> tuple[int, float, float, float]:
    """Phase, hip height and contact at touchdown: (phase, y_td, contact x relative to
    the hip, c).

    C-Pod, phi_td >= 0: rolling stance about the circle's lowest point, y_td = r0 (1 +
    cos phi_td), x_c,td = x + r0 sin phi_td, l_td = (pi - phi_td) r0 (c = l_td).
    phi_td < 0: toe stance with the toe at x + 2 r0 sin phi_td, y_td = 2 r0 cos phi_td.
    SLIP: its stance with the foot at x + L sin phi_td, y_td = L cos phi_td.
    """
    r0 = p[1]
    if opts[codes.OPT_MODEL] == codes.SLIP:
        return (
            codes.SLIP_STANCE,
            slip_touchdown_height(phi_td, r0),
            slip_foot_offset(phi_td, r0),
            0.0,
        )
    y_td = touchdown_height(phi_td, r0)
    if phi_td >= 0.0:
        return codes.ROLLING, y_td, r0 * math.sin(phi_td), (PI - phi_td) * r0
    return codes.TOE, y_td, 2.0 * r0 * math.sin(phi_td), 0.0


@compiled
def flight_to_touchdown(height: float, y_td: float, g: float) -> tuple[float, float]:
    """Ballistic fall from the apex (y = height, vy = 0) to the touchdown height.

    Returns (time of flight, vertical velocity); time is NaN when the apex is at or
    below the touchdown height (status infeasible).
    """
    if not (height > y_td):
        return math.nan, 0.0
    t = math.sqrt(2.0 * (height - y_td) / g)
    return t, -g * t


@compiled
def switch_guard_active(phase: int, opts: np.ndarray) -> bool:
    """Whether the phase can switch to the other C-Pod stance: rolling always, toe
    stance with toe_to_rolling, SLIP never."""
    if phase == codes.ROLLING:
        return True
    return phase == codes.TOE and opts[codes.OPT_TOE_TO_ROLLING] != 0.0


@compiled
def switch_stance(phase: int, c: float, s: np.ndarray, r0: float) -> tuple[int, float, float]:
    """rolling -> toe (the toe stays where the contact was) or toe -> rolling (with
    x_c,td at the toe and l_td = l0).  Returns (phase, c, shift of x_ref)."""
    if phase == codes.ROLLING:
        contact = rolling_contact_x(rolling_leg_shape(s[0], s[1], 0.0, c)[4], c, 0.0)
        return codes.TOE, 0.0, contact
    return codes.ROLLING, PI * r0, 0.0


@compiled
def leaves_boundary_into_other_phase(
    phase: int, c: float, s: np.ndarray, r0: float, opts: np.ndarray
) -> bool:
    """At the rolling/toe boundary (psi_T = 0), whether this phase would cross it at
    once: rolling that would roll past the toe, or (with toe_to_rolling) toe stance
    whose arc would dip below the ground."""
    if phase == codes.ROLLING:
        return rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, r0)[1] < 0.0
    if opts[codes.OPT_TOE_TO_ROLLING] != 0.0:
        return toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, r0)[1] > 0.0
    return False


@compiled
def touchdown_scuffs(phase: int, c: float, s: np.ndarray, r0: float) -> bool:
    """The contact cannot bear load at touchdown: the leg would lengthen at once
    (toe stance and SLIP: d rho_c/dt >= 0; rolling: d(rho_c0 - rho_c)/dt <= 0)."""
    if phase == codes.ROLLING:
        return rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, r0)[0] <= 0.0
    if phase == codes.SLIP_STANCE:
        return slip_leg_length_rate(s[0], s[1], s[2], s[3])[1] >= 0.0
    return toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, r0)[0] >= 0.0


@compiled
def append_phase(code: float, n_tokens: int, last: int, phase: int) -> tuple[float, int, int]:
    """Add a phase to the base-3 phase code unless it repeats the last one."""
    if phase == last:
        return code, n_tokens, last
    return code + phase * float(codes.PHASE_BASE) ** n_tokens, n_tokens + 1, phase


@compiled
def finish_at_apex(
    out: np.ndarray, x_lo: float, s: np.ndarray, t_lo: float, mass: float, g: float
) -> None:
    """Liftoff state into ``out`` and, with vy > 0, the ballistic flight to the next
    apex, the apex-to-apex energy change PE = 100 |E_k - E_k+1| / E_k (section 4) and
    the model's energy error E_model = E1 - E0 + W_damping - W_torque."""
    out[codes.LO_X] = x_lo
    out[codes.LO_Y] = s[1]
    out[codes.LO_VX] = s[2]
    out[codes.LO_VY] = s[3]
    if not (s[3] > 0.0):
        out[codes.STATUS] = codes.NO_APEX
        return
    t_rise = s[3] / g
    out[codes.STATUS] = codes.OK
    # Flight conserves E exactly, so E_k+1 is the liftoff energy.
    out[codes.E1] = mechanical_energy(s[1], s[2], s[3], mass, g)
    out[codes.PE] = 100.0 * abs(out[codes.E0] - out[codes.E1]) / out[codes.E0]
    out[codes.E_MODEL] = out[codes.E1] - out[codes.E0] + out[codes.W_DAMPING] - out[codes.W_TORQUE]
    out[codes.APEX_HEIGHT_NEXT] = s[1] + 0.5 * s[3] * t_rise
    out[codes.APEX_SPEED_NEXT] = s[2]
    out[codes.T_APEX_NEXT] = t_lo + t_rise
    out[codes.X_APEX_NEXT] = x_lo + s[2] * t_rise


@compiled
def settle_on_boundary(
    phase: int, c: float, s: np.ndarray, r0: float, opts: np.ndarray, n_switches: int
) -> tuple[int, float, float, int]:
    """At the rolling/toe boundary, switch (in zero time) as long as the current phase
    would leave it into the other one; more than opts' max_switches is Zeno chattering.

    ``s[0]`` is moved to the new phase's x_ref.  Returns (phase, c, total shift of
    x_ref, switch count).
    """
    shift = 0.0
    while n_switches <= opts[codes.OPT_MAX_SWITCHES] and leaves_boundary_into_other_phase(
        phase, c, s, r0, opts
    ):
        phase, c, dx = switch_stance(phase, c, s, r0)
        s[0] -= dx
        shift += dx
        n_switches += 1
    return phase, c, shift, n_switches


@compiled
def cross_boundary(
    phase: int, c: float, s: np.ndarray, r0: float, opts: np.ndarray, n_switches: int
) -> tuple[int, float, float, int]:
    """The switch guard fired: change phase, then settle on the boundary."""
    phase, c, dx = switch_stance(phase, c, s, r0)
    s[0] -= dx
    phase, c, shift, n_switches = settle_on_boundary(phase, c, s, r0, opts, n_switches + 1)
    return phase, c, dx + shift, n_switches


@compiled
def begin_stride(
    height: float,
    speed: float,
    angle_deg: float,
    x0: float,
    p: np.ndarray,
    opts: np.ndarray,
    out: np.ndarray,
    s: np.ndarray,
    ground: np.ndarray,
) -> tuple[bool, int, float, float, float, int, int]:
    """Reset ``out``, fly from the apex to touchdown and choose the first stance phase.

    Writes the touchdown state and, if the stride ends before stance (infeasible,
    fall, scuff, zeno at touchdown), its status.  ``s`` receives the stance state (xi,
    y, vx, vy, 0, 0) and ``ground`` the start of the ground reaction's extremes.
    Returns (goes on into stance, phase, c, x_ref, t_td, switches, mask of the guards
    that are zero by construction at touchdown).
    """
    mass, r0, g = p[0], p[1], p[3]
    out[:] = math.nan
    out[codes.PHASES] = 0.0
    out[codes.N_SWITCHES] = 0.0
    out[codes.ERR_CODE] = codes.ERR_NONE
    out[codes.N_STEPS] = 0.0
    out[codes.E0] = mechanical_energy(height, speed, 0.0, mass, g)
    ground[0], ground[1], ground[2] = math.inf, 0.0, math.nan
    phi_td = touchdown_leg_angle(angle_deg, opts)
    phase, y_td, ahead, c = first_stance(phi_td, p, opts)
    t_td, vy_td = flight_to_touchdown(height, y_td, g)
    if math.isnan(t_td):
        out[codes.STATUS] = codes.INFEASIBLE
        return False, codes.FLIGHT, 0.0, 0.0, 0.0, 0, 0
    x_td = x0 + speed * t_td
    out[codes.T_TOUCHDOWN] = t_td
    out[codes.TD_X] = x_td
    out[codes.TD_Y] = y_td
    out[codes.TD_VX] = speed
    out[codes.TD_VY] = vy_td
    x_ref = x_td + ahead
    s[0] = -ahead  # not x_td - x_ref: the stance must not see where the stride began
    s[1] = y_td
    s[2] = speed
    s[3] = vy_td
    s[4] = s[5] = 0.0
    n_switches = 0
    zero_at_start = 1 << GUARD_LIFTOFF
    # A leg held nearly horizontal meets the ground below the fall height.
    if not (y_td > fall_level(p, opts)):
        out[codes.STATUS] = codes.FALL
        return False, phase, c, x_ref, t_td, n_switches, zero_at_start
    # The toe is the circle's lowest point: rolling or toe stance, as the motion says.
    # Within BOUNDARY_ANGLE of 0 the toe's circle angle (phi_td) is below what its
    # computed value resolves, so such a touchdown is treated as on the boundary too
    # (continuous as phi_td -> 0, and what a grid's rounding residue near 0 needs).
    if abs(phi_td) <= BOUNDARY_ANGLE and phase != codes.SLIP_STANCE:
        phase, c, shift, n_switches = settle_on_boundary(phase, c, s, r0, opts, n_switches)
        x_ref += shift
        zero_at_start |= 1 << GUARD_SWITCH
        out[codes.N_SWITCHES] = n_switches
        if n_switches > opts[codes.OPT_MAX_SWITCHES]:
            out[codes.STATUS] = codes.ZENO
            return False, phase, c, x_ref, t_td, n_switches, zero_at_start
    if touchdown_scuffs(phase, c, s, r0):
        out[codes.STATUS] = codes.SCUFF
        return False, phase, c, x_ref, t_td, n_switches, zero_at_start
    return True, phase, c, x_ref, t_td, n_switches, zero_at_start


@compiled
def end_of_stance_phase(
    what: int,
    err: int,
    t: float,
    t_td: float,
    phase: int,
    c: float,
    s: np.ndarray,
    x_ref: float,
    p: np.ndarray,
    opts: np.ndarray,
    n_switches: int,
    phases_code: float,
    steps: int,
    ground: np.ndarray,
    out: np.ndarray,
) -> tuple[bool, int, float, float, int, int]:
    """Act on how a stance phase ended (a guard index, REACHED_END or FAILED): write
    the stride's status, or switch phase; the phases so far, the steps taken, the
    ledger's integrals and the ground reaction's extremes go into ``out`` either way.
    Returns (stride over, phase, c, x_ref, switches, mask of the new phase's guards
    that are zero by construction)."""
    out[codes.PHASES] = phases_code
    out[codes.N_STEPS] = steps
    out[codes.N_SWITCHES] = n_switches
    out[codes.W_DAMPING] = s[4]
    out[codes.W_TORQUE] = s[5]
    out[codes.MIN_NORMAL_FORCE] = ground[0] if ground[0] < math.inf else math.nan
    out[codes.MAX_FRICTION_RATIO] = ground[1]
    if what == codes.FAILED:
        out[codes.STATUS] = codes.ERROR
        out[codes.ERR_CODE] = err
        out[codes.ERR_TIME] = t
    elif what == codes.REACHED_END:
        out[codes.STATUS] = codes.NO_LIFTOFF
    elif what == GUARD_FALL:
        out[codes.STATUS] = codes.FALL
    elif what == GUARD_LIFTOFF:
        out[codes.T_STANCE] = t - t_td
        finish_at_apex(out, x_ref + s[0], s, t, p[0], p[3])
    else:
        phase, c, shift, n_switches = cross_boundary(phase, c, s, p[1], opts, n_switches)
        out[codes.N_SWITCHES] = n_switches
        if n_switches <= opts[codes.OPT_MAX_SWITCHES]:
            return False, phase, c, x_ref + shift, n_switches, 1 << GUARD_SWITCH
        out[codes.STATUS] = codes.ZENO
    return True, phase, c, x_ref, n_switches, 0
