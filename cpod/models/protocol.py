"""What a model provides, and the records it shares with the kernel.

A model is one module of cpod.models (cpod.models.cpod, cpod.models.slip).  Its
compiled face is a ``ModelKernel``: a named tuple of its compiled functions, which the
generic stride kernel (cpod.sim) takes as its first argument, so that numba compiles
the kernel once per model, with that model's functions inlined and no other's
branches.  Its Python face (the parameter class, the phases' names, table columns,
CLI flags) is listed in docs/model.md, section 9, which is the protocol's contract.

Every compiled function takes the model's parameter record ``p`` (a named tuple of
floats, the fields of its parameter class in order; it has at least ``mass``, ``g``,
``damping``, ``hip_torque`` and ``friction``, which the kernel reads) and, where
options matter, the kernel's options record ``opts`` (cpod.sim.options.KernelOptions).
A stance phase is a small integer of the model's (0 is flight), with one float of
contact data ``c``; the stance state is the motion (xi, y, vx, vy), xi = x - x_ref
measured from the phase's contact, and the ledger's integrals (W_damping, W_torque,
the spring's and the damper's work, the torque-limited time).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from enum import IntEnum
from typing import Any, ClassVar, NamedTuple

from numba.extending import typeof_impl

FLIGHT = 0  # the phase code of flight, every model's


class GuardAction(IntEnum):
    """What the kernel does when a model's guard fires."""

    LIFTOFF = 0  # the stance ends: fly to the next apex
    SWITCH = 1  # the model changes stance phase (ModelKernel.switch_phase)
    FALL = 2  # the body has fallen: status fall
    SLIP = 3  # the ground reaction left the friction cone: status slip


def typed_once(cls: type) -> type:
    """Register a named tuple class of scalars (and of such records) whose numba type
    follows from its fields' Python classes, so that numba works it out once per
    combination, not at every call from Python (the scipy path calls the compiled
    right-hand side thousands of times a stride)."""
    known: dict[tuple[type, ...], object] = {}

    def typeof_record(val: tuple, c: object) -> object:
        key = tuple(map(type, val))
        if key not in known:
            known[key] = typeof_impl.dispatch(tuple)(val, c)
        return known[key]

    typeof_impl.register(cls)(typeof_record)
    return cls


@typed_once
class Touchdown(NamedTuple):
    """Where a stride's stance begins (ModelKernel.touchdown).

    phase: the first stance phase; y: hip height at touchdown [m]; ahead: contact x
    relative to the hip [m]; c: the phase's contact datum; on_boundary: the touchdown
    lies on a phase boundary, where the motion decides the phase (settle_on_boundary);
    zero_guards: bit k set where guard k is zero by construction at touchdown."""

    phase: int
    y: float
    ahead: float
    c: float
    on_boundary: bool
    zero_guards: int


@typed_once
class PhaseSwitch(NamedTuple):
    """A change of stance phase (ModelKernel.switch_phase): the new phase, its contact
    datum c, how far its x_ref lies ahead of the old one [m], and the guards zero by
    construction where it starts (bit k for guard k)."""

    phase: int
    c: float
    shift: float
    zero_guards: int


class ModelKernel(NamedTuple):
    """A model's compiled functions, in the order the kernel calls them.

    record_of_row(row) -> p
        The parameter record of a row of the parameter class's fields in order (a
        sweep's parameter columns).
    with_hip_torque(p, torque) -> p
        ``p`` with another hip torque [N m] (a controller's, stride by stride).
    touchdown(angle_deg, p, opts) -> Touchdown
        The first stance phase of a stride whose leg is set to ``angle_deg``.
    fall_level(p, opts) -> float
        Hip height at which the body has fallen [m].
    energy(y, vx, vy, p) -> float
        Mechanical energy of the body [J] (flight conserves it).
    n_phases() -> int
        How many stance phases the model has (numbered 1 ..).
    lossless(phase, p) -> bool
        Whether the phase's right-hand side is its spring's alone (no damper, no
        torque): the kernel then calls ``derivatives`` with ``full`` False.
    derivatives(phase, c, p, s, full, extras) -> 12 floats
        d/dt of the stance state (9 floats) at its motion s = (xi, y, vx, vy), then
        the normal force, the friction ratio and the deflection rate (with
        ``extras``; else 0).  ``full`` and ``extras`` are compile-time constants
        where the kernel calls it.  cpod.models.point_mass.point_mass_derivatives
        computes it from the leg's load, with the traction-limited torque.
    n_guards() -> int
        How many guards the model's phases have (at most 6).
    step_end(phase, c, p, fall_y, s) -> (12 floats, n_guards floats)
        derivatives(phase, c, p, s, True, True) and guard_values(phase, c, p,
        fall_y, s), bit for bit, at once: a model may share work between them (the
        C-leg's solve of eq. 1).
    guard_values(phase, c, p, fall_y, s) -> tuple of n_guards floats
        The guards at stance motion s = (xi, y, vx, vy); each fires through 0 in
        guard_direction.  The liftoff guard is the leg's force F (or, for a leg
        without damper, its deflection); a SLIP guard is the friction cone's margin.
    guard_rate(phase, k, c, p, s) -> float
        Analytic time derivative of guard k at stance state ``s`` (asked only where
        the guard is zero by construction).
    guard_direction(phase, k) -> int
        +1: guard k fires rising through 0; -1: falling.
    guard_action(k) -> int
        What guard k's firing means (GuardAction).
    guard_active(phase, k, opts) -> bool
        Whether guard k can fire in this phase.
    switch_phase(phase, c, s, p) -> PhaseSwitch
        The phase after a SWITCH guard fired (or on a boundary).
    leaves_boundary(phase, c, s, p, opts) -> bool
        On a phase boundary, whether this phase would cross it at once.
    scuffs(phase, c, s, p) -> bool
        Whether the contact cannot bear load at touchdown (status scuff).
    leg_columns(phase, c, p, x_ref, x, y, vx, vy) -> 4 floats
        For trajectories: leg angle [rad], leg radius [m] (NaN if none), contact x
        [m], leg force [N].
    release_energy(phase, c, p, s) -> float
        W_release [J]: the elastic energy the leg holds where it lifts off at stance
        state ``s`` (lost to the body as the massless leg relaxes in flight); 0 for
        a leg that lifts off at rest length.
    """

    record_of_row: Any
    with_hip_torque: Any
    touchdown: Any
    fall_level: Any
    energy: Any
    n_phases: Any
    lossless: Any
    derivatives: Any
    n_guards: Any
    step_end: Any
    guard_values: Any
    guard_rate: Any
    guard_direction: Any
    guard_action: Any
    guard_active: Any
    switch_phase: Any
    leaves_boundary: Any
    scuffs: Any
    leg_columns: Any
    release_energy: Any


def kernel_of(namespace: Mapping[str, Any]) -> ModelKernel:
    """A model module's ModelKernel: its functions of ModelKernel's field names
    (``KERNEL = kernel_of(globals())``)."""
    return ModelKernel(*(namespace[name] for name in ModelKernel._fields))


class ModelParams:
    """What every model's frozen parameter dataclass has beside its fields: the
    parameters by name and as the kernel's record (``RECORD``, the model's Record,
    whose fields are the dataclass's in order)."""

    RECORD: ClassVar[type]

    def as_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)  # type: ignore[call-overload]

    def record(self) -> Any:
        """The parameters as the kernel's record."""
        return self.RECORD._make(map(self.__getattribute__, self.RECORD._fields))


def _typeof_model_kernel(val: ModelKernel, c: object) -> object:
    """numba's type of a ModelKernel, worked out once per instance: numba would type
    each of its functions anew at every call from Python (some 20 us each)."""
    known = _KERNEL_TYPES.get(id(val))
    if known is None or known[0] is not val:
        known = _KERNEL_TYPES[id(val)] = (val, typeof_impl.dispatch(tuple)(val, c))
    return known[1]


_KERNEL_TYPES: dict[int, tuple[ModelKernel, object]] = {}
typeof_impl.register(ModelKernel)(_typeof_model_kernel)
