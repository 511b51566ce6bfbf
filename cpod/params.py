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

    Raises
    ------
    ParameterError
        (a ValueError) naming the parameter, if one is not a number, not finite or
        not > 0.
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
        """The four parameters by name."""
        return asdict(self)


PARAM_NAMES: tuple[str, ...] = ("mass", "r0", "EI", "g")
