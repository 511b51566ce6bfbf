"""SLIP, the spring-loaded inverted pendulum: a point mass on a massless telescoping
leg, the baseline the paper contrasts its half-circular leg with (docs/model.md,
*SLIP*).  One stance phase; guards liftoff, fall and slip; its leg is cpod.models.slip_leg's.
This module is the whole model, as cpod.models.protocol lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, NamedTuple

from cpod.models._jit import compiled
from cpod.models.geometry import virtual_leg_angle
from cpod.models.point_mass import (
    mechanical_energy,
    point_mass_derivatives,
    stance_slip_margin,
)
from cpod.models.protocol import (
    ModelParams,
    PhaseSwitch,
    Touchdown,
    kernel_of,
    typed_once,
)
from cpod.models.slip_leg import (
    slip_foot_offset,
    slip_leg_length_rate,
    slip_stance_load,
    slip_touchdown_height,
)
from cpod.params import check_fields

NAME = "slip"


class Phase(IntEnum):
    """SLIP's one stance phase (0 is flight)."""

    STANCE = 1


STANCE = int(Phase.STANCE)  # (a plain int for compiled code)
N_PHASES = len(Phase)
PHASE_NAMES = ("stance",)

# Guards: liftoff (the leg's force falls to 0), fall, slip (out of the friction cone).
GUARD_LIFTOFF, GUARD_FALL, GUARD_SLIP = 0, 1, 2
N_GUARDS = 3
_ACTIONS = (0, 2, 3)  # GuardAction.LIFTOFF, GuardAction.FALL, GuardAction.SLIP

LENGTH_UNIT = "leg_length / 2"  # fall_height's unit: the C-Pod's r0 for the same leg
SCALE_FIELD = "leg_length"  # the parameter a config's lengths may be given in units of
LABEL = "SLIP"
# C-Pod options SLIP does not take, and the one value they may have
FIXED_OPTIONS: dict[str, object] = {"toe_to_rolling": False, "touchdown_angle": "leg"}
LEG_SHAPE = "straight"  # how a picture draws the leg
STRIDE_GROUPS = ("all",)  # one stance phase: no groups of Table 2's
PAPER_TABLE2 = None  # the paper has none for SLIP


@typed_once
class Record(NamedTuple):
    """SLIP's parameters as the kernel reads them (Params' fields, SI units)."""

    mass: float
    leg_length: float
    stiffness: float
    g: float
    damping: float
    hip_torque: float
    friction: float


@dataclass(frozen=True)
class Params(ModelParams):
    """The spring-loaded inverted pendulum (SLIP): a point mass on a massless
    telescoping leg.  The defaults are the C-Pod's equivalent SLIP at the paper's
    values: the same mass, leg length 2 r0 and the toe-stance stiffness at rest,
    2 EI / (pi r0^3).

    Parameters
    ----------
    mass : float
        Body mass [kg].
    leg_length : float
        Rest length of the leg [m].
    stiffness : float
        Spring constant of the leg [N/m].
    g : float
        Gravitational acceleration [m/s^2].
    damping : float
        Viscous damping c >= 0 along the leg [N s/m].
    hip_torque : float
        Constant hip torque during stance [N m], as for Params.
    friction : float
        Friction coefficient mu >= 0 of the foot on the ground (inf: no limit).

    Raises
    ------
    ParameterError
        (a ValueError) naming the parameter, as for Params.
    """

    RECORD: ClassVar[type] = Record

    mass: float = 1.5
    leg_length: float = 2.0 * 0.19
    stiffness: float = 2.0 * 2.7859 / (math.pi * 0.19**3)
    g: float = 9.81
    damping: float = 0.0
    hip_torque: float = 0.0
    friction: float = math.inf

    def __post_init__(self) -> None:
        check_fields(self, ("mass", "leg_length", "stiffness", "g"))


def length_unit_m(params: Params) -> float:
    """The length fall_height is measured in, leg_length / 2 [m]."""
    return 0.5 * params.leg_length


def conserves_energy(params: Params) -> bool:
    """Whether every stride keeps its energy: a spring without damper or torque."""
    return params.damping == 0.0 and params.hip_torque == 0.0


def rest_radius(params: Params) -> float:
    """A straight leg has no radius: NaN (a trajectory's flight rows)."""
    return math.nan


def scale_problem(params: Params) -> str | None:
    """None: SLIP's parameters are finite numbers, and so are its leg's."""
    return None


def stride_class(phases: str) -> str:
    """SLIP's one stance phase has no group of Table 2's: ''."""
    return ""


# ---- the compiled face -------------------------------------------------------------


@compiled
def record_of_row(row) -> Record:
    """The record of a row of Params' fields in order (a sweep's parameter columns)."""
    return Record(row[0], row[1], row[2], row[3], row[4], row[5], row[6])


@compiled
def with_hip_torque(p: Record, torque: float) -> Record:
    """``p`` with another hip torque (a controller's, stride by stride)."""
    return Record(p.mass, p.leg_length, p.stiffness, p.g, p.damping, torque, p.friction)


@compiled
def touchdown_leg_angle(angle_deg: float, opts) -> float:
    """The leg angle at touchdown [rad]: the angle given (the leg is its own virtual
    leg)."""
    return math.radians(angle_deg)


@compiled
def touchdown(angle_deg: float, p: Record, opts) -> Touchdown:
    """Stance with the foot at x + L sin phi_td, at hip height y_td = L cos phi_td
    (the leg is its own virtual leg: both angle readings are the same)."""
    phi = touchdown_leg_angle(angle_deg, opts)
    length = p.leg_length
    return Touchdown(
        STANCE,
        slip_touchdown_height(phi, length),
        slip_foot_offset(phi, length),
        0.0,
        False,
        (1 << GUARD_LIFTOFF) if p.damping == 0.0 else 0,  # (c rho' is not 0 there)
    )


@compiled
def fall_level(p: Record, opts) -> float:
    """Hip height at which the body has fallen: fall_height leg_length / 2 [m] (the
    C-Pod's fall_height r0 for the equivalent SLIP)."""
    return opts.fall_height * (0.5 * p.leg_length)


@compiled
def energy(y: float, vx: float, vy: float, p: Record) -> float:
    """Mechanical energy m v^2 / 2 + m g y [J]."""
    return mechanical_energy(y, vx, vy, p.mass, p.g)


@compiled
def n_phases() -> int:
    """How many stance phases: PHASE_NAMES."""
    return N_PHASES


@compiled
def lossless(phase: int, p: Record) -> bool:
    """False: SLIP's right-hand side, four times as fast as the C-Pod's, takes one
    path (a second would slow it)."""
    return False


@compiled
def derivatives(
    phase: int,
    c: float,
    p: Record,
    s: tuple[float, float, float, float],
    full: bool,
    extras: bool,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """d/dt of the stance state, then with ``extras`` the normal force, the friction
    ratio and d delta/dt (cpod.models.point_mass.point_mass_derivatives); ``full`` is
    not needed (lossless is False); ``s`` is the stance state's motion (xi, y, vx, vy)."""
    xi, y, vx, vy = s
    load = slip_stance_load(xi, y, vx, vy, p.leg_length, p.stiffness, p.damping)
    return point_mass_derivatives(load, vx, vy, p, extras)


@compiled
def n_guards() -> int:
    """Liftoff, fall, slip."""
    return N_GUARDS


@compiled
def guard_values(
    phase: int, c: float, p: Record, fall_y: float, s: tuple[float, float, float, float]
) -> tuple[float, float, float]:
    """(liftoff, fall, slip) at stance motion s = (xi, y, vx, vy): the leg's force
    F = k delta + c delta' (without damper its deflection delta = L - rho, rho =
    |hip - foot|), y - fall_y, and the friction cone's margin
    (point_mass.stance_slip_margin; +1 with no friction limit)."""
    xi, y = s[0], s[1]
    liftoff, slip = p.leg_length - math.sqrt(xi * xi + y * y), 1.0
    if p.damping != 0.0 or p.friction != math.inf:
        load = slip_stance_load(xi, y, s[2], s[3], p.leg_length, p.stiffness, p.damping)
        if p.damping != 0.0:
            liftoff = load[0]
        slip = stance_slip_margin(load, p)
    return liftoff, y - fall_y, slip


@compiled
def guard_rate(phase: int, k: int, c: float, p: Record, s) -> float:
    """Time derivative of guard ``k`` at stance state ``s``: -rho', vy (asked only
    where the guard is 0 by construction: never for slip, 0, nor for the damped leg's
    liftoff guard F, whose rate this is not)."""
    if k == GUARD_FALL:
        return s[3]
    if k == GUARD_SLIP:
        return 0.0
    return -slip_leg_length_rate(s[0], s[1], s[2], s[3])[1]


@compiled
def guard_direction(phase: int, k: int) -> int:
    """All fire falling through 0."""
    return -1


@compiled
def guard_action(k: int) -> int:
    """Liftoff, fall, slip."""
    return _ACTIONS[k]


@compiled
def guard_active(phase: int, k: int, opts) -> bool:
    """Every guard, always."""
    return True


@compiled
def switch_phase(phase: int, c: float, s, p: Record) -> PhaseSwitch:
    """SLIP has one stance phase and no switch guard; never called."""
    return PhaseSwitch(phase, c, 0.0, 0)


@compiled
def leaves_boundary(phase: int, c: float, s, p: Record, opts) -> bool:
    """No phase boundary: False."""
    return False


@compiled
def scuffs(phase: int, c: float, s, p: Record) -> bool:
    """The leg would lengthen at once at touchdown (rho' >= 0): it bears no load."""
    return slip_leg_length_rate(s[0], s[1], s[2], s[3])[1] >= 0.0


@compiled
def leg_columns(
    phase: int, c: float, p: Record, x_ref: float, x: float, y: float, vx: float, vy: float
) -> tuple[float, float, float, float]:
    """Leg angle [rad], radius (NaN: the leg is straight), foot x [m] and leg force [N]
    at a stance sample (absolute x)."""
    force = slip_stance_load(x - x_ref, y, vx, vy, p.leg_length, p.stiffness, p.damping)[0]
    return virtual_leg_angle(x, y, x_ref, 0.0), math.nan, x_ref, force


@compiled
def step_end(phase: int, c: float, p: Record, fall_y: float, s):
    """(derivatives(phase, c, p, s, True, True), guard_values(phase, c, p, fall_y, s)):
    the kernel asks both at every step's end (SLIP's leg needs no solve to share)."""
    return derivatives(phase, c, p, s, True, True), guard_values(phase, c, p, fall_y, s)


@compiled
def release_energy(phase: int, c: float, p: Record, s) -> float:
    """W_release at liftoff [J]: the spring's k delta^2 / 2 at delta = L - rho (0 for
    the undamped leg, which lifts off at rest length)."""
    if p.damping == 0.0:
        return 0.0
    delta = p.leg_length - math.sqrt(s[0] * s[0] + s[1] * s[1])
    return 0.5 * p.stiffness * delta * delta


KERNEL = kernel_of(globals())
