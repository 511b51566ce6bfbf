"""Linear stride-to-stride feedback designed from the apex map, and the check that a
gait's stated stability is what a run shows.

About a gait (x*, u*), x = (apex height, apex speed), u = (touchdown angle, hip
torque), the apex map is x' - x* = A (x - x*) + B (u - u*) to first order.  A
LinearFeedback u = u* - K (x - x*) makes it x' - x* = (A - B K)(x - x*): K by
discrete LQR (scipy.linalg.solve_discrete_are) or by pole placement
(scipy.signal.place_poles).  A and B come from central differences of the map.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import NamedTuple

import numpy as np

from cpod.gait import small_linalg
from cpod.gait.controllers import LinearFeedback
from cpod.gait.periodic import PeriodicGait, _length_scale, _level_speed, apex_map
from cpod.models import model_of
from cpod.params import ParameterError

INPUTS = ("angle", "hip_torque")
INPUT_STEPS = {"angle": 1e-4, "hip_torque": 1e-5}  # difference steps [deg], [N m]
GAIN_DIGITS = 10  # significant digits a gain is kept to (LAPACK's last bits vary by CPU)
DECAY_FLOOR = 1e-4  # observed_decay_rate's floor, of the perturbation


class FeedbackDesign(NamedTuple):
    """A designed feedback: the controller, the map's Jacobians A (2 x 2) and B
    (2 x inputs), the gain K (inputs x 2) and the eigenvalues of A (open loop) and of
    A - B K (closed loop, as designed)."""

    controller: LinearFeedback
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    open_loop: np.ndarray
    closed_loop: np.ndarray


def apex_jacobians(
    gait: PeriodicGait, params, inputs: tuple[str, ...] = INPUTS, **opts
) -> tuple[np.ndarray, np.ndarray]:
    """(A, B): d(height', speed') / d(height, speed) and / d(inputs) at the gait, by
    central differences (steps: FD_STEP of the leg's length scale; INPUT_STEPS)."""
    x0 = np.array([gait.height, gait.speed])
    scale = _length_scale(params)

    def image(x: np.ndarray, angle: float, torque: float) -> np.ndarray:
        p = dataclasses.replace(params, hip_torque=torque)
        step = apex_map(float(x[0]), float(x[1]), angle, p, **opts)
        if step.status != "ok":
            raise ParameterError(f"the map is not defined next to the gait ({step.status})")
        return np.array([step.height, step.speed])

    angle, torque = gait.angle, params.hip_torque
    columns = []
    for j in range(2):
        dx = np.zeros(2)
        dx[j] = 1e-5 * scale
        ahead, behind = image(x0 + dx, angle, torque), image(x0 - dx, angle, torque)
        columns.append((ahead - behind) / (2 * dx[j]))
    A = np.column_stack(columns)
    columns = []
    for name in inputs:
        h = INPUT_STEPS[name]
        da, dt = (h, 0.0) if name == "angle" else (0.0, h)
        ahead = image(x0, angle + da, torque + dt)
        behind = image(x0, angle - da, torque - dt)
        columns.append((ahead - behind) / (2 * h))
    return A, np.column_stack(columns)


def _rounded(values: np.ndarray) -> np.ndarray:
    """``values`` to GAIN_DIGITS significant digits: the same gains on any CPU."""
    return np.array([float(f"{v:.{GAIN_DIGITS - 1}e}") for v in np.ravel(values)]).reshape(
        np.shape(values)
    )


def design_feedback(
    gait: PeriodicGait,
    params,
    *,
    method: str = "lqr",
    inputs: tuple[str, ...] = INPUTS,
    poles: tuple[complex, ...] | None = None,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    max_angle: float = 60.0,
    **opts,
) -> FeedbackDesign:
    """A LinearFeedback about ``gait`` (found by find_periodic_gait with ``params``).

    Parameters
    ----------
    gait : PeriodicGait
        A found gait (its apex, angle; its hip torque is ``params.hip_torque``).
    params : Params or SlipParams
    method : {"lqr", "place"}
        Discrete LQR with weights Q (state, 2 x 2; default identity in m and m/s) and
        R (inputs; default identity in deg and N m), or pole placement at ``poles``
        (one per state, 2).
    inputs : tuple of str
        The inputs fed back: ``angle``, ``hip_torque`` or both.
    max_angle : float
        The controller's angle limit [deg].
    **opts
        As simulate_stride's.

    Returns
    -------
    FeedbackDesign
        Its gains kept to GAIN_DIGITS significant digits.
    """
    from scipy.linalg import solve_discrete_are
    from scipy.signal import place_poles

    model_of(params)
    if not isinstance(gait, PeriodicGait) or not gait.found:
        raise ParameterError("gait must be a found PeriodicGait")
    unknown = any(name not in INPUTS for name in inputs)
    if not inputs or unknown or len(set(inputs)) < len(inputs):
        raise ParameterError(f"inputs must be some of {', '.join(INPUTS)}, got {inputs!r}")
    if method not in ("lqr", "place"):
        raise ParameterError(f"method must be lqr or place, got {method!r}")
    A, B = apex_jacobians(gait, params, tuple(inputs), **opts)
    if method == "place":
        if poles is None or len(poles) != 2:
            raise ParameterError("method place needs poles: two closed-loop eigenvalues")
        K = place_poles(A, B, np.asarray(poles)).gain_matrix
    else:
        Q = np.eye(2) if Q is None else np.asarray(Q, dtype=float)
        R = np.eye(len(inputs)) if R is None else np.asarray(R, dtype=float)
        P = solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    K = _rounded(K)
    gains = {f"k_{u}_{x}": 0.0 for u in ("angle", "torque") for x in ("height", "speed")}
    for i, name in enumerate(inputs):
        short = "angle" if name == "angle" else "torque"
        gains[f"k_{short}_height"], gains[f"k_{short}_speed"] = float(K[i, 0]), float(K[i, 1])
    controller = LinearFeedback(gait.height, gait.speed, gait.angle, params.hip_torque,
                                max_angle=max_angle, **gains)  # fmt: skip
    closed = small_linalg.eigenvalues(A - B @ K)
    return FeedbackDesign(controller, A, B, K, small_linalg.eigenvalues(A), closed)


def observed_decay_rate(
    gait: PeriodicGait,
    params,
    controller=None,
    *,
    strides: int = 50,
    perturbation: float = 1e-3,
    **opts,
) -> tuple[float, int]:
    """The rate at which a run from the gait perturbed by ``perturbation`` (of the
    leg's length scale on the height, and of sqrt(g scale) on the speed) returns to
    it, and the strides the run lasted.  A gait of an energy level (one eigenvalue)
    is perturbed along its level: its height, the speed following from the energy.

    The rate is the geometric mean of |d_k+1| / |d_k| over the second half of the
    apexes whose deviation d_k from the gait (the larger of the two, each in units of
    its perturbation) is above 1e-4 (four decades: well above the gait's own
    residual): it tends to the spectral radius of the map (with the controller) as
    the run forgets its start.
    A run that ends before ``strides`` with its deviation above that floor gives inf.
    """
    from cpod.gait.runs import simulate_run

    scale = _length_scale(params)
    dh = perturbation * scale
    dv = perturbation * math.sqrt(params.g * scale)
    speed = gait.speed + dv
    if len(gait.eigenvalues) == 1:  # a gait of an energy level: perturbed along it
        speed = _level_speed(gait.energy, gait.height + dh, params, math.copysign(1, gait.speed))
    run = simulate_run(gait.height + dh, speed, gait.angle, strides, params, controller, **opts)
    rows = run.strides
    heights = [*rows.height, *rows.apex_height_next.iloc[-1:]]
    speeds = [*rows.speed, *rows.apex_speed_next.iloc[-1:]]
    deviations = [max(abs(h - gait.height) / dh, abs(v - gait.speed) / dv)
                  for h, v in zip(heights, speeds, strict=True) if math.isfinite(h)]  # fmt: skip
    kept = list(itertools.takewhile(lambda d: d > DECAY_FLOOR, deviations))
    if run.n_ok < strides and len(kept) == len(deviations):
        return math.inf, run.n_ok
    if len(kept) < 2:
        return 0.0, run.n_ok
    late = kept[(len(kept) - 1) // 2 :]  # (the second half: past the transient)
    return (late[-1] / late[0]) ** (1.0 / (len(late) - 1)), run.n_ok
