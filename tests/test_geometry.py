"""Kinematics of the leg: eq. (1), Table 1, toe stance, and their geometric meaning."""

import math

import numpy as np
import pytest

from cpod.models.geometry import (
    compressed_arc_length,
    leg_circle_centre,
    rolling_constraint_ratio,
    rolling_contact_offset,
    rolling_contact_x,
    rolling_half_arc,
    rolling_half_arc_angle,
    rolling_leg_angle,
    rolling_radius,
    rolling_virtual_leg_angle,
    rolling_virtual_leg_length,
    toe_circle_angle,
    toe_half_arc,
    toe_half_arc_angle,
    toe_position,
    toe_stance_leg_angle,
    toe_stance_radius,
    touchdown_height,
    virtual_leg_angle,
    virtual_leg_length,
)

from .conftest import L0, R0

# The solver's sin and cos of its root come from a Taylor update (error ~1e-27) and
# differ from libm's own rounding of sin and cos by an ulp or two.
ULPS_OF_ONE = 2 * np.spacing(1.0)


def eq1_residual(phi, x_h, y_h, x_ctd, l_td):
    return y_h * (math.sin(phi) - math.pi + phi) + (1 + math.cos(phi)) * (x_h - x_ctd + l_td)


def rolling_configurations(n=400, seed=3):
    """Hip positions consistent with rolling stance: pick phi and r, build the hip."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        # Beyond phi ~ 2.5 the hip is within a few mm of the ground, where an O(1) x
        # origin alone costs digits; the half-angle form near pi is tested on its own.
        phi = rng.uniform(-2.8, 2.5)
        r = rng.uniform(0.3, 1.0) * R0
        y = r * (1 + math.cos(phi))
        x_ctd = rng.uniform(-1, 1)
        l_td = rng.uniform(0.2, 1.0) * L0
        x_c = x_ctd + rng.uniform(-0.1, 0.1)
        x = x_c - r * math.sin(phi)
        # choose l_td so that the no-slip constraint holds for this configuration
        l_td = (math.pi - phi) * r - (x_c - x_ctd)
        yield phi, r, x, y, x_ctd, l_td


def test_eq1_residual_vanishes_at_the_solved_angle():
    for phi, _, x, y, x_ctd, l_td in rolling_configurations():
        solved = rolling_leg_angle(x, y, x_ctd, l_td)
        assert abs(eq1_residual(solved, x, y, x_ctd, l_td)) < 1e-14 * max(1.0, y)
        assert solved == pytest.approx(phi, abs=1e-12)


def test_eq1_root_is_unique_and_never_the_spurious_pi():
    # D/y = ratio(u) must be strictly increasing on (0, pi) for the root to be unique.
    u = np.linspace(1e-4, math.pi - 1e-4, 20001)
    ratio = np.array([rolling_constraint_ratio(v) for v in u])
    assert np.all(np.diff(ratio) > 0)
    # phi = pi solves eq. (1) for any D; the solver must not return it.
    assert abs(eq1_residual(math.pi, 0.3, 0.2, 0.0, 0.1)) < 1e-15
    phi = rolling_leg_angle(0.3, 0.2, 0.0, 0.1)
    assert phi < math.pi - 1e-3
    assert abs(eq1_residual(phi, 0.3, 0.2, 0.0, 0.1)) < 1e-15


def test_half_angle_solve_is_exact_near_phi_equal_pi():
    for u in (1e-7, 1e-5, 1e-3, 0.05):
        q = rolling_constraint_ratio(u)
        assert q == pytest.approx(2 * u / 3, rel=1e-2)
        assert rolling_half_arc_angle(q, 1.0, 0.0, 0.0) == pytest.approx(u, rel=1e-14)


def test_rolling_without_a_configuration_is_nan():
    assert math.isnan(rolling_half_arc_angle(-1.0, 0.3, 0.0, 0.1))


def test_rolling_contact_lies_on_the_leg_circle_at_its_lowest_point():
    for phi, r, x, y, x_ctd, l_td in rolling_configurations():
        u, sin_u, cos_u = rolling_half_arc(x, y, x_ctd, l_td)
        assert (sin_u, cos_u) == pytest.approx((math.sin(u), math.cos(u)), abs=ULPS_OF_ONE)
        assert rolling_radius(y, sin_u) == pytest.approx(r, rel=1e-12)
        l = compressed_arc_length(r, u)
        x_c = rolling_contact_x(l, l_td, x_ctd)
        cx, cy = leg_circle_centre(x, y, phi, r)
        assert math.hypot(x_c - cx, 0.0 - cy) == pytest.approx(r, rel=1e-12)
        assert x_c == pytest.approx(cx, abs=1e-12)  # directly below the centre
        # Table 1's rho_c and phi_c are the hip-to-contact vector's length and angle
        assert rolling_contact_offset(r, sin_u, cos_u) == pytest.approx(x_c - x, abs=1e-12)
        assert rolling_virtual_leg_length(y, sin_u) == pytest.approx(
            virtual_leg_length(x, y, x_c, 0.0), rel=1e-12
        )
        assert rolling_virtual_leg_angle(u) == pytest.approx(
            virtual_leg_angle(x, y, x_c, 0.0), abs=1e-12
        )
        # the arc from the hip (circle angle phi - pi) to the bottom (0) has length l
        assert l == pytest.approx(r * (math.pi - phi), rel=1e-12)


def test_toe_solve_is_unique_and_exact():
    s = np.linspace(1e-3, math.pi - 1e-3, 20001)
    assert np.all(np.diff(np.sin(s) / s) < 0)  # sin(s)/s falls: one root
    for a in np.linspace(0.02, 0.98, 97):
        root, sin_root, cos_root = toe_half_arc(a * L0, L0)
        assert math.sin(root) / root == pytest.approx(a, rel=1e-14)
        assert (sin_root, cos_root) == pytest.approx(
            (math.sin(root), math.cos(root)), abs=ULPS_OF_ONE
        )
        beta = root - math.pi / 2
        rho = a * L0
        # the paper's form: pi + 2 beta - 2 l0 cos(beta) / rho = 0
        assert abs(math.pi + 2 * beta - 2 * L0 * math.cos(beta) / rho) < 1e-12
    assert math.isnan(toe_half_arc_angle(1.1 * L0, L0))


def test_toe_stance_leg_ends_exactly_at_the_toe():
    rng = np.random.default_rng(5)
    for _ in range(300):
        x_t = rng.uniform(-1, 1)
        rho = rng.uniform(0.4, 1.999) * R0
        phi_c = rng.uniform(-1.2, 1.2)
        x, y = x_t - rho * math.sin(phi_c), rho * math.cos(phi_c)
        s = toe_half_arc_angle(virtual_leg_length(x, y, x_t, 0.0), L0)
        phi = toe_stance_leg_angle(virtual_leg_angle(x, y, x_t, 0.0), s)
        r = toe_stance_radius(L0, s)
        assert r == pytest.approx(rho / (2 * math.cos(s - math.pi / 2)), rel=1e-12)
        tx, ty = toe_position(x, y, phi, r, L0)
        assert tx == pytest.approx(x_t, abs=1e-12)
        assert ty == pytest.approx(0.0, abs=1e-12)
        # the toe's circle angle is phi_c + beta
        assert toe_circle_angle(phi, r, L0) == pytest.approx(
            virtual_leg_angle(x, y, x_t, 0.0) + s - math.pi / 2, abs=1e-12
        )


def test_uncompressed_leg_toe_and_touchdown_height():
    for phi in np.linspace(-1.4, 1.4, 29):
        tx, ty = toe_position(0.0, 1.0, phi, R0, L0)
        assert tx == pytest.approx(2 * R0 * math.sin(phi), abs=1e-15)
        assert ty == pytest.approx(1.0 - 2 * R0 * math.cos(phi), abs=1e-15)
        # the leg's lowest point touches y = 0 at the touchdown height
        arc = np.linspace(phi - math.pi, phi, 20001)
        y_td = touchdown_height(phi, R0)
        cx, cy = leg_circle_centre(0.0, y_td, phi, R0)
        assert np.min(cy - R0 * np.cos(arc)) == pytest.approx(0.0, abs=1e-9)


def test_kinematics_do_not_depend_on_the_x_origin():
    eps = np.finfo(float).eps
    for _, _, x, y, x_ctd, l_td in rolling_configurations(n=50):
        phi = rolling_leg_angle(x, y, x_ctd, l_td)
        u = (math.pi - phi) / 2
        slope = (rolling_constraint_ratio(u + 1e-7) - rolling_constraint_ratio(u - 1e-7)) / 2e-7
        for shift in (-7.3, 123.4):
            # Shifting the origin only rounds x - x_c,td differently, by <= 2 eps |x + a|;
            # eq. (1) turns that into d phi = 2 dD / (y ratio'(u)).
            bound = 2 * (2 * eps * (abs(x + shift) + abs(l_td))) / (y * slope)
            shifted = rolling_leg_angle(x + shift, y, x_ctd + shift, l_td)
            assert abs(shifted - phi) <= 4 * bound + 1e-15
