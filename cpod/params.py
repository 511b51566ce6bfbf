"""Physical parameters of the C-Pod (the paper's RHex values by default)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


class ParameterError(ValueError):
    """A model parameter or initial condition is not a usable number."""


def require_positive_finite(name: str, value: object) -> float:
    """Return ``value`` as a float > 0, or raise ParameterError naming ``name``."""
    number = require_finite(name, value)
    if number <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {number!r}")
    return number


def require_number(name: str, value: object) -> float:
    """``value`` as a finite float (any sign), or ParameterError naming ``name``."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return number


def require_finite(name: str, value: object, minimum: float = -math.inf) -> float:
    """Return ``value`` as a finite float >= ``minimum``, or raise ParameterError."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{name} must be finite, got {number!r}")
    if number < minimum:
        raise ParameterError(f"{name} must be >= {minimum:g}, got {number!r}")
    return number


def _check_fields(params: object, positive: tuple[str, ...]) -> None:
    for name in positive:
        object.__setattr__(params, name, require_positive_finite(name, getattr(params, name)))
    for name, minimum in (("damping", 0.0), ("hip_torque", -math.inf)):
        object.__setattr__(params, name, require_finite(name, getattr(params, name), minimum))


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
    damping : float
        Viscous damping c >= 0 in parallel with the leg spring, along the virtual
        leg [N s/m] (0: the paper's lossless leg).
    hip_torque : float
        Constant torque tau between body and leg during stance [N m]; > 0 pushes
        the body towards +x when the leg is vertical.

    Raises
    ------
    ParameterError
        (a ValueError) naming the parameter, if one is not a number, not finite,
        not > 0 (damping: < 0).
    """

    mass: float = 1.5
    r0: float = 0.19
    EI: float = 2.7859
    g: float = 9.81
    damping: float = 0.0
    hip_torque: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, ("mass", "r0", "EI", "g"))

    @property
    def l0(self) -> float:
        """Arc length of the whole leg, pi r0 (a half circle at rest)."""
        return math.pi * self.r0

    def as_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)


@dataclass(frozen=True)
class SlipParams:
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

    Raises
    ------
    ParameterError
        (a ValueError) naming the parameter, as for Params.
    """

    mass: float = 1.5
    leg_length: float = 2.0 * 0.19
    stiffness: float = 2.0 * 2.7859 / (math.pi * 0.19**3)
    g: float = 9.81
    damping: float = 0.0
    hip_torque: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, ("mass", "leg_length", "stiffness", "g"))

    def as_dict(self) -> dict[str, float]:
        """The parameters by name."""
        return asdict(self)


PARAM_NAMES: tuple[str, ...] = ("mass", "r0", "EI", "g", "damping", "hip_torque")
SLIP_PARAM_NAMES: tuple[str, ...] = (
    "mass",
    "leg_length",
    "stiffness",
    "g",
    "damping",
    "hip_torque",
)
MODEL_PARAMS = {"cpod": Params, "slip": SlipParams}
"""The parameter class of each model kind; the kernel takes the fields in order."""


def model_params(kind: str, **values: float | None) -> Params | SlipParams:
    """The parameters of model ``kind`` ('cpod' or 'slip') from keyword values (None
    or left out: the default).

    Raises
    ------
    ParameterError
        For an unknown kind, a parameter of the other model (named) or a bad value.
    """
    if kind not in MODEL_PARAMS:
        raise ParameterError(f"model must be one of {', '.join(MODEL_PARAMS)}, got {kind!r}")
    own = MODEL_PARAMS[kind].__dataclass_fields__
    for name, value in values.items():
        if value is not None and name not in own:
            takes = ", ".join(own)
            raise ParameterError(f"{name} is not a parameter of model {kind} (it takes {takes})")
    return MODEL_PARAMS[kind](**{k: v for k, v in values.items() if v is not None})
