"""Model and solver options of a stride, validated once and packed for the kernel."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cpod.params import ParameterError, Params, require_positive_finite
from cpod.sim import codes

INTEGRATORS = ("fast", "scipy")


@dataclass(frozen=True)
class StrideOptions:
    """toe_to_rolling: let toe stance switch back to rolling when the arc would pass
    below the ground (not in the paper); fall_height: hip height, in units of r0, at
    which the body has fallen; t_max: longest stance [s]; rtol, atol: tolerances of
    the adaptive integrator; integrator: 'fast' (compiled) or 'scipy' (solve_ivp);
    max_switches: more rolling/toe switches than this in one stance is status zeno."""

    toe_to_rolling: bool = False
    fall_height: float = 0.05
    t_max: float = 5.0
    rtol: float = 1.0e-10
    atol: float = 1.0e-12
    integrator: str = "fast"
    max_switches: int = codes.MAX_SWITCHES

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
            or (self.max_switches < 0)
        ):
            raise ParameterError(
                f"max_switches must be a whole number >= 0, got {self.max_switches!r}"
            )
        if self.integrator not in INTEGRATORS:
            raise ParameterError(
                f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}"
            )

    def as_array(self) -> np.ndarray:
        opts = np.empty(codes.N_OPT)
        opts[codes.OPT_TOE_TO_ROLLING] = 1.0 if self.toe_to_rolling else 0.0
        opts[codes.OPT_FALL_HEIGHT] = self.fall_height
        opts[codes.OPT_T_MAX] = self.t_max
        opts[codes.OPT_RTOL] = self.rtol
        opts[codes.OPT_ATOL] = self.atol
        opts[codes.OPT_MAX_SWITCHES] = self.max_switches
        return opts


def params_array(params: Params) -> np.ndarray:
    return np.array([params.mass, params.r0, params.EI, params.g])


def check_initial_condition(height: object, speed: object, angle: object) -> tuple[float, ...]:
    """(height, speed, angle) as floats: height > 0 m, speed finite, angle in (-90, 90)
    degrees.  Raises ParameterError naming the offending value."""
    h = require_positive_finite("height", height)
    values = []
    for name, value in (("speed", speed), ("angle", angle)):
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ParameterError(f"{name} must be a number, got {value!r}") from None
        if isinstance(value, bool) or not math.isfinite(number):
            raise ParameterError(f"{name} must be a finite number, got {value!r}")
        values.append(number)
    if not -90.0 < values[1] < 90.0:
        raise ParameterError(f"angle must be within (-90, 90) degrees, got {values[1]!r}")
    return h, values[0], values[1]
