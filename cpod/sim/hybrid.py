"""The hybrid stride's discrete part, over any model, shared by the compiled and the
scipy paths: flight to touchdown, the first stance phase, phase switches (and
settling on a phase boundary), the scuff test and the flight from liftoff to the next
apex.  (Section 2 of the paper and the conventions in docs/model.md.)  The model says
what each of its guards means (cpod.models.protocol.GuardAction); this module acts on it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cpod.models._jit import compiled
from cpod.models.protocol import FLIGHT, GuardAction
from cpod.sim import codes
from cpod.sim.codes import Ending
from cpod.sim.integrate import PhaseEnd


class Contact(NamedTuple):
    """The stance phase a stride is in: ``phase`` and its contact datum ``c`` (the
    model's), ``x_ref`` [m], the phase switches so far, and the mask of guards zero by
    construction where the phase starts."""

    phase: int
    c: float
    x_ref: float
    n_switches: int
    zero_guards: int


class NextPhase(NamedTuple):
    """What follows a stance phase (end_of_stance_phase, begin_stride): whether the
    stride is over, else the stance phase it goes on in."""

    done: bool
    contact: Contact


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
def phase_base(model) -> float:
    """The phase code's base: one digit per phase of the model, 0 for none."""
    return float(model.n_phases() + 1)


@compiled
def append_phase(
    code: float, n_tokens: int, last: int, phase: int, base: float
) -> tuple[float, int, int]:
    """Add a phase to the phase code (digits of ``base``) unless it repeats the last."""
    if phase == last:
        return code, n_tokens, last
    return code + phase * base**n_tokens, n_tokens + 1, phase


@compiled
def close_ledger(out: np.ndarray, s: np.ndarray, p) -> None:
    """The model's energy error E_model = E1 - E0 + W_damping - W_torque + W_release
    and its two parts (docs/model.md, *Energy ledger*): the spring's, its work on the
    body + W_release, and the damper's, its work + W_damping.  Without damper and
    torque the body's energy changes by the spring's work alone: E_spring = E_model."""
    e_model = out[codes.E1] - out[codes.E0] + out[codes.W_DAMPING] - out[codes.W_TORQUE]
    if out[codes.W_RELEASE] != 0.0:  # (0 for a leg that lifts off at rest length)
        e_model += out[codes.W_RELEASE]
    out[codes.E_MODEL] = e_model
    if p.damping == 0.0 and p.hip_torque == 0.0:
        out[codes.E_SPRING], out[codes.E_DAMPER] = e_model, 0.0
    else:
        out[codes.E_SPRING] = s[codes.S_SPRING_WORK] + out[codes.W_RELEASE]
        out[codes.E_DAMPER] = s[codes.S_DAMPER_WORK]


@compiled
def finish_at_apex(model, out: np.ndarray, x_lo: float, s: np.ndarray, t_lo: float, p) -> None:
    """Liftoff state into ``out`` and, with vy > 0, the ballistic flight to the next
    apex, the apex-to-apex energy change PE = 100 |E_k - E_k+1| / E_k (section 4) and
    the energy ledger (close_ledger; W_release must be in ``out``)."""
    out[codes.LO_X] = x_lo
    out[codes.LO_Y] = s[1]
    out[codes.LO_VX] = s[2]
    out[codes.LO_VY] = s[3]
    if not (s[3] > 0.0):
        out[codes.STATUS] = codes.NO_APEX
        return
    t_rise = s[3] / p.g
    out[codes.STATUS] = codes.OK
    # Flight conserves E exactly, so E_k+1 is the liftoff energy.
    out[codes.E1] = model.energy(s[1], s[2], s[3], p)
    out[codes.PE] = 100.0 * abs(out[codes.E0] - out[codes.E1]) / out[codes.E0]
    close_ledger(out, s, p)
    out[codes.APEX_HEIGHT_NEXT] = s[1] + 0.5 * s[3] * t_rise
    out[codes.APEX_SPEED_NEXT] = s[2]
    out[codes.T_APEX_NEXT] = t_lo + t_rise
    out[codes.X_APEX_NEXT] = x_lo + s[2] * t_rise


@compiled
def moved_by(at: Contact, shift: float) -> Contact:
    """``at`` with its x_ref ``shift`` further on [m]."""
    return Contact(at.phase, at.c, at.x_ref + shift, at.n_switches, at.zero_guards)


@compiled
def settle_on_boundary(model, at: Contact, s: np.ndarray, p, opts) -> tuple[Contact, float]:
    """On a phase boundary, switch (in zero time) as long as the current phase would
    leave it into the other one; more than opts.max_switches is Zeno chattering.
    ``s[0]`` is moved to the new phase's x_ref.  Returns the phase (its x_ref not yet
    moved) and the total shift of x_ref."""
    phase, c, x_ref, n_switches, zero = at
    shift = 0.0
    while n_switches <= opts.max_switches and model.leaves_boundary(phase, c, s, p, opts):
        new = model.switch_phase(phase, c, s, p)
        phase, c, zero = new.phase, new.c, new.zero_guards
        s[0] -= new.shift
        shift += new.shift
        n_switches += 1
    return Contact(phase, c, x_ref, n_switches, zero), shift


@compiled
def cross_boundary(model, at: Contact, s: np.ndarray, p, opts) -> Contact:
    """A switch guard fired: change phase, then settle on the boundary."""
    new = model.switch_phase(at.phase, at.c, s, p)
    s[0] -= new.shift
    moved = Contact(new.phase, new.c, at.x_ref, at.n_switches + 1, new.zero_guards)
    settled, shift = settle_on_boundary(model, moved, s, p, opts)
    return moved_by(settled, new.shift + shift)


@compiled
def reset_row(out: np.ndarray, energy: float, ground: np.ndarray) -> None:
    """``out`` as a stride that has not begun (NaN where nothing is known yet), with
    the apex energy; ``ground`` the start of the ground reaction's extremes."""
    out[:] = math.nan
    out[codes.PHASES] = 0.0
    out[codes.N_SWITCHES] = 0.0
    out[codes.ERR_CODE] = codes.ERR_NONE
    out[codes.N_STEPS] = 0.0
    out[codes.E0] = energy
    ground[0], ground[1] = math.inf, 0.0


@compiled
def begin_stride(
    model, apex: tuple[float, float, float, float], p, opts, out: np.ndarray, s, ground
) -> NextPhase:
    """Reset ``out``, fly from the apex (height, speed, angle_deg, x0) to touchdown and
    choose the first stance phase.

    Writes the touchdown state and, if the stride ends before stance (infeasible,
    fall, scuff, zeno at touchdown), its status.  ``s`` receives the stance state (xi,
    y, vx, vy, 0, 0) and ``ground`` the start of the ground reaction's extremes.
    """
    height, speed, angle_deg, x0 = apex
    reset_row(out, model.energy(height, speed, 0.0, p), ground)
    td = model.touchdown(angle_deg, p, opts)
    t_td, vy_td = flight_to_touchdown(height, td.y, p.g)
    if math.isnan(t_td):
        out[codes.STATUS] = codes.INFEASIBLE
        return NextPhase(True, Contact(FLIGHT, 0.0, 0.0, 0, 0))
    x_td = x0 + speed * t_td
    out[codes.T_TOUCHDOWN] = t_td
    out[codes.TD_X] = x_td
    out[codes.TD_Y] = td.y
    out[codes.TD_VX] = speed
    out[codes.TD_VY] = vy_td
    s[0] = -td.ahead  # not x_td - x_ref: the stance must not see where the stride began
    s[1] = td.y
    s[2] = speed
    s[3] = vy_td
    s[4:] = 0.0  # (the ledger)
    at = Contact(td.phase, td.c, x_td + td.ahead, 0, td.zero_guards)
    # A leg held nearly horizontal meets the ground below the fall height.
    if not (td.y > model.fall_level(p, opts)):
        out[codes.STATUS] = codes.FALL
        return NextPhase(True, at)
    if td.on_boundary:
        at, shift = settle_on_boundary(model, at, s, p, opts)
        at = moved_by(at, shift)
        out[codes.N_SWITCHES] = at.n_switches
        if at.n_switches > opts.max_switches:
            out[codes.STATUS] = codes.ZENO
            return NextPhase(True, at)
    if model.scuffs(at.phase, at.c, s, p):
        out[codes.STATUS] = codes.SCUFF
        return NextPhase(True, at)
    if lost_contact(model, at, s, p, opts, GuardAction.SLIP):
        out[codes.STATUS] = codes.SLIP  # a landing beyond the friction cone slips at once
        return NextPhase(True, at)
    return NextPhase(False, at)


@compiled
def lost_contact(model, at: Contact, s: np.ndarray, p, opts, action: int) -> bool:
    """Whether a guard of ``action`` (GuardAction.LIFTOFF or SLIP) is past 0 where the
    stance phase ``at`` begins with state ``s``: the contact is lost there (a damped
    leg's force that jumps to <= 0 at a switch; a landing or a switch with the
    reaction outside the friction cone, not on its edge: a vertical hop on ice,
    mu = 0, does not slip).  Guards 0 there by construction are not asked."""
    fall_y = model.fall_level(p, opts)
    values = model.guard_values(at.phase, at.c, p, fall_y, (s[0], s[1], s[2], s[3]))
    lost = False
    for k in range(model.n_guards()):
        if (
            model.guard_action(k) == action
            and not at.zero_guards & (1 << k)
            and model.guard_active(at.phase, k, opts)
        ):
            outside = values[k] < 0.0 if action == GuardAction.SLIP else values[k] <= 0.0
            lost = lost or outside
    return lost


@compiled
def record_stance(
    out: np.ndarray, s: np.ndarray, ground: np.ndarray, code: float, steps: int, n_sw: int
) -> None:
    """The stance so far into ``out``: its phase code, steps, switches, the ledger's
    integrals and the ground reaction's extremes."""
    out[codes.PHASES] = code
    out[codes.N_STEPS] = steps
    out[codes.N_SWITCHES] = n_sw
    out[codes.W_DAMPING] = s[codes.S_W_DAMPING]
    out[codes.W_TORQUE] = s[codes.S_W_TORQUE]
    out[codes.TORQUE_LIMITED_TIME] = s[codes.S_LIMITED_TIME]
    out[codes.MIN_NORMAL_FORCE] = ground[0] if ground[0] < math.inf else math.nan
    out[codes.MAX_FRICTION_RATIO] = ground[1]


@compiled
def end_of_stance_phase(
    model, end: PhaseEnd, t_td: float, at: Contact, s: np.ndarray, p, opts, out: np.ndarray
) -> NextPhase:
    """Act on how a stance phase ended: write the stride's status, or switch phase."""
    if end.ending == Ending.FAILED:
        out[codes.STATUS] = codes.ERROR
        out[codes.ERR_CODE] = end.error
        out[codes.ERR_TIME] = end.t
        return NextPhase(True, at)
    if end.ending == Ending.REACHED_END:
        out[codes.STATUS] = codes.NO_LIFTOFF
        return NextPhase(True, at)
    action = model.guard_action(end.guard)
    if action == GuardAction.FALL:
        out[codes.STATUS] = codes.FALL
        return NextPhase(True, at)
    if action == GuardAction.SLIP:
        out[codes.STATUS] = codes.SLIP
        return NextPhase(True, at)
    if action == GuardAction.LIFTOFF:
        lift_off(model, out, at, s, end.t, t_td, p)
        return NextPhase(True, at)
    at = cross_boundary(model, at, s, p, opts)
    out[codes.N_SWITCHES] = at.n_switches
    if at.n_switches > opts.max_switches:
        out[codes.STATUS] = codes.ZENO
        return NextPhase(True, at)
    if lost_contact(model, at, s, p, opts, GuardAction.SLIP):
        out[codes.STATUS] = codes.SLIP
        return NextPhase(True, at)
    if lost_contact(model, at, s, p, opts, GuardAction.LIFTOFF):  # F jumped to <= 0
        lift_off(model, out, at, s, end.t, t_td, p)
        return NextPhase(True, at)
    return NextPhase(False, at)


@compiled
def lift_off(model, out: np.ndarray, at: Contact, s: np.ndarray, t: float, t_td: float, p):
    """The stance ends at time ``t`` in phase ``at``: its duration, the leg's W_release
    and the flight to the next apex (finish_at_apex)."""
    out[codes.T_STANCE] = t - t_td
    out[codes.W_RELEASE] = model.release_energy(at.phase, at.c, p, s)
    finish_at_apex(model, out, at.x_ref + s[0], s, t, p)
