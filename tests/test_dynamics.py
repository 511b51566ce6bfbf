"""Stance forces and kinematic rates: continuity across phases, calculus identities."""

import math

import numpy as np
import pytest

from cpod.models.c_leg import (
    rolling_deflection,
    rolling_stance_force,
    rolling_stance_rates,
    rolling_toe_circle_angle,
    toe_stance_force,
    toe_stance_rates,
    toe_stance_toe_circle_angle,
)
from cpod.models.geometry import rolling_half_arc_angle

from .conftest import L0, R0

EI = 2.7859


def boundary_states(n=40, seed=11):
    """Hip states where the rolling contact has just reached the toe (l = l0)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        u = rng.uniform(1.0, 2.2)  # compressed: r = l0 / (2u) < r0 needs u > pi/2 ... mixed
        r = L0 / (2 * u)
        y = 2 * r * math.sin(u) ** 2
        x_t = rng.uniform(-1, 1)
        x = x_t - r * math.sin(2 * u)
        yield x, y, x_t, rng.uniform(-2, 2), rng.uniform(-2, 2)


def test_force_is_continuous_across_rolling_and_toe_stance():
    for x, y, x_t, _, _ in boundary_states():
        # rolling stance whose contact is at the toe: x_c,td = x_t, l_td = l0
        f_roll, vx_r, vy_r, rho_r = rolling_stance_force(x, y, x_t, L0, R0, EI)
        f_toe, vx_t, vy_t, rho_t = toe_stance_force(x, y, x_t, R0, EI)
        assert f_roll == pytest.approx(f_toe, rel=1e-10, abs=1e-9)
        assert (vx_r, vy_r, rho_r) == pytest.approx((vx_t, vy_t, rho_t), abs=1e-12)
        # and the toe's circle angle is zero in both descriptions
        assert rolling_toe_circle_angle(x, y, x_t, L0, R0) == pytest.approx(0.0, abs=1e-12)
        assert toe_stance_toe_circle_angle(x, y, x_t, R0) == pytest.approx(0.0, abs=1e-12)


def central_difference(f, state, h=1e-6):
    x, y, vx, vy = state
    return (f(x + h * vx, y + h * vy) - f(x - h * vx, y - h * vy)) / (2 * h)


def test_rolling_rates_are_the_time_derivatives():
    rng = np.random.default_rng(2)
    for _ in range(50):
        l_td = rng.uniform(0.5, 0.95) * L0
        x, y = rng.uniform(-0.05, 0.05), rng.uniform(0.25, 0.37)
        vx, vy = rng.uniform(-2, 2), rng.uniform(-2, 2)
        if math.isnan(rolling_half_arc_angle(x, y, 0.0, l_td)):
            continue
        d_rate, psi_rate = rolling_stance_rates(x, y, vx, vy, 0.0, l_td, R0)
        state = (x, y, vx, vy)
        fd_d = central_difference(
            lambda a, b, l_td=l_td: rolling_deflection(a, b, 0.0, l_td, R0), state
        )
        fd_p = central_difference(
            lambda a, b, l_td=l_td: rolling_toe_circle_angle(a, b, 0.0, l_td, R0), state
        )
        assert d_rate == pytest.approx(fd_d, rel=1e-6, abs=1e-8)
        assert psi_rate == pytest.approx(fd_p, rel=1e-6, abs=1e-8)


def test_toe_rates_are_the_time_derivatives():
    rng = np.random.default_rng(4)
    for _ in range(50):
        x, y = rng.uniform(-0.2, 0.2), rng.uniform(0.15, 0.37)
        vx, vy = rng.uniform(-2, 2), rng.uniform(-2, 2)
        if math.hypot(x, y) >= 0.99 * L0:
            continue
        rho_rate, psi_rate = toe_stance_rates(x, y, vx, vy, 0.0, R0)
        fd_r = central_difference(lambda a, b: math.hypot(a, b), (x, y, vx, vy))
        fd_p = central_difference(
            lambda a, b: toe_stance_toe_circle_angle(a, b, 0.0, R0), (x, y, vx, vy)
        )
        assert rho_rate == pytest.approx(fd_r, rel=1e-6, abs=1e-8)
        assert psi_rate == pytest.approx(fd_p, rel=1e-6, abs=1e-8)


def test_psi_rate_agrees_across_the_boundary():
    # The toe's circle angle moves at the same rate in either description at l = l0.
    for x, y, x_t, vx, vy in boundary_states():
        _, in_rolling = rolling_stance_rates(x, y, vx, vy, x_t, L0, R0)
        _, in_toe = toe_stance_rates(x, y, vx, vy, x_t, R0)
        assert in_rolling == pytest.approx(in_toe, rel=1e-8, abs=1e-10)
