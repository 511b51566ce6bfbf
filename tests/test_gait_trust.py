"""Gaits you can trust (issue 20): a gait found repeats its whole apex state, speed
sign included; energy levels only where strides keep their energy; a family keeps
what it found; typed inputs."""

import math

import numpy as np
import pytest

from cpod import ParameterError, Params, SlipParams
from cpod.gait import find_periodic_gait
from cpod.gait.families import FamilySpec, follow_family
from cpod.gait.periodic import RESIDUAL_TOL, apex_map

SEYFARTH = SlipParams(mass=80.0, leg_length=1.0, stiffness=20e3)


def assert_repeats(gait, params, **opts):
    step = apex_map(gait.height, gait.speed, gait.angle, params, **opts)
    assert step.status == "ok"
    assert abs(step.height - gait.height) <= RESIDUAL_TOL
    assert abs(step.speed - gait.speed) <= RESIDUAL_TOL  # with its sign
    assert gait.residual <= RESIDUAL_TOL


@pytest.mark.parametrize(
    "params, angle, energy",
    [
        (SlipParams(), 30.0, 6.0),  # bounces back: next speed -1.0127 from +1.0127
        (SlipParams(), 20.0, 6.5),
        (SlipParams(), -20.0, 6.0),  # a backward gait, from no guess at all
        (SlipParams(), 25.0, 7.0),
        (Params(), -25.0, 6.0),  # the C-Pod's toe stance
        (Params(), -20.0, 5.6),
    ],
)
def test_a_gait_found_on_an_energy_level_repeats_its_whole_apex(params, angle, energy):
    for guess in (None, 0.36):
        gait = find_periodic_gait(angle, params, energy=energy, guess=guess)
        if gait.found:
            assert_repeats(gait, params)
            assert (gait.speed > 0) == (angle > 0)  # these run towards their foot
        else:
            assert "does not repeat" in gait.message or "no sign change" in gait.message


def test_both_directions_are_searched_unless_the_guess_gives_one():
    backward = find_periodic_gait(-20.0, SlipParams(), energy=6.0, guess=0.37)
    assert backward.found and backward.speed < 0
    assert_repeats(backward, SlipParams())
    forward_only = find_periodic_gait(-20.0, SlipParams(), energy=6.0, guess=(0.37, 1.0))
    assert not forward_only.found and "forward" in forward_only.message


def test_a_full_map_gait_repeats_forward_and_backward():
    params = SlipParams(mass=80.0, leg_length=1.0, stiffness=20e3, damping=20.0, hip_torque=10.0)
    gait = find_periodic_gait(22.0, params, guess=(0.9379, 5.2177))
    assert gait.found
    assert_repeats(gait, params)
    mirrored = find_periodic_gait(-22.0, params.__class__(**{**params.as_dict(),
                                  "hip_torque": -10.0}), guess=(0.9379, -5.2177))  # fmt: skip
    assert mirrored.found and mirrored.speed == pytest.approx(-gait.speed, rel=1e-6)


def test_no_point_of_an_energy_level_family_bounces_back():
    spec = FamilySpec("energy", 6.0, 7.0, 0.1, 30.0, None, None, (0.36,))
    try:
        points = follow_family(spec, SlipParams())
    except ParameterError as error:  # (no gait there at all: nothing wrongly found)
        assert "no periodic gait" in str(error)
        return
    for point in points:
        step = apex_map(point["height"], point["speed"], 30.0, SlipParams())
        assert step.speed * point["speed"] > 0
        assert point["residual"] <= RESIDUAL_TOL


@pytest.mark.parametrize("params", [Params(damping=1.0, hip_torque=0.02), SlipParams(damping=1)])
def test_energy_levels_are_refused_where_strides_change_their_energy(params):
    with pytest.raises(ParameterError, match="levels need a leg without damping or hip torque"):
        find_periodic_gait(30.0, params, energy=6.0)
    spec = FamilySpec("angle", 30.0, 35.0, 1.0, 30.0, None, 1.0, (0.36,))
    with pytest.raises(ParameterError, match="speed levels need"):
        follow_family(spec, params)


def test_a_trial_point_beyond_every_strides_range_is_no_gait_not_an_error():
    """The continuation's predictor may step past 90 deg or below a height of 0: such a
    point is no gait of the family (NaN), so the family keeps what it found and ends
    there with its reason, where it used to abort and write nothing."""
    from cpod.gait.families import _residual_function

    spec = FamilySpec("angle", 30.0, 89.99, 5.0, 30.0, None, None, (0.4046, 0.6264))
    G, n = _residual_function(spec, Params(damping=1.0, hip_torque=0.02), {})
    assert n == 2 and np.all(np.isfinite(G(np.array([0.4046, 0.6264]), 30.0)))
    assert np.all(np.isnan(G(np.array([0.4046, 0.6264]), 95.0)))  # past 90 deg
    assert np.all(np.isnan(G(np.array([-0.1, 0.6264]), 30.0)))  # below the ground


@pytest.mark.parametrize("value", [0, False, [], "", {}, 1.5])
def test_a_run_controller_that_is_no_controller_is_refused(value):
    from cpod.sweep.config import ConfigError, parse_config

    data = {
        "name": "r",
        "grid": {"height": [0.37], "speed": [0.5], "angle": [20.0]},
        "run": {"strides": 3, "controller": value},
    }
    with pytest.raises(ConfigError, match="run.controller: must be a controller's kind"):
        parse_config(data, "r.yaml")


def test_a_run_controller_left_out_or_null_is_fixed():
    from cpod.sweep.config import parse_config

    for run in ({"strides": 3}, {"strides": 3, "controller": None}):
        data = {"name": "r", "grid": {"height": [0.37], "speed": [0.5], "angle": [20.0]},
                "run": run}  # fmt: skip
        assert parse_config(data, "r.yaml").resolved["run"]["controller"]["kind"] == "fixed"


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"params": "params"}, "params must be"),
        ({"controller": 5}, "controller must be callable"),
    ],
)
def test_a_gait_searchs_bad_arguments_are_parameter_errors(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        find_periodic_gait(30.0, energy=6.0, **kwargs)
    spec = FamilySpec("angle", 30.0, 35.0, 1.0, 30.0, 6.0, None, (0.36,))
    if "params" in kwargs:
        with pytest.raises(ParameterError, match=words):
            follow_family(spec, kwargs["params"])


def test_math_is_the_same_whatever_blas_kernel():
    """small_linalg against numpy on small systems: the same answers, to rounding."""
    import numpy as np

    from cpod.gait import small_linalg

    rng = np.random.default_rng(0)
    for n in (1, 2, 3):
        a, b = rng.normal(size=(n, n)), rng.normal(size=n)
        assert small_linalg.solve(a, b) == pytest.approx(np.linalg.solve(a, b), rel=1e-10)
    for n in (1, 2):
        m = rng.normal(size=(n, n))
        assert sorted(small_linalg.eigenvalues(m), key=abs) == pytest.approx(
            sorted(np.linalg.eigvals(m), key=abs), rel=1e-12
        )
        jac = rng.normal(size=(n, n + 1))
        v = small_linalg.null_vector(jac)
        assert np.abs(jac @ v).max() < 1e-12 and math.isclose(np.linalg.norm(v), 1.0)
