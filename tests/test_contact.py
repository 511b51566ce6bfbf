"""One-sided contact with friction (docs/model.md, *Contact*): the ground only pushes,
within its friction cone; the hip torque is cut to what the ground holds; the leg
lifts off where its force falls to 0 and the energy it still holds is booked."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from cpod import ParameterError, Params, SlipParams, simulate_stride
from cpod.models.c_leg import (
    toe_stance_load,
    toe_stance_spring_energy,
    toe_stance_spring_force,
)
from cpod.models.point_mass import friction_cone_bounds, slip_margin

R0 = 0.19


def reaction_from_motion(result, params, dt):
    """The ground's force on the body, m (a + g e_y), from central differences of the
    stance samples' velocities (equally spaced triples only): independent of how the
    kernel computes the reaction."""
    stance = result.trajectory[result.trajectory.phase != "flight"]
    t, vx, vy = (stance[c].to_numpy() for c in ("t", "vx", "vy"))
    rows = []
    for i in range(1, len(t) - 1):
        if abs(t[i] - t[i - 1] - dt) < 1e-12 and abs(t[i + 1] - t[i] - dt) < 1e-12:
            ax = (vx[i + 1] - vx[i - 1]) / (2 * dt)
            ay = (vy[i + 1] - vy[i - 1]) / (2 * dt)
            rows.append((params.mass * ax, params.mass * (ay + params.g)))
    return np.array(rows)


def sampled_strides(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        mu = float(rng.choice([math.inf, 1.0, 0.6, 0.3]))
        c, tau = rng.uniform(0.0, 2.0), rng.uniform(-0.3, 0.3)
        height, speed = rng.uniform(0.34, 0.42), rng.uniform(-1.5, 1.5)
        yield (height, speed, rng.uniform(-40.0, 45.0)), Params(damping=c, hip_torque=tau,
                                                                friction=mu)  # fmt: skip
        yield (
            (height + 0.05, speed, rng.uniform(-30.0, 30.0)),
            SlipParams(damping=c, hip_torque=tau, friction=mu),
        )


def test_no_stride_pulls_on_the_ground_or_needs_more_friction_than_it_has():
    statuses = set()
    for args, params in sampled_strides(150, 7):
        r = simulate_stride(*args, params)
        statuses.add(r.status)
        if r.status in ("ok", "no_apex", "slip") and r.phases:
            assert r.min_normal_force >= 0.0, (args, params)
            if params.friction < math.inf:
                assert r.max_friction_ratio <= params.friction * (1 + 1e-12), (args, params)
    assert {"ok", "slip"} <= statuses


@pytest.mark.parametrize(
    "params, args",
    [
        (Params(damping=1.0, hip_torque=0.1, friction=0.6), (0.37, 0.5, 25.0)),
        (Params(damping=1.0, hip_torque=-0.2), (0.37, 0.5, 25.0)),
        (SlipParams(damping=1.0, hip_torque=0.05, friction=0.5), (0.42, 0.8, 15.0)),
    ],
)
def test_the_bodys_own_acceleration_shows_a_reaction_inside_the_cone(params, args):
    dt = 1e-4
    r = simulate_stride(*args, params, trajectory=True, dt=dt)
    assert r.torque_limited_time > 0.0 or params.friction == math.inf
    reaction = reaction_from_motion(r, params, dt)
    weight = params.mass * params.g
    assert len(reaction) > 1000
    assert reaction[:, 1].min() >= -1e-6 * weight
    if params.friction < math.inf:
        excess = np.abs(reaction[:, 0]) - params.friction * reaction[:, 1]
        assert excess.max() <= 1e-6 * weight


def test_the_torque_is_cut_to_the_cone_never_raised_nor_reversed():
    # leg 30 deg from the vertical, beyond the friction angle of mu = 0.5 (26.6 deg)
    ux, uy = math.sin(math.radians(-30.0)), math.cos(math.radians(-30.0))
    force, mu = 10.0, 0.5
    lo, hi = friction_cone_bounds(force, ux, uy, 4.0, mu)  # a torque that helps
    assert 0.0 < lo <= hi <= 4.0
    for tangential in (lo, hi):  # the cone's edges
        rx, ry = force * ux + tangential * uy, force * uy - tangential * ux
        assert abs(rx) <= mu * ry * (1 + 1e-12)
    lo, hi = friction_cone_bounds(force, ux, uy, -4.0, mu)  # one that makes it worse
    assert lo > hi  # no torque between -4 and 0 holds: slip
    lo, hi = friction_cone_bounds(force, ux, uy, -4.0, math.inf)  # only R_y >= 0
    assert (lo, hi) == (-4.0, 0.0)


def test_the_slip_guard_stays_defined_as_the_force_falls_to_zero():
    ux, uy = math.sin(0.2), math.cos(0.2)
    values = [slip_margin(f, ux, uy, 0.5, 0.3) for f in (1e-3, 1e-9, 1e-15, 0.0)]
    assert all(math.isfinite(v) for v in values)
    assert values[-1] == pytest.approx(values[-2], abs=1e-12)
    # without torque: the friction angle less the leg's
    assert slip_margin(0.0, ux, uy, 0.0, 0.3) == pytest.approx(math.atan(0.3) - 0.2, abs=1e-15)
    assert slip_margin(5.0, ux, uy, 0.0, math.inf) == pytest.approx(math.pi / 2 - 0.2)


def test_a_landing_beyond_the_friction_angle_slips_at_once():
    # toe stance at -20 deg: the hip-toe line is 20 deg from the vertical
    r = simulate_stride(0.37, -0.6, -20.0, Params(friction=0.3))  # atan 0.3: 16.7 deg
    assert r.status == "slip" and r.phases == "" and math.isnan(r.t_stance)
    r = simulate_stride(0.37, -0.6, -20.0, Params(friction=0.4))  # 21.8 deg: it lands
    assert r.phases == "toe" and r.max_friction_ratio <= 0.4


def test_a_landing_whose_full_torque_would_pull_is_not_a_scuff():
    """45 deg, c 0.1, tau -0.3: the full torque would make R_y < 0 at once; the
    traction limit cuts it instead."""
    r = simulate_stride(0.36, 0.7, 45.0, Params(damping=0.1, hip_torque=-0.3))
    assert r.status == "ok" and r.min_normal_force >= 0.0 and r.torque_limited_time > 0.0


def test_a_damped_toe_stance_lifts_off_where_its_force_is_zero():
    p = Params(damping=0.5)
    r = simulate_stride(0.3326779, -1.7279543, -38.29348, p)
    assert r.status == "ok" and r.phases == "toe"
    toe = r.touchdown.x + 2 * R0 * math.sin(math.radians(-38.29348))
    lo = r.liftoff
    force = toe_stance_load(lo.x, lo.y, lo.vx, lo.vy, toe, p.r0, p.EI, p.damping)[0]
    assert abs(force) < 1e-9
    rho = math.hypot(toe - lo.x, lo.y)
    assert rho < 2 * R0 - 1e-4  # short of rest length
    assert r.W_release == pytest.approx(toe_stance_spring_energy(rho, p.r0, p.EI), rel=1e-12)


@pytest.mark.parametrize("rho_over_r0", [1.999, 1.9, 1.6, 1.2])
def test_the_toe_stance_spring_energy_is_the_integral_of_its_force(rho_over_r0):
    p = Params()
    rho = rho_over_r0 * p.r0
    exact, _ = quad(toe_stance_spring_force, rho, 2 * p.r0, args=(p.r0, p.EI), epsabs=0,
                    epsrel=1e-13)  # fmt: skip
    assert toe_stance_spring_energy(rho, p.r0, p.EI) == pytest.approx(exact, rel=1e-12)


def test_the_rolling_ledgers_parts_add_up_to_its_error():
    checked = 0
    for args, params in sampled_strides(60, 3):
        r = simulate_stride(*args, params)
        if r.status != "ok" or not isinstance(params, Params) or "rolling" not in r.phases:
            continue
        checked += 1
        assert r.E_spring + r.E_damper == pytest.approx(r.E_model, abs=1e-9 * r.E0)
        ledger = r.W_torque - r.W_damping - r.W_release + r.E_model
        assert ledger == pytest.approx(r.E1 - r.E0, abs=1e-12 * r.E0)
    assert checked > 10


def test_without_damping_and_torque_the_spring_is_the_whole_error():
    r = simulate_stride(0.36, 0.7, 35.0, Params(friction=2.0))
    same = simulate_stride(0.36, 0.7, 35.0)
    assert r.status == same.status == "ok" and r.E1 == same.E1  # the cone is never reached
    assert r.E_spring == r.E_model and r.E_damper == 0.0 and r.W_release == 0.0


@pytest.mark.parametrize("value", [-0.1, math.nan, "x", True, -math.inf])
def test_a_bad_friction_is_a_parameter_error(value):
    for cls in (Params, SlipParams):
        with pytest.raises(ParameterError, match="friction must be"):
            cls(friction=value)


def test_friction_may_be_unbounded_or_written_out():
    assert Params(friction="inf").friction == math.inf
    assert SlipParams(friction=0).friction == 0.0


@pytest.mark.parametrize(
    "params, args",
    [
        (Params(damping=1.0, hip_torque=0.1, friction=0.6), (0.37, 0.5, 25.0)),
        (Params(damping=0.5, hip_torque=-0.2), (0.36, 0.7, 45.0)),
        (SlipParams(damping=1.0, hip_torque=0.05, friction=0.5), (0.42, 0.8, 15.0)),
    ],
)
def test_the_scipy_path_agrees_on_the_cut_torque_and_the_slip(params, args):
    fast = simulate_stride(*args, params)
    slow = simulate_stride(*args, params, integrator="scipy")
    assert (fast.status, fast.phases) == (slow.status, slow.phases)
    for name in ("W_damping", "W_torque", "W_release", "min_normal_force"):
        want = pytest.approx(getattr(slow, name), rel=1e-7, abs=1e-9, nan_ok=True)
        assert getattr(fast, name) == want
    # an indicator's integral: exact to the step in which the limit starts or ends
    assert fast.torque_limited_time == pytest.approx(slow.torque_limited_time, abs=2e-4)


def test_a_sweep_may_take_friction_as_an_axis_with_no_limit_among_its_values():
    from cpod.sweep.config import ConfigError, parse_config
    from cpod.sweep.initial_conditions import expand_inputs, input_columns

    grid = {"height": [0.37], "speed": [0.5], "angle": [20.0], "friction": [0.2, math.inf]}
    config = parse_config({"name": "f", "grid": grid}, "f.yaml")
    column = input_columns("cpod").index("friction")
    assert expand_inputs(config)[:, column].tolist() == [0.2, math.inf]
    grid["friction"] = [-0.1]
    with pytest.raises(ConfigError, match="grid.friction: friction must be >= 0"):
        parse_config({"name": "f", "grid": grid}, "f.yaml")


@pytest.mark.parametrize("vy, lost", [(3.0, True), (-3.0, False)])
def test_a_damped_force_that_starts_a_phase_at_or_below_zero_lifts_off_there(vy, lost):
    """After a switch the kernel asks the new phase's liftoff guard: the damped leg's
    F = k delta + c delta' starts below 0 where the hip leaves the toe fast enough
    (delta' < -k delta / c), and the stance ends there (hybrid.lost_contact)."""
    import numpy as np

    from cpod.models import cpod as model
    from cpod.models.protocol import GuardAction
    from cpod.sim.hybrid import Contact, lost_contact
    from cpod.sim.options import StrideOptions

    p = Params(damping=2.0)
    opts = StrideOptions(toe_to_rolling=True).as_record()
    y = 2 * p.r0 - 1e-4  # a toe stance with the toe below the hip, delta = 1e-4 m
    s = np.array([0.0, y, 0.0, vy, 0.0, 0.0, 0.0, 0.0, 0.0])
    at = Contact(model.TOE, 0.0, 0.0, 1, 1 << model.GUARD_SWITCH)
    force = toe_stance_load(0.0, y, 0.0, vy, 0.0, p.r0, p.EI, p.damping)[0]
    assert (force <= 0.0) == lost
    assert lost_contact(model.KERNEL, at, s, p.record(), opts, GuardAction.LIFTOFF) == lost


def test_a_vertical_hop_on_ice_needs_no_friction():
    """SLIP's vertical hop: its reaction is vertical, on the edge of a cone of mu = 0.
    (The C-Pod's is not: its contact rolls as the leg compresses.)"""
    params = SlipParams(friction=0.0)
    r = simulate_stride(0.42, 0.0, 0.0, params)
    assert r.status == "ok" and r.max_friction_ratio == 0.0
    assert simulate_stride(0.42, 0.0, 5.0, params).status == "slip"
    assert simulate_stride(0.45, 0.0, 0.0, Params(friction=1e-9)).status == "slip"
