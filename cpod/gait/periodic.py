"""Periodic gaits: fixed points of the apex-to-apex return map and their stability.

A conservative model (SLIP without damping or torque, the C-Pod's toe-stance gaits)
keeps its energy from apex to apex, so its periodic gaits come in one-parameter
families, one per energy: on an energy level the map is one-dimensional, height ->
height' (the speed follows from the energy), and its slope is the gait's eigenvalue.
Otherwise the map (height, speed) -> (height', speed') has isolated fixed points and
two eigenvalues.  The eigenvalues come from the map's Jacobian by central
differences, taken with two steps and reported with their difference.

A gait is a gait when the whole apex state repeats: height and speed, with its sign
(a stride that bounces back with its speed reversed is none), to RESIDUAL_TOL.  The
linear algebra is cpod.gait.small_linalg's, the same bits on any CPU.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from cpod.gait import small_linalg
from cpod.gait.controllers import checked_controller
from cpod.models import model_of
from cpod.models.cpod import Params
from cpod.models.slip import Params as SlipParams
from cpod.params import (
    ANGLE,
    ParameterError,
    checked_float,
    require_number,
    require_positive_finite,
)
from cpod.sim.stride import simulate_stride

# A gait's whole apex state repeats to RESIDUAL_TOL: |height' - height| [m] and
# |speed' - speed| [m/s].  The searches converge their unknowns to CONVERGE_TOL, but on
# an energy level the speed repeats only as well as a stride keeps its energy: at
# rtol 1e-10, up to about 1e-9 m/s (Seyfarth's 80 kg runner).
RESIDUAL_TOL = 1e-8
CONVERGE_TOL = 1e-10
FD_STEP = 1e-5  # the difference step, in units of the leg's length scale (r0, L / 2)
SCAN_POINTS = 120  # apex heights tried on an energy level


class ApexStep(NamedTuple):
    """One step of the return map: the next apex, or NaN with the stride's status."""

    height: float
    speed: float
    status: str
    phases: str
    energy: float  # at the next apex [J] (NaN if none)


@dataclass(frozen=True)
class PeriodicGait:
    """A fixed point of the return map (find_periodic_gait).

    Attributes
    ----------
    height, speed : float
        The apex of the periodic gait [m, m/s].
    angle : float
        Its touchdown angle [deg].
    energy : float
        Its apex energy [J].
    eigenvalues : tuple of complex
        Of the apex-height map on the energy level (one), or of the full map (two).
    stable : bool
        Every eigenvalue inside the unit circle.
    residual : float
        The largest of |height' - height| [m] (and |speed' - speed| [m/s]).
    phases : str
        The stance phases of its stride.
    found : bool
        Whether the whole apex state repeats to RESIDUAL_TOL; if not, the other fields
        are the best point reached (or NaN) and ``message`` says why.
    eigenvalue_error : float
        The difference between the eigenvalues of two difference steps (their
        accuracy).
    message : str
    """

    height: float
    speed: float
    angle: float
    energy: float
    eigenvalues: tuple[complex, ...]
    stable: bool
    residual: float
    phases: str
    found: bool = True
    eigenvalue_error: float = math.nan
    message: str = "converged"


def apex_map(
    height: float,
    speed: float,
    angle: float,
    params: Params | SlipParams | None = None,
    controller=None,
    **opts,
) -> ApexStep:
    """One apex-to-apex stride: the next apex (ApexStep).  With a ``controller``
    (cpod.gait.controllers) the stride's angle and hip torque are its choice from this
    apex, as in simulate_run's first stride.  ``opts`` as simulate_stride's."""
    params = Params() if params is None else params
    if controller is not None:
        from cpod.gait.runs import controlled_stride_params

        angle, params = controlled_stride_params(controller, 0, height, speed, angle, params)
    r = simulate_stride(height, speed, angle, params, **opts)
    return ApexStep(r.apex_height_next, r.apex_speed_next, r.status, r.phases, r.E1)


def touchdown_height_of(angle: float, params: Params | SlipParams, opts: dict) -> float:
    """The hip height at which the leg at touchdown angle ``angle`` meets the ground
    (below it no stride is feasible), as the kernel computes it."""
    from cpod.sim.options import StrideOptions

    model = model_of(params)
    reading = opts.get("touchdown_angle", "leg")
    packed = StrideOptions(touchdown_angle=reading, model=model.NAME).as_record()
    return float(model.KERNEL.touchdown(float(angle), params.record(), packed).y)


def conserves_energy(params: Params | SlipParams) -> bool:
    """A model whose every stride keeps its energy (SLIP without damping or torque)."""
    return model_of(params).conserves_energy(params)


def check_energy_levels(params: Params | SlipParams, what: str = "energy") -> None:
    """ParameterError unless apex states of one energy are a meaningful search for
    ``params``: a leg with neither damper nor hip torque (SLIP's every stride keeps
    its energy, and so does the C-Pod's toe stance; a gait found there is checked to
    repeat its whole apex state).  With either, a stride's energy changes: its gaits
    are the full map's."""
    if params.damping != 0.0 or params.hip_torque != 0.0:
        raise ParameterError(
            f"{what} levels need a leg without damping or hip torque (damping "
            f"{params.damping:g} N s/m, hip_torque {params.hip_torque:g} N m): its strides "
            "change their energy; find its gaits on the full map, with guess=(height, speed)"
        )


def state_residual(step: ApexStep, height: float, speed: float) -> float:
    """How far the next apex is from (height, speed): max(|height' - height|,
    |speed' - speed|) [m, m/s], the speed with its sign; inf if there is none."""
    if step.status != "ok":
        return math.inf
    return max(abs(step.height - height), abs(step.speed - speed))


def _length_scale(params: Params | SlipParams) -> float:
    return model_of(params).length_unit_m(params)


def _level_speed(energy: float, height: float, params, sign: float) -> float:
    """The apex speed of height ``height`` on the energy level (NaN above it)."""
    kinetic = energy / params.mass - params.g * height
    return sign * math.sqrt(2.0 * kinetic) if kinetic >= 0.0 else math.nan


def find_periodic_gait(
    angle: float,
    params: Params | SlipParams | None = None,
    *,
    energy: float | None = None,
    guess: float | tuple[float, float] | None = None,
    controller=None,
    **opts,
) -> PeriodicGait:
    """A periodic gait at touchdown angle ``angle`` [deg].

    Parameters
    ----------
    angle : float
        Touchdown angle [deg], every stride.
    params : Params or SlipParams, optional
    energy : float, optional
        Apex energy [J]: find the fixed point of the height map on that energy level
        (for a leg without damping or hip torque; ParameterError otherwise), in the
        running direction of ``guess`` if it is a (height, speed) pair, else both
        (the found one nearest the guess height, or the lowest).  Without it, the
        fixed point of the full map (height, speed) -> (height', speed').
    guess : float or (float, float), optional
        An apex height [m], or (height, speed).  The energy level is scanned for sign
        changes of height' - height: the one nearest the guess is taken, without a
        guess the lowest.  The full map needs a guess.
    **opts
        As simulate_stride's (toe_to_rolling, touchdown_angle, rtol, ...).

    Returns
    -------
    PeriodicGait
        ``found`` False (with ``message``) where no fixed point was converged; where
        found, the whole apex state repeats: ``residual`` <= RESIDUAL_TOL.

    Raises
    ------
    ParameterError
        A bad argument (naming it), or an energy level for a leg with damping or
        hip torque.
    """
    params = Params() if params is None else params
    model_of(params)  # (ParameterError for what is no model's parameters)
    controller = checked_controller(controller)
    angle = checked_float(angle, "angle", inside=ANGLE)
    if guess is not None:
        values = [guess] if np.ndim(guess) == 0 else list(guess)
        if len(values) not in (1, 2):
            raise ParameterError(f"guess must be a height or (height, speed), got {guess!r}")
        guess = tuple(require_number("guess", v) for v in values)
        guess = guess[0] if len(guess) == 1 else guess
    opts = {**opts, "controller": controller}
    if energy is not None:
        energy = require_positive_finite("energy", energy)
        check_energy_levels(params)
        return _on_energy_level(angle, params, energy, guess, opts)
    if guess is None or np.ndim(guess) != 1 or len(guess) != 2:
        raise ParameterError("without energy, give guess=(height, speed) for the full map")
    if conserves_energy(params):
        raise ParameterError(
            "SLIP without damping or hip torque conserves energy: give energy= (its full "
            "map has an eigenvalue of exactly 1)"
        )
    return _full_map(angle, params, (float(guess[0]), float(guess[1])), opts)


def _not_found(angle: float, energy: float, message: str, dims: int = 1) -> PeriodicGait:
    nan = math.nan
    return PeriodicGait(nan, nan, angle, energy, (nan,) * dims, False, nan, "", False, nan, message)


def _on_energy_level(angle, params, energy, guess, opts) -> PeriodicGait:
    """The gait on the energy level: in the guess's running direction, or in both
    (the found one nearest the guess height, else the lowest)."""
    signs = (1.0, -1.0)
    if guess is not None and np.ndim(guess) == 1:
        signs = (-1.0,) if guess[1] < 0 else (1.0,)
        guess = float(guess[0])
    top = energy / (params.mass * params.g)  # the apex with no speed left
    low = touchdown_height_of(angle, params, opts)
    if not low < top:
        return _not_found(angle, energy, "the energy level lies below the touchdown height")
    gaits = [_level_gait(angle, params, energy, guess, opts, sign, low, top) for sign in signs]
    found = [g for g in gaits if g.found]
    if not found:
        why = "; ".join(f"{'forward' if s > 0 else 'backward'}: {g.message}"
                        for s, g in zip(signs, gaits, strict=True))  # fmt: skip
        best = min(gaits, key=lambda g: g.residual if math.isfinite(g.residual) else math.inf)
        return dataclasses.replace(best, message=why)
    return min(found, key=lambda g: abs(g.height - guess) if guess is not None else g.height)


def _level_gait(angle, params, energy, guess, opts, sign, low, top) -> PeriodicGait:
    """The fixed point of the height map on the energy level running in direction
    ``sign``: a stride whose speed turns round there is no point of it."""

    def excess(h: float) -> float:
        speed = _level_speed(energy, h, params, sign)
        if not math.isfinite(speed):
            return math.nan
        step = apex_map(h, speed, angle, params, **opts)
        if step.status != "ok" or not step.speed * sign > 0.0:
            return math.nan
        return step.height - h

    scale = _length_scale(params)
    # denser near the touchdown height, where the lowest gaits are
    heights = low + (top - low) * np.linspace(0.0, 1.0, SCAN_POINTS + 2)[1:-1] ** 2
    if guess is not None:  # near the guess first
        heights = heights[np.argsort(np.abs(heights - guess), kind="stable")]
    h, _ = _level_root(excess, heights, guess is not None)
    if not math.isfinite(h):  # (a sign change across a jump of the map is no fixed point)
        return _not_found(angle, energy, "no sign change of height' - height on the energy level")
    speed = _level_speed(energy, h, params, sign)
    step = apex_map(h, speed, angle, params, **opts)
    residual = state_residual(step, h, speed)

    def height_map(x: float) -> float:
        return apex_map(x, _level_speed(energy, x, params, sign), angle, params, **opts).height

    slopes = [_central(height_map, h, FD_STEP * scale * f) for f in (1.0, 0.5)]
    found = residual <= RESIDUAL_TOL
    message = "converged" if found else (
        f"the apex does not repeat: next speed {step.speed:.6g} m/s from {speed:.6g} m/s"
        if abs(step.height - h) <= RESIDUAL_TOL else f"residual {residual:.2g}")  # fmt: skip
    return PeriodicGait(
        h, speed, angle, energy, (complex(slopes[1]),), abs(slopes[1]) < 1.0, residual,
        step.phases, found, abs(slopes[0] - slopes[1]), message,
    )  # fmt: skip


def _level_root(excess, heights, near_guess: bool) -> tuple[float, float]:
    """The root of excess in the first bracket (_brackets) where it converges, else
    the one of least residual, and its residual (nan, inf: none)."""
    h, residual = math.nan, math.inf
    for bracket in _brackets(excess, heights, near_guess):
        try:
            root = brentq(excess, *bracket, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        except ValueError:  # the map fails inside the bracket: no root of it there
            continue
        if abs(excess(root)) < residual:
            h, residual = root, abs(excess(root))
        if residual <= CONVERGE_TOL:
            break
    return h, residual


def _brackets(excess, heights, near_guess: bool) -> list[tuple[float, float]]:
    """Neighbouring heights of the scan between which excess changes sign: from the
    lowest, or, given a guess (``heights`` sorted by distance from it), the nearest
    first."""
    values = [(h, excess(h)) for h in heights]
    ordered = sorted((h, e) for h, e in values if math.isfinite(e))
    pairs = [(a, b) for (a, fa), (b, fb) in zip(ordered, ordered[1:], strict=False) if fa * fb <= 0]
    if near_guess:
        pairs.sort(key=lambda ab: abs(0.5 * (ab[0] + ab[1]) - heights[0]))
    return pairs


def _damped(step_of, z: np.ndarray, dz: np.ndarray, residual: float) -> np.ndarray:
    """The Newton step ``dz``, halved (up to 30 times) until the residual falls."""
    for _ in range(30):
        trial = step_of(z + dz) - (z + dz)
        if np.all(np.isfinite(trial)) and np.max(np.abs(trial)) < residual:
            break
        dz *= 0.5
    return dz


def _central(f, x: float, h: float) -> float:
    return (f(x + h) - f(x - h)) / (2.0 * h)


def _full_map(angle, params, guess, opts) -> PeriodicGait:
    scale = _length_scale(params)
    steps = np.array([FD_STEP * scale, FD_STEP * scale])  # height [m], speed [m/s]

    def step_of(z: np.ndarray) -> np.ndarray:
        if not (z[0] > 0.0 and np.all(np.isfinite(z))):  # (a Newton step out of range)
            return np.full(2, np.nan)
        s = apex_map(z[0], z[1], angle, params, **opts)
        return np.array([s.height, s.speed]) if s.status == "ok" else np.full(2, np.nan)

    def jacobian(z: np.ndarray, factor: float) -> np.ndarray:
        cols = []
        for j in range(2):
            dz = np.zeros(2)
            dz[j] = steps[j] * factor
            cols.append((step_of(z + dz) - step_of(z - dz)) / (2 * dz[j]))
        return np.column_stack(cols)

    z = np.array(guess, dtype=float)
    residual = previous = math.inf
    for _ in range(50):
        image = step_of(z)
        if not np.all(np.isfinite(image)):
            return _not_found(angle, math.nan, "a Newton step left the running region", 2)
        f = image - z
        residual = float(np.max(np.abs(f)))
        # (converged, or within the tolerance and no longer gaining: the strides' noise)
        if residual <= CONVERGE_TOL or previous <= 2.0 * residual <= 2.0 * RESIDUAL_TOL:
            break
        previous = residual
        jac = jacobian(z, 1.0) - np.eye(2)
        if not np.all(np.isfinite(jac)):
            return _not_found(angle, math.nan, "the map is not differentiable here", 2)
        try:
            dz = small_linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            return _not_found(angle, math.nan, "singular Jacobian (a conservative model?)", 2)
        z = z + _damped(step_of, z, dz, residual)
    s = apex_map(z[0], z[1], angle, params, **opts)
    residual = state_residual(s, float(z[0]), float(z[1]))  # (of the point returned)
    found = residual <= RESIDUAL_TOL
    coarse, fine = jacobian(z, 1.0), jacobian(z, 0.5)
    eigen = tuple(complex(v) for v in small_linalg.eigenvalues(fine))
    error = float(np.max(np.abs(small_linalg.eigenvalues(coarse) - np.array(eigen))))
    energy = float(params.mass * (0.5 * z[1] ** 2 + params.g * z[0]))
    return PeriodicGait(
        float(z[0]), float(z[1]), angle, energy, eigen, all(abs(e) < 1.0 for e in eigen),
        residual, s.phases, found, error, "converged" if found else f"residual {residual:.2g}",
    )  # fmt: skip
