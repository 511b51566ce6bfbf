"""The C-Pod: a point mass on the half-circular compliant leg (the paper's model, with
the damping and hip torque of docs/model.md section 7).

Its phases are rolling stance and toe stance (section 2 of the paper); its guards
liftoff, the rolling/toe switch and the fall; its leg is cpod.models.c_leg's.  This
module is the whole model: its compiled face ``KERNEL`` and its Python face
(``Params``, ``PHASE_NAMES``, ``stride_class``...), as cpod.models.protocol lists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, NamedTuple

from cpod.models._jit import compiled
from cpod.models.c_leg import (
    rolling_guard_values,
    rolling_leg_shape,
    rolling_load_and_guards,
    rolling_stance_force,
    rolling_stance_load,
    rolling_stance_rates,
    rolling_stance_spring_energy,
    toe_leg_shape,
    toe_stance_force,
    toe_stance_load,
    toe_stance_rates,
    toe_stance_spring_energy,
    toe_stance_toe_circle_angle,
)
from cpod.models.geometry import (
    PI,
    leg_angle_of_virtual_leg_angle,
    rolling_contact_x,
    toe_stance_leg_angle,
    touchdown_height,
    virtual_leg_angle,
)
from cpod.models.point_mass import (
    mechanical_energy,
    point_mass_derivatives,
    stance_acceleration,
    stance_slip_margin,
)
from cpod.models.protocol import (
    ModelParams,
    PhaseSwitch,
    Touchdown,
    kernel_of,
    typed_once,
)
from cpod.params import check_fields

NAME = "cpod"


class Phase(IntEnum):
    """The C-Pod's stance phases (0 is flight)."""

    ROLLING = 1
    TOE = 2


ROLLING, TOE = map(int, Phase)  # (plain ints for compiled code)
N_PHASES = len(Phase)
PHASE_NAMES = ("rolling", "toe")  # Phase k is PHASE_NAMES[k - 1]

# Guards: liftoff (F falls to 0), the rolling/toe switch (psi_T through 0), fall, and
# slip (the reaction leaves the friction cone).
GUARD_LIFTOFF, GUARD_SWITCH, GUARD_FALL, GUARD_SLIP = 0, 1, 2, 3
N_GUARDS = 4

# Touchdown angles this close to 0 [rad] start on the rolling/toe boundary.
BOUNDARY_ANGLE = 1.0e-12

LENGTH_UNIT = "r0"  # what fall_height is measured in
SCALE_FIELD = "r0"  # the parameter a config's lengths may be given in units of
LABEL = "the C-Pod"
FIXED_OPTIONS: dict[str, object] = {}  # options this model does not take: their one value
LEG_SHAPE = "arc"  # how a picture draws the leg
STRIDE_GROUPS = ("all", "rolling_only", "toe_only", "both")  # Table 2's (stride_class)
# The paper's Table 2: mean, standard deviation and maximum of PE [%] by group.
PAPER_TABLE2 = {
    "all": (1.88, 1.66, 6.03),
    "rolling_only": (2.16, 1.48, 5.92),
    "toe_only": (0.00, 0.00, 0.00),
    "both": (2.35, 1.59, 6.03),
}


@typed_once
class Record(NamedTuple):
    """The C-Pod's parameters as the kernel reads them (Params' fields, SI units)."""

    mass: float
    r0: float
    EI: float
    g: float
    damping: float
    hip_torque: float
    friction: float


@dataclass(frozen=True)
class Params(ModelParams):
    """Body and leg parameters of the C-Pod, by default the paper's RHex values.

    Parameters
    ----------
    mass : float
        Body mass [kg].
    r0 : float
        Radius of the uncompressed leg [m]; the leg's arc length is l0 = pi r0.
    EI : float
        Bending stiffness of the leg's cross-section [N m^2].
    g : float
        Gravitational acceleration [m/s^2].
    damping : float
        Viscous damping c >= 0 in parallel with the leg spring, along the virtual
        leg [N s/m] (0: the paper's lossless leg).
    hip_torque : float
        Constant torque tau between body and leg during stance [N m]; > 0 pushes
        the body towards +x when the leg is vertical; cut where the ground's
        friction cannot hold it (docs/model.md, *Contact*).
    friction : float
        Friction coefficient mu >= 0 of the foot on the ground (inf: no limit, the
        ground only has to push).

    Raises
    ------
    ParameterError
        (a ValueError) naming the parameter, if one is not a number, not finite,
        not > 0 (damping, friction: < 0; friction may be inf).
    """

    RECORD: ClassVar[type] = Record

    mass: float = 1.5
    r0: float = 0.19
    EI: float = 2.7859
    g: float = 9.81
    damping: float = 0.0
    hip_torque: float = 0.0
    friction: float = math.inf

    def __post_init__(self) -> None:
        check_fields(self, ("mass", "r0", "EI", "g"))

    @property
    def l0(self) -> float:
        """Arc length of the whole leg, pi r0 (a half circle at rest)."""
        return math.pi * self.r0


def length_unit_m(params: Params) -> float:
    """The length fall_height is measured in, r0 [m]."""
    return params.r0


def conserves_energy(params: Params) -> bool:
    """Whether every stride keeps its energy: not the C-Pod's (its rolling stance
    makes or loses some, section 4)."""
    return False


def rest_radius(params: Params) -> float:
    """The leg's radius in flight, r0 [m] (a trajectory's flight rows)."""
    return params.r0


def scale_problem(params: Params) -> str | None:
    """Why the leg's numbers cannot be finite, or None: the stiffness scale EI / r0^3
    must be a finite number > 0."""
    cube = params.r0 * params.r0 * params.r0  # (not r0**3, which raises on overflow)
    stiffness = params.EI / cube if cube > 0.0 else math.inf
    if math.isfinite(stiffness) and stiffness > 0.0:
        return None
    return (
        f"the leg's stiffness scale EI / r0^3 is not a finite number > 0: "
        f"EI {params.EI!r} N m^2, r0 {params.r0!r} m"
    )


def stride_class(phases: str) -> str:
    """Table 2's groups: rolling_only, toe_only or both ('' without stance)."""
    tokens = set(phases.split(">")) - {""}
    if tokens == {"rolling"}:
        return "rolling_only"
    if tokens == {"toe"}:
        return "toe_only"
    if tokens == {"rolling", "toe"}:
        return "both"
    return ""


# ---- the compiled face -------------------------------------------------------------


@compiled
def record_of_row(row) -> Record:
    """The record of a row of Params' fields in order (a sweep's parameter columns)."""
    return Record(row[0], row[1], row[2], row[3], row[4], row[5], row[6])


@compiled
def with_hip_torque(p: Record, torque: float) -> Record:
    """``p`` with another hip torque (a controller's, stride by stride)."""
    return Record(p.mass, p.r0, p.EI, p.g, p.damping, torque, p.friction)


@compiled
def touchdown_leg_angle(angle_deg: float, opts) -> float:
    """The leg angle phi_td [rad] of a touchdown angle [deg]: the angle itself, or with
    opts.virtual_leg_angle the leg angle whose hip-contact line is at that angle."""
    phi = math.radians(angle_deg)
    if opts.virtual_leg_angle:
        return leg_angle_of_virtual_leg_angle(phi)
    return phi


@compiled
def touchdown(angle_deg: float, p: Record, opts) -> Touchdown:
    """Phase, hip height and contact at touchdown (docs/model.md, section 6).

    The angle is the leg angle phi_td, or with opts.virtual_leg_angle that of the
    hip-contact line (leg_angle_of_virtual_leg_angle).  phi_td >= 0: rolling stance
    about the circle's lowest point, y_td = r0 (1 + cos phi_td), x_c,td = x + r0 sin
    phi_td, l_td = (pi - phi_td) r0 (c = l_td); phi_td < 0: toe stance with the toe at
    x + 2 r0 sin phi_td, y_td = 2 r0 cos phi_td.  Within BOUNDARY_ANGLE of 0 the toe is
    the circle's lowest point: the motion decides the phase.  The liftoff guard is 0
    there by construction for the undamped leg (delta = 0); the damper's force
    c delta' is not.
    """
    phi = touchdown_leg_angle(angle_deg, opts)
    r0 = p.r0
    y_td = touchdown_height(phi, r0)
    on_boundary = abs(phi) <= BOUNDARY_ANGLE
    lift = (1 << GUARD_LIFTOFF) if p.damping == 0.0 else 0
    zero = lift | ((1 << GUARD_SWITCH) if on_boundary else 0)
    if phi >= 0.0:
        return Touchdown(ROLLING, y_td, r0 * math.sin(phi), (PI - phi) * r0, on_boundary, zero)
    return Touchdown(TOE, y_td, 2.0 * r0 * math.sin(phi), 0.0, on_boundary, zero)


@compiled
def fall_level(p: Record, opts) -> float:
    """Hip height at which the body has fallen: fall_height r0 [m]."""
    return opts.fall_height * p.r0


@compiled
def energy(y: float, vx: float, vy: float, p: Record) -> float:
    """Mechanical energy m v^2 / 2 + m g y [J] (section 4)."""
    return mechanical_energy(y, vx, vy, p.mass, p.g)


@compiled
def n_phases() -> int:
    """How many stance phases: PHASE_NAMES."""
    return N_PHASES


@compiled
def lossless(phase: int, p: Record) -> bool:
    """Whether the leg has neither damper nor hip torque: then its stance right-hand
    side is the spring's alone, compiled apart (a run-time test inside it cost the
    lossless leg a fifth of its speed)."""
    return p.damping == 0.0 and p.hip_torque == 0.0


@compiled
def derivatives(
    phase: int,
    c: float,
    p: Record,
    s: tuple[float, float, float, float],
    full: bool,
    extras: bool,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """d/dt of the stance state (xi, y, vx, vy and the ledger's five integrals), then
    with ``extras`` the normal force, the friction ratio and d delta/dt
    (cpod.models.point_mass.point_mass_derivatives).  Without ``full`` (a lossless
    leg) only the spring's force, the ledger's rates 0: section 3's dynamics exactly.
    ``s`` is the stance state's motion (xi, y, vx, vy)."""
    xi, y, vx, vy = s
    if not full:
        if phase == ROLLING:
            force, vc_x, vc_y, rho_c = rolling_stance_force(xi, y, 0.0, c, p.r0, p.EI)
        else:
            force, vc_x, vc_y, rho_c = toe_stance_force(xi, y, 0.0, p.r0, p.EI)
        ax, ay = stance_acceleration(vc_x, vc_y, rho_c, force, 0.0, p.mass, p.g)
        return vx, vy, ax, ay, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return point_mass_derivatives(stance_load(phase, c, p, s, extras), vx, vy, p, extras)


@compiled
def stance_load(
    phase: int, c: float, p: Record, s: tuple[float, float, float, float], with_rate: bool
) -> tuple[float, float, float, float, float]:
    """The leg's (F, v_c,x, v_c,y, rho_c, d delta/dt) in stance, spring and damper
    (rolling_stance_load, toe_stance_load); the rolling rate only if needed."""
    xi, y, vx, vy = s
    if phase == ROLLING:
        return rolling_stance_load(xi, y, vx, vy, 0.0, c, p, with_rate)
    return toe_stance_load(xi, y, vx, vy, 0.0, p.r0, p.EI, p.damping)


@compiled
def n_guards() -> int:
    """Liftoff, switch, fall, slip."""
    return N_GUARDS


@compiled
def guard_values(
    phase: int, c: float, p: Record, fall_y: float, s: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """(liftoff, switch, fall, slip) at stance motion s = (xi, y, vx, vy).

    Liftoff: where the leg's force F falls to 0, for the undamped leg its deflection
    (rolling delta = rho_c0 - rho_c, toe stance 2 r0 - rho_c), for the damped one
    F = k delta + c delta' itself.  Switch: the toe's circle angle psi_T.  Fall:
    y - fall_y.  Slip: the friction cone's margin (point_mass.stance_slip_margin),
    +1 with no friction limit.  With a damper or friction the force is needed too:
    step_end's, from the same solve of eq. (1) as the deflection."""
    if p.damping != 0.0 or p.friction != math.inf:
        return step_end(phase, c, p, fall_y, s)[1]
    xi, y = s[0], s[1]
    if phase == ROLLING:
        deflection, switch = rolling_guard_values(xi, y, 0.0, c, p.r0)
    else:
        deflection = 2.0 * p.r0 - math.hypot(xi, y)
        switch = toe_stance_toe_circle_angle(xi, y, 0.0, p.r0)
    return deflection, switch, y - fall_y, 1.0


@compiled(inline=True)
def contact_guards(load, deflection: float, p: Record) -> tuple[float, float]:
    """(liftoff, slip) of a leg with damping or friction: F (or, undamped, the
    deflection) and the friction cone's margin."""
    liftoff = load[0] if p.damping != 0.0 else deflection
    return liftoff, stance_slip_margin(load, p)


@compiled
def step_end(phase: int, c: float, p: Record, fall_y: float, s):
    """(derivatives(phase, c, p, s, True, True), guard_values(phase, c, p, fall_y, s)),
    the same values, from one solve of eq. (1) in rolling stance: the kernel asks
    both at every step's end."""
    xi, y, vx, vy = s
    if phase == ROLLING:
        load, deflection, switch = rolling_load_and_guards(xi, y, vx, vy, 0.0, c, p)
    else:
        load = toe_stance_load(xi, y, vx, vy, 0.0, p.r0, p.EI, p.damping)
        deflection = 2.0 * p.r0 - math.hypot(xi, y)
        switch = toe_stance_toe_circle_angle(xi, y, 0.0, p.r0)
    liftoff, slip = deflection, 1.0
    if p.damping != 0.0 or p.friction != math.inf:
        liftoff, slip = contact_guards(load, deflection, p)
    d = point_mass_derivatives(load, vx, vy, p, True)
    return d, (liftoff, switch, y - fall_y, slip)


@compiled
def guard_rate(phase: int, k: int, c: float, p: Record, s) -> float:
    """Time derivative of guard ``k`` at stance state ``s`` (analytic, by implicit
    differentiation of eq. 1 and of the toe equation).  The kernel asks for it only
    where the guard is 0 by construction (protocol: zero_guards): never for slip nor
    for the damped leg's liftoff guard F, whose rate this is not (0 and delta')."""
    if k == GUARD_FALL:
        return s[3]
    if k == GUARD_SLIP:
        return 0.0
    if phase == ROLLING:
        deflection_rate, psi_rate = rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, p.r0)
        return deflection_rate if k == GUARD_LIFTOFF else psi_rate
    rho_rate, psi_rate = toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, p.r0)
    return -rho_rate if k == GUARD_LIFTOFF else psi_rate


@compiled
def guard_direction(phase: int, k: int) -> int:
    """+1 for toe stance's switch (psi_T rises to 0), else -1 (falling through 0)."""
    if phase == TOE and k == GUARD_SWITCH:
        return 1
    return -1


@compiled
def guard_action(k: int) -> int:
    """Liftoff, switch, fall, slip (GuardAction's order)."""
    return k


@compiled
def guard_active(phase: int, k: int, opts) -> bool:
    """Every guard, but toe stance's switch only with opts.toe_to_rolling."""
    return k != GUARD_SWITCH or phase == ROLLING or opts.toe_to_rolling


@compiled
def switch_phase(phase: int, c: float, s, p: Record) -> PhaseSwitch:
    """rolling -> toe (the toe stays where the contact was), or toe -> rolling with
    x_c,td at the toe and l_td = l0."""
    if phase == ROLLING:
        contact = rolling_contact_x(rolling_leg_shape(s[0], s[1], 0.0, c)[4], c, 0.0)
        return PhaseSwitch(TOE, 0.0, contact, 1 << GUARD_SWITCH)
    return PhaseSwitch(ROLLING, PI * p.r0, 0.0, 1 << GUARD_SWITCH)


@compiled
def leaves_boundary(phase: int, c: float, s, p: Record, opts) -> bool:
    """At the rolling/toe boundary (psi_T = 0), whether this phase would cross it at
    once: rolling that would roll past the toe, or (with toe_to_rolling) toe stance
    whose arc would dip below the ground."""
    if phase == ROLLING:
        return rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, p.r0)[1] < 0.0
    if opts.toe_to_rolling:
        return toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, p.r0)[1] > 0.0
    return False


@compiled
def scuffs(phase: int, c: float, s, p: Record) -> bool:
    """The contact cannot bear load at touchdown: the leg would lengthen at once
    (rolling: d(rho_c0 - rho_c)/dt <= 0; toe stance: d rho_c/dt >= 0)."""
    if phase == ROLLING:
        return rolling_stance_rates(s[0], s[1], s[2], s[3], 0.0, c, p.r0)[0] <= 0.0
    return toe_stance_rates(s[0], s[1], s[2], s[3], 0.0, p.r0)[0] >= 0.0


@compiled
def leg_columns(
    phase: int, c: float, p: Record, x_ref: float, x: float, y: float, vx: float, vy: float
) -> tuple[float, float, float, float]:
    """Leg angle [rad], radius [m], contact x [m] and leg force (spring and damper) [N]
    at a stance sample (absolute x)."""
    if phase == ROLLING:
        u, _, _, r, l, _ = rolling_leg_shape(x, y, x_ref, c)
        angle, contact = PI - 2.0 * u, rolling_contact_x(l, c, x_ref)
        force = rolling_stance_load(x - x_ref, y, vx, vy, 0.0, c, p, False)
    else:
        s, _, _, r, _ = toe_leg_shape(x, y, x_ref, PI * p.r0)
        angle, contact = toe_stance_leg_angle(virtual_leg_angle(x, y, x_ref, 0.0), s), x_ref
        force = toe_stance_load(x - x_ref, y, vx, vy, 0.0, p.r0, p.EI, p.damping)
    return angle, r, contact, force[0]


@compiled
def release_energy(phase: int, c: float, p: Record, s) -> float:
    """W_release at liftoff [J]: 0 for the undamped leg (it lifts off at delta = 0);
    for the damped one, whose force reaches 0 at delta > 0, toe stance's spring
    energy exactly (toe_stance_spring_energy), rolling stance's k delta^2 / 2 at its
    shape (rolling_stance_spring_energy)."""
    if p.damping == 0.0:
        return 0.0
    if phase == ROLLING:
        return rolling_stance_spring_energy(s[0], s[1], 0.0, c, p.r0, p.EI)
    return toe_stance_spring_energy(math.hypot(s[0], s[1]), p.r0, p.EI)


KERNEL = kernel_of(globals())
