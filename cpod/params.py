"""Checks of the numbers a model's parameters and a stride's inputs are made of: the
one ParameterError every layer raises for a bad value."""

from __future__ import annotations

import math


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


def check_fields(params: object, positive: tuple[str, ...]) -> None:
    """Check a frozen parameter dataclass in place: the ``positive`` fields finite and
    > 0, ``damping`` finite and >= 0, ``hip_torque`` finite (ParameterError)."""
    for name in positive:
        object.__setattr__(params, name, require_positive_finite(name, getattr(params, name)))
    for name, minimum in (("damping", 0.0), ("hip_torque", -math.inf)):
        object.__setattr__(params, name, require_finite(name, getattr(params, name), minimum))
