"""Model and solver options of a stride, validated once and packed for the kernel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from cpod.models import MODEL_NAMES, model_module
from cpod.models.protocol import typed_once
from cpod.params import ParameterError, require_number, require_positive_finite
from cpod.sim import codes

INTEGRATORS = ("fast", "scipy")
TOUCHDOWN_ANGLES = ("leg", "virtual_leg")


@dataclass(frozen=True)
class StrideOptions:
    """toe_to_rolling: let toe stance switch back to rolling when the arc would pass
    below the ground (not in the paper); fall_height: hip height, in units of r0 (SLIP:
    of leg_length / 2), at which the body has fallen; t_max: longest stance [s]; rtol,
    atol: tolerances of the adaptive integrator; integrator: 'fast' (compiled) or
    'scipy' (solve_ivp); max_switches: more rolling/toe switches than this in one
    stance is status zeno; touchdown_angle: 'leg' (the paper's phi) or 'virtual_leg'
    (the angle of the hip-contact line, C-Pod only); model: 'cpod' or 'slip'."""

    toe_to_rolling: bool = False
    fall_height: float = 0.05
    t_max: float = 5.0
    rtol: float = 1.0e-10
    atol: float = 1.0e-12
    integrator: str = "fast"
    max_switches: int = codes.MAX_SWITCHES
    touchdown_angle: str = "leg"
    model: str = "cpod"

    def __post_init__(self) -> None:
        if not isinstance(self.toe_to_rolling, bool | np.bool_):
            raise ParameterError(
                f"toe_to_rolling must be true or false, got {self.toe_to_rolling!r}"
            )
        for name in ("fall_height", "t_max", "rtol", "atol"):
            object.__setattr__(self, name, require_positive_finite(name, getattr(self, name)))
        if (
            isinstance(self.max_switches, bool)
            or not isinstance(self.max_switches, int)
            or not 0 <= self.max_switches <= codes.MAX_SWITCHES_LIMIT
        ):
            raise ParameterError(
                f"max_switches must be a whole number within 0..{codes.MAX_SWITCHES_LIMIT}, "
                f"got {self.max_switches!r}"
            )
        for name, choices in (
            ("integrator", INTEGRATORS),
            ("touchdown_angle", TOUCHDOWN_ANGLES),
            ("model", MODEL_NAMES),
        ):
            if getattr(self, name) not in choices:
                raise ParameterError(
                    f"{name} must be one of {', '.join(choices)}, got {getattr(self, name)!r}"
                )
        for name, default in model_module(self.model).FIXED_OPTIONS.items():
            if getattr(self, name) != default:
                raise ParameterError(f"{name} is a C-Pod option: SLIP has one stance phase")

    def as_record(self) -> KernelOptions:
        """The options the compiled kernel reads (KernelOptions)."""
        return KernelOptions(
            self.toe_to_rolling,
            self.touchdown_angle == "virtual_leg",
            float(self.fall_height),
            float(self.t_max),
            float(self.rtol),
            float(self.atol),
            int(self.max_switches),
        )


@typed_once
class KernelOptions(NamedTuple):
    """The options record the compiled kernel takes (numba compiles it to a struct).

    toe_to_rolling, virtual_leg_angle: the C-Pod's re-entry and touchdown-angle
    reading (models read the options that are theirs); fall_height: in the model's
    length unit; t_max [s]; rtol, atol: the integrator's tolerances; max_switches:
    phase switches in one stance beyond which the status is zeno."""

    toe_to_rolling: bool
    virtual_leg_angle: bool
    fall_height: float
    t_max: float
    rtol: float
    atol: float
    max_switches: int


def check_initial_condition(height: object, speed: object, angle: object) -> tuple[float, ...]:
    """(height, speed, angle) as floats: height > 0 m, speed finite, angle in (-90, 90)
    degrees.  Raises ParameterError naming the offending value."""
    h = require_positive_finite("height", height)
    v, a = require_number("speed", speed), require_number("angle", angle)
    if not -90.0 < a < 90.0:
        raise ParameterError(f"angle must be within (-90, 90) degrees, got {a!r}")
    return h, v, a
