"""Linear stride-to-stride feedback from the apex map (cpod.gait.feedback): the
closed loop a design states is the one a run shows."""

import numpy as np
import pytest

from cpod import ParameterError, Params, SlipParams
from cpod.gait import find_periodic_gait, simulate_run
from cpod.gait.controllers import LinearFeedback, RaibertEnergy, controller_from
from cpod.gait.feedback import design_feedback, observed_decay_rate

DAMPED = Params(damping=1.0, hip_torque=0.02)  # docs/gaits.md's gait: unstable alone
OPTS = {"toe_to_rolling": True}


@pytest.fixture(scope="module")
def gait():
    found = find_periodic_gait(30.0, DAMPED, guess=(0.404, 0.628), **OPTS)
    assert found.found and not found.stable
    return found


def test_the_gait_alone_leaves_at_its_own_rate(gait):
    rate, lasted = observed_decay_rate(gait, DAMPED, **OPTS)
    assert rate == np.inf and lasted < 50  # |lambda| 1.70: it falls


def test_lqr_stabilises_it_at_the_rate_it_states(gait):
    design = design_feedback(gait, DAMPED, **OPTS)
    stated = max(abs(design.closed_loop))
    assert stated < 1.0 and max(abs(design.open_loop)) > 1.0
    rate, lasted = observed_decay_rate(gait, DAMPED, design.controller, **OPTS)
    assert lasted == 50 and rate == pytest.approx(stated, rel=0.02)


@pytest.mark.parametrize("inputs", [("angle", "hip_torque"), ("angle",), ("hip_torque",)])
def test_poles_placed_are_the_poles_a_run_shows(gait, inputs):
    design = design_feedback(gait, DAMPED, method="place", poles=(0.3, 0.5), inputs=inputs,
                             **OPTS)  # fmt: skip
    assert sorted(abs(design.closed_loop)) == pytest.approx([0.3, 0.5], abs=1e-6)
    rate, lasted = observed_decay_rate(gait, DAMPED, design.controller, **OPTS)
    assert lasted == 50 and rate == pytest.approx(0.5, rel=0.02)


def test_a_designed_controller_is_a_cli_spec_and_runs_compiled(gait):
    controller = design_feedback(gait, DAMPED, **OPTS).controller
    assert controller_from(controller.spec()) == controller
    run = simulate_run(gait.height + 1e-3, gait.speed, gait.angle, 30, DAMPED, controller, **OPTS)
    assert run.n_ok == 30
    assert run.final_height == pytest.approx(gait.height, abs=1e-5)


def test_raibert_with_an_energy_regulator_sets_both_inputs():
    controller = RaibertEnergy(20.0, 5.0, 0.8, 0.01, 0.05, 6.0)
    run = simulate_run(0.37, 0.5, 0.0, 3, SlipParams(damping=0.5), controller)
    rows = run.strides
    assert rows.angle.tolist() == pytest.approx([20.0 + 5.0 * (v - 0.8) for v in rows.speed])
    assert rows.hip_torque.tolist() == pytest.approx([0.01 + 0.05 * (6.0 - e) for e in rows.E0])


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"method": "magic"}, "method must be lqr or place"),
        ({"method": "place"}, "needs poles"),
        ({"inputs": ("leg",)}, "inputs must be some of"),
    ],
)
def test_bad_designs_are_parameter_errors(gait, kwargs, words):
    with pytest.raises(ParameterError, match=words):
        design_feedback(gait, DAMPED, **kwargs, **OPTS)


def test_a_linear_feedbacks_settings_are_checked():
    with pytest.raises(ParameterError, match="max_angle"):
        LinearFeedback(0.4, 0.6, 30.0, 0.0, 1.0, 1.0, max_angle=95.0)
    with pytest.raises(ParameterError, match="height0"):
        LinearFeedback(-0.4, 0.6, 30.0, 0.0, 1.0, 1.0)
