"""The massless half-circular leg as an inextensible, unshearable planar rod of
natural curvature 1/r0, bending stiffness EI and length pi r0 (a Kirchhoff elastica),
in quasi-static equilibrium.

Arc length s runs from the hip (s = 0) to the toe (s = L = pi r0); the centre line is
(x(s), y(s)) with tangent angle theta(s), x' = cos theta, y' = sin theta.  A rod loaded
only at its ends carries one constant internal force n (the force the part beyond s
exerts on the part before it); the bending moment m = EI (theta' - 1/r0) obeys
m' = -(x' n_y - y' n_x).  In toe stance the toe is pinned at its ground point with
zero moment there, so n is the ground's force on the toe, R, and the leg pushes the
body with R; at the hip the moment is the hip torque (0: a free hip).  Shooting on
the hip angle theta(0) and R meets the toe's position and m(L) = 0.  The strain energy
is U = int EI (theta' - 1/r0)^2 / 2 ds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

RTOL, ATOL = 1e-12, 1e-14  # the shooting's integration tolerances (s in m)
RESIDUAL_TOL = 1e-12  # the boundary conditions' residual [m, and m/m for theta']


class ElasticaState(NamedTuple):
    """The leg's equilibrium: ``phase`` ('toe'), the force on the hip Fx, Fy [N] (the
    ground's force on the leg, which the massless leg passes on), the hip angle
    ``theta0`` [rad] (the centre line's tangent at the hip, from +x), the strain
    energy U [J], the lowest point of the centre line above the ground before the
    toe [m] (< 0: the arc passes below the ground, and the stance is not a toe
    stance), and the boundary residual."""

    phase: str
    Fx: float
    Fy: float
    theta0: float
    U: float
    min_height: float
    residual: float


def _rod_rhs(r0: float, EI: float, force: tuple[float, float]):
    """d/ds (x, y, theta, theta', U) of the rod under the constant internal force."""
    fx, fy = force

    def rhs(s: float, z: np.ndarray) -> np.ndarray:
        theta, curvature = z[2], z[3]
        c, s_ = math.cos(theta), math.sin(theta)
        bend = curvature - 1.0 / r0
        return np.array([c, s_, curvature, -(c * fy - s_ * fx) / EI, 0.5 * EI * bend * bend])

    return rhs


def _shoot(unknowns, r0: float, EI: float, hip_moment: float, dense: bool = False):
    """Integrate the rod from the hip with (theta0, Rx, Ry): its solve_ivp solution."""
    theta0, fx, fy = unknowns
    start = np.array([0.0, 0.0, theta0, 1.0 / r0 + hip_moment / EI, 0.0])
    return solve_ivp(_rod_rhs(r0, EI, (fx, fy)), (0.0, math.pi * r0), start, method="DOP853",
                     rtol=RTOL, atol=ATOL, dense_output=dense)  # fmt: skip


def toe_stance_equilibrium(
    hip: tuple[float, float],
    toe: float,
    *,
    hip_torque: float = 0.0,
    r0: float = 0.19,
    EI: float = 2.7859,
    guess: tuple[float, float, float] | None = None,
) -> ElasticaState:
    """The leg's equilibrium with its toe pinned at (toe, 0) and the hip at ``hip``.

    Parameters
    ----------
    hip : (float, float)
        The hip's position (x, y) [m], y > 0.
    toe : float
        The toe's ground x [m].
    hip_torque : float
        The moment the hip applies to the leg [N m] (0: a free hip).
    r0, EI : float
        The leg's rest radius [m] and bending stiffness [N m^2] (Params' values).
    guess : (theta0, Fx, Fy), optional
        A starting point (the last state along a path); by default the rest shape
        turned onto the hip-toe line, unloaded.

    Returns
    -------
    ElasticaState
        ValueError if the shooting does not meet the conditions to RESIDUAL_TOL.
    """
    dx, dy = toe - hip[0], -hip[1]
    if guess is None:  # the unloaded half circle whose chord is the hip-toe line
        guess = (math.atan2(dy, dx) - 0.5 * math.pi, 0.0, 0.0)

    def residual(unknowns: np.ndarray) -> np.ndarray:
        end = _shoot(unknowns, r0, EI, hip_torque).y[:, -1]
        return np.array([end[0] - dx, end[1] - dy, r0 * (end[3] - 1.0 / r0)])

    scale = np.array([1.0, EI / r0**2, EI / r0**2])  # (forces of order EI / r0^2)
    found = root(lambda u: residual(u * scale), np.asarray(guess) / scale, method="hybr",
                 options={"xtol": 1e-15})  # fmt: skip
    unknowns = found.x * scale
    error = float(np.max(np.abs(residual(unknowns))))
    if not error <= RESIDUAL_TOL:
        raise ValueError(f"the toe stance's shooting did not converge: residual {error:.2g}")
    solution = _shoot(unknowns, r0, EI, hip_torque, dense=True)
    s = np.linspace(0.0, math.pi * r0, 201)[:-1]  # (before the toe, which is on the ground)
    heights = hip[1] + solution.sol(s)[1]
    theta0, fx, fy = (float(v) for v in unknowns)
    return ElasticaState("toe", fx, fy, theta0, float(solution.y[4, -1]),
                         float(heights[1:].min()), error)  # fmt: skip
