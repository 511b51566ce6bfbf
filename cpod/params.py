"""Checks of the numbers a model's parameters, a stride's inputs and a config's values
are made of: the one number check every layer calls (checked_float), and the one
ParameterError it raises for a bad value."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable

# A number written as text: decimal (YAML 1.1 reads 1e-8 as text), or inf / nan
# (refused as not finite, not as text).  Not Python's underscores (1_0) nor hex.
FLOAT_TEXT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(inf|infinity|nan)", re.I)
ANGLE = (-90.0, 90.0)  # a touchdown angle [deg], from the vertical, open
_BEYOND = "a number beyond 1.8e308"  # an int too large for a float

# The bound each named parameter or input has when it is checked by name (checked_by_name):
# any finite number for these, >= 0 for damping, > 0 for any other.
SIGNED_NAMES = ("speed", "hip_torque")
AT_LEAST_ZERO_NAMES = ("damping",)
UNBOUNDED_NAMES = ("friction",)  # >= 0, and inf is a value (no limit)


class ParameterError(ValueError):
    """A model parameter or initial condition is not a usable number."""


def checked_float(
    value: object,
    name: str = "",
    *,
    above: float | None = None,
    at_least: float | None = None,
    inside: tuple[float, float] | None = None,
    text: bool = True,
    shown: Callable[[object], str] = repr,
    infinite: bool = False,
) -> float:
    """``value`` as a finite float, or ParameterError ``"{name} must be ..."``.

    ``value``: a number (not a bool) or, with ``text``, one written out (FLOAT_TEXT);
    ``name``: the message's start ('' for none); ``above``, ``at_least``, ``inside``:
    it must be > above, >= at_least, within the open interval of angles ``inside``
    [degrees] (ANGLE: a touchdown angle's); ``shown``: how a value
    that is no number is echoed (``repr``; a config's: cut short); ``infinite``:
    +inf is a value too (a friction coefficient's: no limit).

    The problems: ``must be a number``, ``must be finite``, ``must be > A``, ``must be
    >= A`` or ``must be within (A, B) degrees``, each ``, got ...`` (a number echoed as
    given if a short int, else as its float).
    """
    start = f"{name} " if name else ""
    if type(value) is float:  # (the common case, checked at every stride's call)
        number, written = value, None
    else:
        number, written = _as_float(value, start, text, shown)
    if infinite and number == math.inf:
        return number
    if infinite and math.isnan(number):
        raise ParameterError(f"{start}must be a number or inf, got nan")
    if not math.isfinite(number):  # (a number written beyond float range: echoed as written)
        got = repr(number) if not written or written.group(3) else shown(value)
        raise ParameterError(f"{start}must be finite, got {got}")
    if above is not None and not number > above:
        raise ParameterError(f"{start}must be > {above:g}, got {_given(value, number)}")
    if at_least is not None and not number >= at_least:
        raise ParameterError(f"{start}must be >= {at_least:g}, got {_given(value, number)}")
    if inside is not None and not inside[0] < number < inside[1]:
        low, high = inside
        bound = f"({low:g}, {high:g}) degrees"
        raise ParameterError(f"{start}must be within {bound}, got {_given(value, number)}")
    return number


def _as_float(
    value: object, start: str, text: bool, shown: Callable[[object], str]
) -> tuple[float, re.Match | None]:
    """checked_float's number from what is not a float, and the text's match if it was
    written out."""
    written = isinstance(value, str) and text and FLOAT_TEXT.fullmatch(value.strip())
    if isinstance(value, bool | bytes) or (isinstance(value, str) and not written):
        raise ParameterError(f"{start}must be a number, got {shown(value)}")
    try:
        return float(value), written or None  # type: ignore[arg-type]
    except OverflowError:
        raise ParameterError(f"{start}must be finite, got {_BEYOND}") from None
    except (TypeError, ValueError):
        raise ParameterError(f"{start}must be a number, got {shown(value)}") from None


def _given(value: object, number: float) -> str:
    """A number echoed in a message: as given if a short int, else as its float."""
    return repr(value) if type(value) is int and len(repr(value)) <= 20 else repr(number)


def bound_of(name: str) -> dict[str, float | bool]:
    """The bound of a parameter or input checked by name, as checked_float's keywords:
    none for SIGNED_NAMES, ``at_least=0`` for AT_LEAST_ZERO_NAMES, ``at_least=0`` and
    inf allowed for UNBOUNDED_NAMES, else ``above=0``."""
    if name in SIGNED_NAMES:
        return {}
    if name in UNBOUNDED_NAMES:
        return {"at_least": 0.0, "infinite": True}
    return {"at_least": 0.0} if name in AT_LEAST_ZERO_NAMES else {"above": 0.0}


def checked_by_name(name: str, value: object) -> float:
    """``value`` as a finite float within the bound of ``name`` (bound_of)."""
    return checked_float(value, name, **bound_of(name))


def require_positive_finite(name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0, or raise ParameterError naming ``name``."""
    return checked_float(value, name, above=0.0)


def require_number(name: str, value: object) -> float:
    """``value`` as a finite float (any sign), or ParameterError naming ``name``."""
    return checked_float(value, name)


def require_finite(name: str, value: object, minimum: float = -math.inf) -> float:
    """Return ``value`` as a finite float >= ``minimum``, or raise ParameterError."""
    return checked_float(value, name, at_least=None if minimum == -math.inf else minimum)


def check_fields(params: object, positive: tuple[str, ...]) -> None:
    """Check a frozen parameter dataclass in place: the ``positive`` fields finite and
    > 0, the others within their bound (bound_of: ``damping`` >= 0, ``hip_torque``
    any finite number, ``friction`` >= 0 or inf), ParameterError naming the first that
    is not."""
    for name in (f.name for f in dataclasses.fields(params)):  # type: ignore[arg-type]
        bound = {"above": 0.0} if name in positive else bound_of(name)
        object.__setattr__(params, name, checked_float(getattr(params, name), name, **bound))
