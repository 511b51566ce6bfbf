"""Physical parameters of the C-Pod (the paper's RHex values by default)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


class ParameterError(ValueError):
    """A model parameter or initial condition is not a usable number."""


def require_positive_finite(name: str, value: object) -> float:
    """Return ``value`` as a float, or raise ParameterError naming ``name``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{name} must be finite, got {number!r}")
    if number <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {number!r}")
    return number


@dataclass(frozen=True)
class Params:
    """Body and leg parameters (SI units).

    mass: body mass [kg]; r0: radius of the uncompressed leg [m];
    EI: bending stiffness of the leg's cross-section [N m^2];
    g: gravitational acceleration [m/s^2].  The leg's arc length is l0 = pi r0.
    """

    mass: float = 1.5
    r0: float = 0.19
    EI: float = 2.7859
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("mass", "r0", "EI", "g"):
            object.__setattr__(self, name, require_positive_finite(name, getattr(self, name)))

    @property
    def l0(self) -> float:
        """Arc length of the whole leg, pi r0 (a half circle at rest)."""
        return math.pi * self.r0

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


PARAM_NAMES: tuple[str, ...] = ("mass", "r0", "EI", "g")
