"""cpod.params.checked_float: the one number check, and every layer's wording of it."""

import math

import numpy as np
import pytest
import yaml

from cpod import Params, SlipParams
from cpod.config_file import Refused, checked_number
from cpod.gait.controllers import controller_from
from cpod.params import ANGLE, ParameterError, bound_of, checked_float
from cpod.sim.trajectory import check_dt
from cpod.sweep.config import ConfigError, parse_config


@pytest.mark.parametrize(
    "value, keywords, problem",
    [
        ("x", {}, "must be a number, got 'x'"),
        (True, {}, "must be a number, got True"),
        (None, {}, "must be a number, got None"),
        ("1_0", {}, "must be a number, got '1_0'"),  # Python's float() takes it: not cpod
        ("0x10", {}, "must be a number, got '0x10'"),
        (10**400, {}, "must be finite, got a number beyond 1.8e308"),
        (math.inf, {}, "must be finite, got inf"),
        ("-inf", {}, "must be finite, got -inf"),
        ("nan", {}, "must be finite, got nan"),
        ("1e400", {}, "must be finite, got '1e400'"),
        (0, {"above": 0.0}, "must be > 0, got 0"),
        (np.float64(-1.5), {"above": 0.0}, "must be > 0, got -1.5"),
        (-1, {"at_least": 0.0}, "must be >= 0, got -1"),
        (90, {"inside": ANGLE}, "must be within (-90, 90) degrees, got 90"),
        ("1.5", {"text": False}, "must be a number, got '1.5'"),
    ],
)
def test_one_check_one_wording(value, keywords, problem):
    with pytest.raises(ParameterError) as error:
        checked_float(value, "x0", **keywords)
    assert str(error.value) == f"x0 {problem}"


@pytest.mark.parametrize("value", [1, 1.5, " 2.5e-3 ", "1e-8", ".5", "-3.", np.float32(0.25)])
def test_numbers_and_numbers_written_out(value):
    assert checked_float(value) == float(value)


def test_every_layer_words_the_same_problem_alike():
    """A parameter, a config value, a controller setting, dt: one check, one wording."""
    with pytest.raises(ParameterError, match=r"^EI must be finite, got a number beyond 1.8e308$"):
        Params(EI=10**400)  # (was an OverflowError)
    with pytest.raises(Refused, match=r"^solver\.rtol: must be finite, got a number beyond"):
        checked_number("solver.rtol", 10**400, positive=True)
    with pytest.raises(ParameterError, match=r"^controller setting gain: must be a number"):
        controller_from("raibert:angle0=20,gain=1_0,target_speed=1")
    with pytest.raises(ParameterError, match=r"^controller setting gain: must be finite, got inf"):
        controller_from("raibert:angle0=20,gain=inf,target_speed=1")
    with pytest.raises(ParameterError, match=r"^dt must be > 0, got 0\.0$"):
        check_dt(0.0)
    with pytest.raises(ParameterError, match=r"^angle0 must be within \(-90, 90\) degrees"):
        controller_from("raibert:angle0=90,gain=1,target_speed=1")
    assert controller_from("raibert:angle0=2e1,gain=1,target_speed=.5").angle0 == 20.0


def test_a_parameters_bound_is_the_same_in_a_record_and_in_a_config():
    config = "grid: {height: [0.4], speed: [0], angle: [5]}\n"
    for name, value in (("damping", -0.5), ("stiffness", 0.0), ("hip_torque", math.inf)):
        problem = (
            "must be finite, got inf"
            if "at_least" not in bound_of(name) and "above" not in bound_of(name)
            else f"must be {'>=' if 'at_least' in bound_of(name) else '>'} 0, got {value!r}"
        )
        with pytest.raises(ParameterError) as record:
            SlipParams(**{name: value})
        assert str(record.value) == f"{name} {problem}"
        data = yaml.safe_load(f"model: {{kind: slip}}\nparams: {{{name}: {value}}}\n" + config)
        with pytest.raises(ConfigError) as read:
            parse_config(data, "a.yaml")
        assert str(read.value) == f"a.yaml: params.{name}: {problem}"
