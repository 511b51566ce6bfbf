"""Stride-to-stride controllers: each stride's touchdown angle and hip torque from
the apex it starts from.

A controller is any callable ``controller(apex) -> (angle, hip_torque)`` taking an
Apex and returning the touchdown angle [deg] and hip torque [N m] of the stride
(``None`` for either keeps the run's own).  The built-in ones also run compiled, in
sweeps (``as_array``): FixedAngle, RaibertSpeed, EnergyRegulator, RaibertEnergy (the
two composed) and LinearFeedback (designed from the apex map's Jacobians by
cpod.gait.feedback).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from cpod.params import ANGLE, ParameterError, checked_float, require_number
from cpod.sim import run_kernel


class Apex(NamedTuple):
    """What a controller sees at the apex a stride starts from."""

    stride: int  # 0 for the run's first stride
    height: float  # [m]
    speed: float  # horizontal [m/s]
    energy: float  # m (speed^2 / 2 + g height) [J]
    angle: float  # the run's touchdown angle [deg]
    hip_torque: float  # the run's hip torque (its params') [N m]


class Controller(Protocol):
    def __call__(self, apex: Apex) -> tuple[float | None, float | None]: ...


def checked_controller(controller: object) -> Controller | None:
    """``controller`` if it is None or callable, else ParameterError naming it."""
    if controller is not None and not callable(controller):
        raise ParameterError(f"controller must be callable (apex -> (angle, torque)), got "
                             f"{type(controller).__name__}")  # fmt: skip
    return controller  # type: ignore[return-value]


class _BuiltIn:
    """A controller that also runs compiled: its row of run_kernel's controller."""

    def settings(self) -> tuple[float, ...]:
        """The compiled row after its kind (run_kernel's layout)."""
        raise NotImplementedError

    KIND: int = run_kernel.FIXED_ANGLE

    def as_array(self) -> np.ndarray:
        """The controller's compiled row: its kind, its settings, zeros."""
        row = np.zeros(run_kernel.N_CONTROLLER)
        values = (self.KIND, *self.settings())
        row[: len(values)] = values
        return row

    def spec(self) -> str:
        """The controller as `cpod run --controller` takes it."""
        kind = next(k for k, c in CONTROLLERS.items() if c is type(self))
        values = dataclasses.asdict(self)  # type: ignore[call-overload]
        return ":".join(filter(None, (kind, ",".join(f"{k}={v!r}" for k, v in values.items()))))

    def __call__(self, apex: Apex) -> tuple[float, float]:
        """The compiled control law itself, on this apex."""
        return run_kernel.control(
            self.as_array(), apex.angle, apex.hip_torque, apex.height, apex.speed, apex.energy
        )


@dataclass(frozen=True)
class FixedAngle(_BuiltIn):
    """The run's own touchdown angle and hip torque every stride (the default)."""

    def settings(self) -> tuple[float, ...]:
        return ()


@dataclass(frozen=True)
class RaibertSpeed(_BuiltIn):
    """Raibert's speed control: angle = angle0 + gain (speed - target_speed), within
    +-max_angle.

    Parameters
    ----------
    angle0 : float
        Touchdown angle at the target speed [deg].
    gain : float
        [deg per m/s]; > 0 puts the foot further ahead the faster the runner goes.
    target_speed : float
        [m/s].
    max_angle : float
        The angle saturates at +-max_angle [deg], within (0, 90).
    """

    angle0: float
    gain: float
    target_speed: float
    max_angle: float = 60.0

    def __post_init__(self) -> None:
        for name in ("angle0", "gain", "target_speed", "max_angle"):
            object.__setattr__(self, name, require_number(name, getattr(self, name)))
        checked_float(self.max_angle, "max_angle", inside=(0.0, 90.0))
        checked_float(self.angle0, "angle0", inside=ANGLE)

    KIND = run_kernel.RAIBERT_SPEED

    def settings(self) -> tuple[float, ...]:
        return (self.angle0, self.gain, self.target_speed, self.max_angle)


@dataclass(frozen=True)
class EnergyRegulator(_BuiltIn):
    """Stride-to-stride energy regulation, as TD-SLIP's: hip torque = torque0 +
    gain (target_energy - E), E the apex energy.

    Parameters
    ----------
    torque0 : float
        Hip torque at the target energy [N m].
    gain : float
        [N m per J].
    target_energy : float
        [J], > 0.
    """

    torque0: float
    gain: float
    target_energy: float

    def __post_init__(self) -> None:
        for name in ("torque0", "gain", "target_energy"):
            object.__setattr__(self, name, require_number(name, getattr(self, name)))
        if not self.target_energy > 0.0:
            raise ParameterError(f"target_energy must be > 0, got {self.target_energy!r}")

    KIND = run_kernel.ENERGY_REGULATOR

    def settings(self) -> tuple[float, ...]:
        return (self.torque0, self.gain, self.target_energy)


@dataclass(frozen=True)
class RaibertEnergy(_BuiltIn):
    """Raibert's speed control for the angle and the energy regulator for the torque:
    angle = angle0 + gain (speed - target_speed) within +-max_angle, hip torque =
    torque0 + energy_gain (target_energy - E).  Parameters as RaibertSpeed's and
    EnergyRegulator's (``energy_gain`` [N m per J])."""

    angle0: float
    gain: float
    target_speed: float
    torque0: float
    energy_gain: float
    target_energy: float
    max_angle: float = 60.0

    KIND = run_kernel.RAIBERT_ENERGY

    def __post_init__(self) -> None:
        RaibertSpeed(self.angle0, self.gain, self.target_speed, self.max_angle)
        EnergyRegulator(self.torque0, self.energy_gain, self.target_energy)
        for name in dataclasses.asdict(self):
            object.__setattr__(self, name, float(getattr(self, name)))

    def settings(self) -> tuple[float, ...]:
        return (self.angle0, self.gain, self.target_speed, self.max_angle, self.torque0,
                self.energy_gain, self.target_energy)  # fmt: skip


@dataclass(frozen=True)
class LinearFeedback(_BuiltIn):
    """Linear stride-to-stride feedback about a gait: (angle, hip torque) =
    (angle0, torque0) - K ((height, speed) - (height0, speed0)), the angle within
    +-max_angle.  cpod.gait.feedback.design_feedback designs K (LQR or pole
    placement) from the apex map's Jacobians.

    Parameters
    ----------
    height0, speed0 : float
        The gait's apex [m, m/s].
    angle0, torque0 : float
        Its touchdown angle [deg] and hip torque [N m].
    k_angle_height, k_angle_speed : float
        The angle's gains [deg per m, deg per m/s].
    k_torque_height, k_torque_speed : float
        The torque's gains [N m per m, N m per m/s] (0: the torque stays torque0).
    max_angle : float
        The angle saturates at +-max_angle [deg], within (0, 90).
    """

    height0: float
    speed0: float
    angle0: float
    torque0: float
    k_angle_height: float
    k_angle_speed: float
    k_torque_height: float = 0.0
    k_torque_speed: float = 0.0
    max_angle: float = 60.0

    KIND = run_kernel.LINEAR_FEEDBACK

    def __post_init__(self) -> None:
        for name in dataclasses.asdict(self):
            object.__setattr__(self, name, require_number(name, getattr(self, name)))
        checked_float(self.max_angle, "max_angle", inside=(0.0, 90.0))
        checked_float(self.angle0, "angle0", inside=ANGLE)
        if not self.height0 > 0.0:
            raise ParameterError(f"height0 must be > 0, got {self.height0!r}")

    def settings(self) -> tuple[float, ...]:
        return tuple(dataclasses.asdict(self).values())


CONTROLLERS = {
    "fixed": FixedAngle,
    "raibert": RaibertSpeed,
    "energy": EnergyRegulator,
    "raibert_energy": RaibertEnergy,
    "linear": LinearFeedback,
}


def controller_from(spec: str | dict | None) -> _BuiltIn:
    """A built-in controller from its name and settings: None or ``fixed``;
    ``raibert:angle0=20,gain=5,target_speed=1`` or a mapping with ``kind``."""
    if spec is None:
        return FixedAngle()
    if isinstance(spec, str):
        kind, colon, rest = spec.partition(":")
        settings: dict = {}
        for item in rest.split(",") if colon else ():
            key, eq, value = (part.strip() for part in item.partition("="))
            if not eq or not key:
                raise ParameterError(f"controller setting {item!r}: write it as name=value")
            if key in settings:
                raise ParameterError(f"controller setting {key!r} is given twice")
            settings[key] = checked_float(value, f"controller setting {key}:")
    else:
        settings = dict(spec)
        kind = settings.pop("kind", None)
    if kind not in CONTROLLERS:
        raise ParameterError(f"controller must be one of {', '.join(CONTROLLERS)}, got {kind!r}")
    cls = CONTROLLERS[kind]
    fields = list(cls.__dataclass_fields__)
    unknown = [k for k in settings if k not in fields]
    if unknown:
        takes = ", ".join(fields) or "no settings"
        raise ParameterError(f"controller {kind}: unknown setting {unknown[0]!r} (takes {takes})")
    missing = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    missing = [name for name in missing if name not in settings]
    if missing:
        raise ParameterError(f"controller {kind}: missing setting {', '.join(missing)}")
    return cls(**settings)
