"""The findings of docs/gaits.md, on the one-sided contact with friction: each gait's
ledger (what powers it), its friction, and its control, confirmed by runs."""

import dataclasses
import math

import pytest

from cpod import Params, SlipParams, simulate_stride
from cpod.gait import find_periodic_gait
from cpod.gait.controllers import EnergyRegulator, RaibertEnergy, RaibertSpeed
from cpod.gait.feedback import design_feedback, observed_decay_rate

FORWARD = (30.0, Params(damping=1.0, hip_torque=0.02), (0.404, 0.628), {"toe_to_rolling": True})
TOE = (-30.0, Params(damping=0.3, hip_torque=-0.0671), (0.335, -1.278), {})


def gait_of(case):
    angle, params, guess, opts = case
    gait = find_periodic_gait(angle, params, guess=guess, **opts)
    assert gait.found
    return gait


@pytest.fixture(scope="module")
def forward():
    return gait_of(FORWARD)


@pytest.fixture(scope="module")
def toe():
    return gait_of(TOE)


def stride_of(gait, case, params=None):
    return simulate_stride(gait.height, gait.speed, gait.angle, params or case[1], **case[3])


def test_the_forward_gait_runs_on_the_rolling_models_error(forward):
    assert forward.phases == "rolling" and max(map(abs, forward.eigenvalues)) > 1.6
    r = stride_of(forward, FORWARD)
    assert r.W_torque == pytest.approx(0.0084, abs=1e-4)
    assert r.W_damping == pytest.approx(0.1144, abs=1e-4)
    assert r.E_spring == pytest.approx(0.1284, abs=1e-4) and r.E_spring > 10 * r.W_torque
    assert r.W_torque - r.W_damping - r.W_release + r.E_model == pytest.approx(0, abs=1e-9)


def test_the_toe_gait_balances_physically_but_only_without_re_entry(toe):
    r = stride_of(toe, TOE)
    assert r.phases == "toe" and abs(r.E_model) < 1e-9 * r.E0
    assert r.W_torque == pytest.approx(r.W_damping + r.W_release, abs=1e-9 * r.E0)
    rolled = simulate_stride(toe.height, toe.speed, toe.angle, TOE[1], toe_to_rolling=True)
    assert rolled.phases == "toe>rolling"


def test_the_lossless_toe_gaits_dip_below_the_ground():
    gait = find_periodic_gait(-20.0, Params(), energy=6.0)
    assert gait.found and gait.phases == "toe" and gait.speed < 0
    assert 5.0 < gait.eigenvalues[0].real < 11.0
    assert simulate_stride(gait.height, gait.speed, -20.0, toe_to_rolling=True).phases != "toe"


@pytest.mark.parametrize("mu", [1.0, 0.6, 0.3])
def test_the_forward_gait_survives_friction(forward, mu):
    params = dataclasses.replace(FORWARD[1], friction=mu)
    gait = find_periodic_gait(30.0, params, guess=(forward.height, forward.speed), **FORWARD[3])
    assert gait.found and abs(gait.height - forward.height) < 1e-5
    r = stride_of(gait, FORWARD, params)
    assert r.max_friction_ratio == mu and 0 < r.torque_limited_time < 1e-3


def test_the_toe_gait_slips_at_a_friction_of_0_3(toe):
    r = stride_of(toe, TOE, dataclasses.replace(TOE[1], friction=0.3))
    assert r.status == "slip" and r.phases == "toe"


def closed_loop_radius(gait, case, controller):
    angle, params, _, opts = case
    loop = find_periodic_gait(angle, params, guess=(gait.height, gait.speed),
                              controller=controller, **opts)  # fmt: skip
    return max(map(abs, loop.eigenvalues)) if loop.found else math.nan


def test_raibert_alone_leaves_the_forward_gait_marginal_and_the_regulator_fails(forward):
    speed_only = RaibertSpeed(30.0, 40.0, forward.speed)
    raibert = closed_loop_radius(forward, FORWARD, speed_only)
    assert 0.99 < raibert < 1.0
    rate, lasted = observed_decay_rate(forward, FORWARD[1], speed_only, **FORWARD[3])
    assert lasted == 50 and rate == pytest.approx(raibert, abs=1e-3)
    energy = closed_loop_radius(forward, FORWARD, EnergyRegulator(0.02, 2.0, forward.energy))
    assert energy > 1.3
    both = RaibertEnergy(30.0, 40.0, forward.speed, 0.02, 2.0, forward.energy)
    radius = closed_loop_radius(forward, FORWARD, both)
    assert radius == pytest.approx(0.333, abs=0.01)
    rate, lasted = observed_decay_rate(forward, FORWARD[1], both, **FORWARD[3])
    assert lasted == 50 and rate == pytest.approx(radius, rel=0.05)


def test_raibert_stabilises_the_toe_gait(toe):
    """Its closed loop's eigenvalue comes with a large difference error (the torque
    is cut at the end of each stance: the map is not smooth there); the run's rate
    lies within it."""
    raibert = RaibertSpeed(-30.0, 30.0, toe.speed)
    loop = find_periodic_gait(-30.0, TOE[1], guess=(toe.height, toe.speed), controller=raibert)
    radius = max(map(abs, loop.eigenvalues))
    assert radius == pytest.approx(0.50, abs=0.01) and loop.eigenvalue_error < 0.05
    rate, lasted = observed_decay_rate(toe, TOE[1], raibert, **TOE[3])
    assert lasted == 50 and abs(rate - radius) <= loop.eigenvalue_error


@pytest.mark.parametrize("case_name, stated", [("forward", 0.848), ("toe", 0.730)])
def test_lqr_radii_are_what_runs_show(case_name, stated, forward, toe):
    gait, case = (forward, FORWARD) if case_name == "forward" else (toe, TOE)
    design = design_feedback(gait, case[1], **case[3])
    assert max(abs(design.closed_loop)) == pytest.approx(stated, abs=1e-3)
    rate, lasted = observed_decay_rate(gait, case[1], design.controller, **case[3])
    assert lasted == 50 and rate == pytest.approx(stated, rel=0.02)


def test_the_equivalent_slip_is_unstable_on_its_energy_levels():
    for energy, angle in ((6.0, 10.0), (7.0, 30.0)):
        gait = find_periodic_gait(angle, SlipParams(), energy=energy)
        assert gait.found and gait.speed > 0 and gait.eigenvalues[0].real > 3.5


def test_seyfarths_self_stable_gait_decays_at_its_eigenvalue():
    """docs/gaits.md's one stable gait without control: Seyfarth et al.'s runner at an
    angle of attack of 68 deg (eigenvalue -0.161)."""
    runner = SlipParams(mass=80.0, leg_length=1.0, stiffness=20e3)
    energy = 80.0 * (0.5 * 5.0**2 + 9.81 * 1.0)
    gait = find_periodic_gait(22.0, runner, energy=energy, guess=0.94)
    assert gait.found and gait.stable
    assert gait.eigenvalues[0].real == pytest.approx(-0.161, abs=0.002)
    rate, lasted = observed_decay_rate(gait, runner)
    assert lasted == 50 and rate == pytest.approx(abs(gait.eigenvalues[0]), rel=0.02)


@pytest.mark.parametrize("case_name", ["forward", "toe"])
def test_both_gaits_take_the_placed_radius_of_0_3(case_name, forward, toe):
    gait, case = (forward, FORWARD) if case_name == "forward" else (toe, TOE)
    design = design_feedback(gait, case[1], method="place", poles=(0.3, 0.3001), **case[3])
    rate, lasted = observed_decay_rate(gait, case[1], design.controller, **case[3])
    assert lasted == 50 and rate == pytest.approx(0.3, rel=0.02)
    alone = design_feedback(gait, case[1], method="place", poles=(0.3, 0.3001),
                            inputs=("angle",), **case[3])  # fmt: skip
    rate, lasted = observed_decay_rate(gait, case[1], alone.controller, **case[3])
    # (two nearly equal poles: the transient k 0.3^k slows the measured rate)
    assert lasted == 50 and 0.3 <= rate <= 0.35


@pytest.mark.parametrize("case_name", ["forward", "toe"])
def test_left_alone_no_run_near_either_gait_lasts_24_strides(case_name, forward, toe):
    from cpod.gait import simulate_run

    gait, case = (forward, FORWARD) if case_name == "forward" else (toe, TOE)
    for dh in (-0.01, 0.0, 0.01):
        for dv in (-0.1, 0.0, 0.1) if dh else (-0.1, 0.1):  # (not the gait itself)
            run = simulate_run(gait.height + dh, gait.speed + dv, gait.angle, 24, case[1],
                               **case[3])  # fmt: skip
            assert run.n_ok < 24
