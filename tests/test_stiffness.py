"""Eq. (2) and eq. (3): Castigliano stiffness and rest length."""

import math

import numpy as np
import pytest

from cpod.models.stiffness import (
    castigliano_denominator,
    castigliano_stiffness,
    leg_force,
    rest_leg_length,
)

from .conftest import L0, R0


def closed_form(theta):
    return -3 * math.sin(theta) + (math.cos(theta) + 2) * theta


def test_series_matches_closed_form_where_both_are_accurate():
    # The closed form's relative error is about 180 eps / theta^4: below 1e-12 for
    # theta >= 0.4.  The series is used below theta = 1.
    for theta in np.linspace(0.4, 0.999, 60):
        assert castigliano_denominator(theta) == pytest.approx(closed_form(theta), rel=2e-12)


def test_denominator_small_angle_limit_and_continuity():
    for theta in (1e-6, 1e-4, 1e-2):
        d = castigliano_denominator(theta)
        assert d == pytest.approx(theta**5 / 60 - theta**7 / 1260, rel=1e-12)
    below = castigliano_denominator(np.nextafter(1.0, 0.0))
    assert below == pytest.approx(closed_form(1.0), rel=1e-14)


def test_denominator_is_positive_on_the_stance_range():
    for theta in np.linspace(1e-3, 2 * math.pi - 1e-3, 1000):
        assert castigliano_denominator(theta) > 0


def test_stiffness_formula():
    r, l, EI = 0.15, 0.5, 2.7859
    expected = 2 * EI / r**3 / closed_form(l / r)
    assert castigliano_stiffness(r, l, EI) == pytest.approx(expected, rel=1e-13)


def test_rest_length_is_the_uncompressed_chord():
    assert rest_leg_length(L0, R0) == pytest.approx(2 * R0, rel=1e-15)
    for l in np.linspace(0.01, L0, 20):
        # chord of an arc of length l on the circle of radius r0
        angle = l / R0
        assert rest_leg_length(l, R0) == pytest.approx(2 * R0 * math.sin(angle / 2), rel=1e-15)


def test_force_vanishes_for_the_uncompressed_leg():
    k = castigliano_stiffness(R0, L0, 2.7859)
    assert leg_force(k, rest_leg_length(L0, R0), 2 * R0) == pytest.approx(0.0, abs=1e-12)
    assert leg_force(k, rest_leg_length(L0, R0), 1.9 * R0) == pytest.approx(k * 0.1 * R0)
