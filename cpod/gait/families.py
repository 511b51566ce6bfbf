"""Gait families: periodic gaits followed along one parameter by pseudo-arclength
continuation, with their folds and stability changes.

The unknowns are the apex height (a conservative model on an energy level, or at a
fixed apex speed) or the apex (height, speed) (the full map), and the parameter is
the touchdown angle, the energy, the apex speed or any model parameter.  Following
the curve by arclength rather than by the parameter passes folds, where the family
turns back; a fold is where the parameter's share of the tangent changes sign.

Every point is a gait: its whole apex state repeats (the speed with its sign, also
on an energy level) to RESIDUAL_TOL, or the family ends there and says why.  The
linear algebra is cpod.gait.small_linalg's: the same bits on any CPU.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import numpy as np

from cpod.gait import small_linalg
from cpod.gait.periodic import (
    CONVERGE_TOL,
    RESIDUAL_TOL,
    _length_scale,
    _level_speed,
    apex_map,
    check_energy_levels,
    conserves_energy,
    state_residual,
)
from cpod.models import model_of
from cpod.models.cpod import Params
from cpod.models.slip import Params as SlipParams
from cpod.params import ParameterError

FAMILY_PARAMETERS = ("angle", "energy", "speed")  # and any parameter of the model
MAX_POINTS = 2000
FAMILY_COLUMNS = (
    "parameter",
    "value",
    "height",
    "speed",
    "energy",
    "eigenvalue_1_re",
    "eigenvalue_1_im",
    "eigenvalue_2_re",  # (NaN on an energy level: its map has one eigenvalue)
    "eigenvalue_2_im",
    "abs_eigenvalue_max",
    "stable",
    "residual",
    "phases",
    "event",
)


class FamilyRefused(ParameterError):
    """A family that cannot be followed as asked, naming the config ``key`` to blame
    (``gait.guess``, ``gait.energy``, ``family.parameter``...)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


@dataclasses.dataclass(frozen=True)
class FamilySpec:
    """What to follow: ``parameter`` from ``start`` towards ``stop`` in steps of about
    ``step``, at touchdown ``angle`` [deg] (unless it is the parameter), on apex
    ``energy`` [J] or at apex ``speed`` [m/s] for a leg without damper or torque (None
    for the full map), from ``guess``: (height, speed), or on a level (height,), the
    running direction then the level speed's or forward."""

    parameter: str
    start: float
    stop: float
    step: float
    angle: float
    energy: float | None
    speed: float | None
    guess: tuple[float, ...]


def _is_conservative(spec: FamilySpec, params) -> bool:
    """Whether the family lies on energy levels (an energy or a speed given or
    followed), after checking its parameter is one (ParameterError)."""
    model_fields = [f.name for f in dataclasses.fields(params)]
    if spec.parameter not in FAMILY_PARAMETERS and spec.parameter not in model_fields:
        choices = ", ".join((*FAMILY_PARAMETERS, *model_fields))
        raise FamilyRefused(
            "family.parameter", f"family parameter must be one of {choices}, got {spec.parameter!r}"
        )
    conservative = spec.energy is not None or spec.speed is not None or spec.parameter in (
        "energy", "speed")  # fmt: skip
    if not conservative and conserves_energy(params):
        raise FamilyRefused(
            "gait",
            "SLIP without damping or hip torque conserves energy: its gaits come in "
            "families on energy levels (give an energy or a speed), and its full map "
            "has an eigenvalue of exactly 1",
        )
    if conservative:
        level = "speed" if spec.speed is not None or spec.parameter == "speed" else "energy"
        try:
            check_energy_levels(params, level)
        except ParameterError as error:
            raise FamilyRefused("params", str(error)) from None
        if spec.parameter in ("damping", "hip_torque"):
            raise FamilyRefused(
                "family.parameter",
                f"a family on {level} levels cannot follow {spec.parameter}: the strides "
                "would change their energy",
            )
    return conservative


def _direction(spec: FamilySpec) -> float:
    """+1 forward, -1 backward: the sign of the guess's speed, or of the level's."""
    if len(spec.guess) == 2 and spec.guess[1] < 0.0:
        return -1.0
    return -1.0 if spec.speed is not None and spec.speed < 0.0 else 1.0


def _setting(spec: FamilySpec, params, value: float):
    """(angle, energy, speed, params) with the family's parameter at ``value``."""
    angle, energy, speed, p = spec.angle, spec.energy, spec.speed, params
    if spec.parameter == "angle":
        angle = value
    elif spec.parameter == "energy":
        energy, speed = value, None
    elif spec.parameter == "speed":
        speed, energy = value, None
    else:
        p = dataclasses.replace(params, **{spec.parameter: value})
    return angle, energy, speed, p


def _residual_function(spec: FamilySpec, params, opts) -> tuple[Callable, int]:
    """G(x, value) = map(x) - x for the unknowns x, and their number."""
    conservative = _is_conservative(spec, params)
    setting = functools.partial(_setting, spec, params)
    sign = _direction(spec)
    nowhere = np.full(1 if conservative else 2, np.nan)

    def G(x: np.ndarray, value: float) -> np.ndarray:
        try:
            angle, energy, speed, p = setting(value)
            h = float(x[0])
            v = float(x[1]) if not conservative else (
                speed if speed is not None else _level_speed(energy, h, p, sign))  # fmt: skip
            # (a trial point beyond any stride's range: an angle past 90 deg, a height
            # <= 0, damping < 0, is no gait of the family)
            step = apex_map(h, v, angle, p, **opts) if math.isfinite(v) else None
        except ParameterError:
            return nowhere
        if step is None or step.status != "ok":
            return nowhere
        if conservative:  # (the speed must not turn round)
            return np.array([step.height - h]) if step.speed * v > 0.0 else nowhere
        return np.array([step.height - h, step.speed - v])

    G.setting, G.opts, G.sign = setting, opts, sign  # type: ignore[attr-defined]
    return G, 1 if conservative else 2


def _jacobian(G, z: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """dG/dz by central differences; one-sided where one side is out of range (a
    parameter at its bound, damping = 0)."""
    n = len(z) - 1
    cols = []
    centre = None
    for j in range(n + 1):
        dz = np.zeros(n + 1)
        dz[j] = steps[j]
        ahead, behind = G(*_split(z + dz)), G(*_split(z - dz))
        if np.all(np.isfinite(ahead)) and np.all(np.isfinite(behind)):
            cols.append((ahead - behind) / (2 * steps[j]))
            continue
        centre = G(*_split(z)) if centre is None else centre
        one_sided = (ahead - centre) if np.all(np.isfinite(ahead)) else (centre - behind)
        cols.append(one_sided / steps[j])
    return np.column_stack(cols)


def _split(z: np.ndarray) -> tuple[np.ndarray, float]:
    return z[:-1], float(z[-1])


def _tangent(jac: np.ndarray, previous: np.ndarray | None, scales: np.ndarray) -> np.ndarray | None:
    """Unit null vector of the n x (n+1) Jacobian (in scaled variables), oriented as
    the previous tangent; None where the Jacobian is not of full rank."""
    t = small_linalg.null_vector(jac * scales)
    if t is not None and previous is not None and small_linalg.dot(t, previous) < 0:
        t = -t
    return t


def _correct(G, z_pred, t, scales, steps) -> tuple[np.ndarray, float] | None:
    """Newton on G = 0 with the arclength condition t . (z - z_pred) = 0."""
    z = z_pred.copy()
    for _ in range(12):
        g = G(*_split(z))
        if not np.all(np.isfinite(g)):
            return None
        residual = float(np.max(np.abs(g)))
        if residual <= CONVERGE_TOL:
            return z, residual
        jac = _jacobian(G, z, steps)
        if not np.all(np.isfinite(jac)):
            return None
        system = np.vstack([jac * scales, t])
        rhs = np.concatenate([-g, [-small_linalg.dot(t, (z - z_pred) / scales)]])
        try:
            dz = small_linalg.solve(system, rhs) * scales
        except np.linalg.LinAlgError:
            return None
        z = z + dz
    return None


def _map_eigenvalues(G, z: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Eigenvalues of the return map at the fixed point z: those of I + dG/dx."""
    n = len(z) - 1
    jac = _jacobian(G, z, steps)[:, :n]
    return small_linalg.eigenvalues(np.eye(n) + jac)


def follow_family(
    spec: FamilySpec, params: Params | SlipParams | None = None, **opts
) -> list[dict]:
    """The family's points (FAMILY_COLUMNS) from ``spec.start`` until the parameter
    leaves [start, stop] (either way round), the continuation fails, or MAX_POINTS.
    ``event`` marks a ``fold``, a ``stability change`` or why the family ``ended``."""
    params = Params() if params is None else params
    model_of(params)  # (ParameterError for what is no model's parameters)
    G, n = _residual_function(spec, params, opts)
    scale = _length_scale(params)
    span = abs(spec.stop - spec.start)
    # a unit of arclength: the parameter's step, or 5 % of the leg's length scale
    scales = np.array([0.05 * scale] * n + [abs(spec.step)])
    steps = np.array([1e-5 * scale] * n + [1e-6 * max(abs(spec.step), 1e-3)])
    low, high = sorted((spec.start, spec.stop))
    x0 = np.array(spec.guess[:n], dtype=float)
    first = _correct_fixed(G, x0, spec.start, steps[:n])
    point = None if first is None else _point(G, spec, np.append(first, spec.start), steps, "")
    if point is None or point["residual"] > RESIDUAL_TOL:
        raise FamilyRefused(
            "gait.guess",
            f"no periodic gait near the guess {tuple(spec.guess)} at {spec.parameter} = "
            f"{spec.start:g}"
            + ("" if point is None else f" (the apex does not repeat: {point['residual']:.2g})"),
        )
    z = np.append(first, spec.start)
    direction = np.zeros(n + 1)
    direction[-1] = math.copysign(1.0, spec.stop - spec.start)
    t = _tangent(_jacobian(G, z, steps), direction, scales)
    ds = 0.5
    points = [point]
    if t is None:
        _ended(points, "ended: the family's tangent is not defined here")
        return points
    while True:
        if len(points) >= MAX_POINTS:
            _ended(points, f"ended: {MAX_POINTS} points (a larger step goes further)")
            break
        result = _arclength_step(G, z, t, ds, scales, steps)
        if result is None:
            if ds < 1e-4:
                _ended(points, "ended: the continuation failed")
                break
            ds *= 0.5
            continue
        z_new, t_new = result
        if not low - 1e-12 * span <= z_new[-1] <= high + 1e-12 * span:
            _ended(points, "ended: left the range")
            break
        point = _point(G, spec, z_new, steps, "fold" if t_new[-1] * t[-1] < 0 else "")
        if point["residual"] > RESIDUAL_TOL:
            _ended(points, f"ended: the next apex does not repeat ({point['residual']:.2g})")
            break
        if point["stable"] != points[-1]["stable"]:
            point["event"] = (point["event"] + ", " if point["event"] else "") + "stability change"
        points.append(point)
        z, t = z_new, t_new
        ds = min(ds * 1.3, 1.0)
    return points


def _arclength_step(G, z, t, ds, scales, steps) -> tuple[np.ndarray, np.ndarray] | None:
    """The next point along the family, ``ds`` on from ``z`` along the tangent ``t``,
    and its tangent; None where the step failed or may have jumped branches."""
    z_pred = z + ds * t * scales
    result = _correct(G, z_pred, t, scales, steps)
    if result is None:
        return None
    t_new = _tangent(_jacobian(G, result[0], steps), t, scales)
    if t_new is None:
        return None
    # a step that turns the curve sharply or lands far from its prediction may have
    # jumped to another branch: shorten it
    moved = small_linalg.norm((result[0] - z_pred) / scales)
    if small_linalg.dot(t_new, t) < math.cos(math.radians(15.0)) or moved > 0.3 * ds:
        return None
    return result[0], t_new


def _ended(points: list[dict], why: str) -> None:
    """Mark the last point with why the family ends there (after any event of its own)."""
    points[-1]["event"] = ", ".join(filter(None, (points[-1]["event"], why)))


def _correct_fixed(G, x0, value, steps) -> np.ndarray | None:
    """Newton on G(x, value) = 0 in x alone, from x0."""
    x = x0.copy()
    for _ in range(30):
        g = G(x, value)
        if not np.all(np.isfinite(g)):
            return None
        if np.max(np.abs(g)) <= CONVERGE_TOL:
            return x
        cols = []
        for j in range(len(x)):
            dx = np.zeros(len(x))
            dx[j] = steps[j]
            cols.append((G(x + dx, value) - G(x - dx, value)) / (2 * steps[j]))
        try:
            x = x + small_linalg.solve(np.column_stack(cols), -g)
        except np.linalg.LinAlgError:
            return None
    return None


def _point(G, spec: FamilySpec, z: np.ndarray, steps: np.ndarray, event: str) -> dict:
    x, value = _split(z)
    angle, energy, speed, p = G.setting(value)
    height = float(x[0])
    if len(x) == 2:
        speed = float(x[1])
    elif speed is None:
        speed = _level_speed(energy, height, p, G.sign)
    step = apex_map(height, speed, angle, p, **G.opts)
    eigen = _map_eigenvalues(G, z, steps)
    eigen = np.append(eigen, complex(np.nan, np.nan)) if len(eigen) == 1 else eigen
    largest = float(np.nanmax(np.abs(eigen)))
    return {
        "parameter": spec.parameter,
        "value": value,
        "height": height,
        "speed": speed,
        "energy": p.mass * (0.5 * speed * speed + p.g * height),
        "eigenvalue_1_re": float(np.real(eigen[0])),
        "eigenvalue_1_im": float(np.imag(eigen[0])),
        "eigenvalue_2_re": float(np.real(eigen[1])),
        "eigenvalue_2_im": float(np.imag(eigen[1])),
        "abs_eigenvalue_max": largest,
        "stable": largest < 1.0,
        "residual": state_residual(step, height, speed),  # (the whole apex state)
        "phases": step.phases,
        "event": event,
    }
