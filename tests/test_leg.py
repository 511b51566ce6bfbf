"""The C-leg as an exact elastic rod (cpod.leg): its toe stance by shooting, checked
against the rest shape, Castigliano's linear stiffness, the rod's own balance of
moments, a second formulation (collocation) and the work of its reaction."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from cpod import Params
from cpod.leg import toe_stance_equilibrium

P = Params()
R0, EI = P.r0, P.EI
K_TOE = 2.0 * EI / (math.pi * R0**3)  # Castigliano's toe stiffness at rest (the paper's)


def hip_at(distance: float, angle_deg: float, toe: float = 0.0) -> tuple[float, float]:
    """The hip ``distance`` from the toe, the hip-toe line ``angle_deg`` from the vertical
    (> 0: the toe behind the hip, as the C-Pod's toe stance at a negative leg angle)."""
    a = math.radians(angle_deg)
    return toe + distance * math.sin(a), distance * math.cos(a)


@pytest.mark.parametrize("angle", [5.0, 20.0, 40.0])
def test_without_load_the_leg_is_its_half_circle(angle):
    state = toe_stance_equilibrium(hip_at(2 * R0, angle), 0.0)
    assert math.hypot(state.Fx, state.Fy) < 1e-9 and state.U < 1e-20
    assert state.min_height > 0.0  # the arc stays above the ground before the toe


@pytest.mark.parametrize("angle", [5.0, 20.0, 40.0])
def test_a_small_load_gives_castiglianos_stiffness(angle):
    delta = 1e-6 * R0
    state = toe_stance_equilibrium(hip_at(2 * R0 - delta, angle), 0.0)
    assert math.hypot(state.Fx, state.Fy) / (K_TOE * delta) == pytest.approx(1.0, abs=1e-5)
    assert pytest.approx(0.5 * K_TOE * delta**2, rel=1e-5) == state.U


@pytest.mark.parametrize("delta", [0.05, 0.3, 0.6])
def test_a_free_hip_is_pushed_along_the_hip_toe_line(delta):
    hip = hip_at((2 - delta) * R0, 25.0)
    state = toe_stance_equilibrium(hip, 0.0)
    # a massless rod with zero moment at both ends is a two-force member
    assert (0.0 - hip[0]) * state.Fy - (0.0 - hip[1]) * state.Fx == pytest.approx(0, abs=1e-12)
    assert state.Fy > 0 and state.min_height > 0


@pytest.mark.parametrize("torque", [-0.3, 0.05, 0.3])
def test_the_hip_torque_is_the_reactions_moment_about_the_hip(torque):
    hip = hip_at(1.8 * R0, 25.0)
    state = toe_stance_equilibrium(hip, 0.0, hip_torque=torque)
    moment = (0.0 - hip[0]) * state.Fy - (0.0 - hip[1]) * state.Fx
    assert moment == pytest.approx(torque, abs=1e-12)


def test_collocation_agrees_with_shooting():
    hip = hip_at(1.7 * R0, 25.0)
    shot = toe_stance_equilibrium(hip, 0.0, hip_torque=0.1)
    length = math.pi * R0
    dx, dy = -hip[0], -hip[1]

    def rhs(s, z, p):  # z = (x, y, theta, theta'), p = (Rx, Ry)
        return np.vstack([np.cos(z[2]), np.sin(z[2]), z[3],
                          -(np.cos(z[2]) * p[1] - np.sin(z[2]) * p[0]) / EI])  # fmt: skip

    def bc(za, zb, p):
        return np.array([za[0], za[1], za[3] - 1 / R0 - 0.1 / EI, zb[0] - dx, zb[1] - dy,
                         zb[3] - 1 / R0])  # fmt: skip

    s = np.linspace(0.0, length, 50)
    theta = shot.theta0 + s / R0  # the rest shape's angles as the start
    start = np.vstack(
        [
            R0 * (np.sin(theta) - np.sin(theta[0])),
            -R0 * (np.cos(theta) - np.cos(theta[0])),
            theta,
            np.full_like(s, 1 / R0),
        ]
    )
    colloc = solve_bvp(rhs, bc, s, start, p=[0.0, 0.0], tol=1e-10, max_nodes=100000)
    assert colloc.success
    assert colloc.p == pytest.approx([shot.Fx, shot.Fy], rel=1e-6)


def test_the_reactions_work_along_a_path_is_the_strain_energy_gained():
    """Quasi-static: dU = -R . d(hip); 10-point Gauss-Legendre along a straight path."""
    start, end = np.array(hip_at(2 * R0, 25.0)), np.array(hip_at(1.6 * R0, 30.0))
    nodes, weights = np.polynomial.legendre.leggauss(10)
    work, guess = 0.0, None
    for t, w in sorted(zip(0.5 * (nodes + 1), 0.5 * weights, strict=True)):
        state = toe_stance_equilibrium(tuple(start + t * (end - start)), 0.0, guess=guess)
        guess = (state.theta0, state.Fx, state.Fy)
        work += w * (state.Fx * (end - start)[0] + state.Fy * (end - start)[1])
    final = toe_stance_equilibrium(tuple(end), 0.0)
    assert -work == pytest.approx(final.U, rel=1e-10)


def test_a_compressed_leg_with_its_toe_below_the_hip_would_roll():
    """Straight below the hip the unloaded toe's tangent is horizontal: any compression
    carries the arc below the ground beside it, a rolling stance, not a toe stance."""
    state = toe_stance_equilibrium((0.0, 2 * R0 - 0.01), 0.0)
    assert state.min_height < 0.0
