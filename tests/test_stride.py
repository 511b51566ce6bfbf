"""Whole strides: outcomes, energy, invariances, the two integrators, trajectories."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from cpod import ParameterError, Params, simulate_stride
from cpod.models import cpod as cpod_model
from cpod.models.c_leg import toe_stance_force
from cpod.sim import codes
from cpod.sim.batch import stride_rows
from cpod.sim.integrate import Samples
from cpod.sim.kernel import run_stride
from cpod.sim.options import StrideOptions
from cpod.sim.trajectory import MAX_TRAJECTORY_SAMPLES, TrajectoryTooLong

from .conftest import R0, table2_domain_sample

P = np.array(Params().record())
NO_SAMPLES = Samples(np.empty((0, codes.N_TRAJ)), 0.0)


def opts(toe_to_rolling=False, rtol=1e-10, atol=1e-12, integrator="fast"):
    return StrideOptions(toe_to_rolling=toe_to_rolling, rtol=rtol, atol=atol, integrator=integrator)


@pytest.fixture(scope="module")
def domain_results():
    """Strides over a sample of the Table 2 domain, both re-entry settings."""
    ics = table2_domain_sample(4000, seed=7)
    results = {}
    for ttr in (False, True):
        results[ttr] = stride_rows(ics, np.tile(P, (len(ics), 1)), opts(ttr))
    return ics, results


def test_every_status_is_produced_by_some_input():
    cases = {
        "ok": dict(height=0.36, speed=0.7, angle=35.0),
        "infeasible": dict(height=0.30, speed=1.0, angle=10.0),
        "scuff": dict(height=0.353819, speed=-1.803467, angle=36.9872),
        "fall": dict(height=0.353866, speed=-0.320364, angle=-42.4394),
        "no_apex": dict(height=0.357784, speed=0.863759, angle=29.4233),
        # stance lasts ~0.26 s: a shorter limit is reached first
        "no_liftoff": dict(height=0.36, speed=0.7, angle=35.0, t_max=0.05),
        # this stride switches twice (toe>rolling>toe); allow only one
        "zeno": dict(
            height=0.299879, speed=-1.375502, angle=-38.5322, toe_to_rolling=True, max_switches=1
        ),
        # no step can meet a tolerance of 1e-30: the solver gives up, and says so
        "error": dict(height=0.36, speed=0.7, angle=35.0, rtol=1e-30, atol=1e-30),
        # the hip-toe line 20 deg from the vertical, beyond the friction angle of 0.3
        "slip": dict(height=0.45, speed=1.0, angle=-20.0, params=Params(friction=0.3)),
    }
    assert set(cases) == set(codes.STATUS_NAMES)
    for status, kwargs in cases.items():
        res = simulate_stride(**kwargs)
        assert res.status == status, (status, res)
        assert res.message
    assert "solver failed" in simulate_stride(**cases["error"]).message


def test_a_nearly_horizontal_leg_touching_down_below_fall_height_is_a_fall():
    # 2 r0 cos(89 deg) = 0.0066 m < 0.05 r0 = 0.0095 m
    assert simulate_stride(0.2, 0.0, -89.0).status == "fall"


def test_bad_inputs_raise_parameter_errors_naming_the_value():
    with pytest.raises(ParameterError, match="height"):
        simulate_stride(-0.3, 0.0, 10.0)
    with pytest.raises(ParameterError, match="angle"):
        simulate_stride(0.3, 0.0, 95.0)
    with pytest.raises(ParameterError, match="speed"):
        simulate_stride(0.3, math.nan, 5.0)
    with pytest.raises(ParameterError, match="EI"):
        Params(EI=0.0)
    with pytest.raises(ParameterError, match="integrator"):
        simulate_stride(0.4, 0.0, 5.0, integrator="rk4")


def test_toe_only_strides_conserve_energy(domain_results):
    ics, results = domain_results
    out = results[False]
    ok = out[:, codes.STATUS] == codes.OK
    toe_only = ok & (out[:, codes.PHASES] == cpod_model.TOE)  # toe stance alone
    assert toe_only.sum() > 50
    assert np.max(out[toe_only, codes.PE]) < 1e-7


def toe_spring_energy(rho):
    """Work stored in the leg when compressed to rho about a fixed toe: the integral of
    F over the compression (toe stance is a central, conservative force field)."""
    value, _ = quad(
        lambda q: toe_stance_force(0.0, q, 0.0, R0, 2.7859)[0],
        rho,
        2 * R0,
        epsabs=1e-14,
        epsrel=1e-13,
    )
    return value


def toe_stance_energy_spread(rtol):
    """Relative spread of kinetic + potential + spring energy over a toe stance."""
    res = simulate_stride(
        0.354643, -1.058344, -22.6648, trajectory=True, dt=2e-3, rtol=rtol, atol=rtol * 1e-2
    )
    traj = res.trajectory
    stance = traj[traj.phase == "toe"]
    rho = np.hypot(stance.x - stance.contact_x.iloc[0], stance.y)
    total = (
        0.5 * 1.5 * (stance.vx**2 + stance.vy**2)
        + 1.5 * 9.81 * stance.y
        + np.array([toe_spring_energy(q) for q in rho])
    )
    return np.ptp(total) / total.iloc[0]


def test_toe_stance_conserves_energy_with_the_spring_along_the_way():
    # Conserved up to the integrator's error on the dense output, which shrinks with
    # the tolerance: the model itself loses nothing in toe stance.
    spreads = [toe_stance_energy_spread(rtol) for rtol in (1e-8, 1e-10, 1e-12)]
    assert spreads[0] > spreads[1] > spreads[2]
    assert spreads[2] < 1e-10


def test_paths_agree(domain_results):
    ics, results = domain_results
    rng = np.random.default_rng(0)
    for ttr in (False, True):
        out = results[ttr]
        feasible = np.where(out[:, codes.STATUS] != codes.INFEASIBLE)[0]
        chosen = rng.choice(feasible, 25, replace=False)
        rows = stride_rows(ics[chosen], np.tile(P, (25, 1)), opts(ttr, integrator="scipy"))
        for row, i in zip(rows, chosen, strict=True):
            assert row[codes.STATUS] == out[i, codes.STATUS]
            assert row[codes.PHASES] == out[i, codes.PHASES]
            if row[codes.STATUS] == codes.OK:
                assert abs(row[codes.PE] - out[i, codes.PE]) < 1e-6


def test_results_converge_with_the_tolerance():
    for height, speed, angle, ttr in [
        (0.346101, 1.437387, 43.8381, False),
        (0.299879, -1.375502, -38.5322, True),
    ]:
        coarse = simulate_stride(height, speed, angle, toe_to_rolling=ttr)
        fine = simulate_stride(height, speed, angle, toe_to_rolling=ttr, rtol=1e-13, atol=1e-15)
        assert abs(coarse.PE - fine.PE) < 1e-6
        assert coarse.apex_height_next == pytest.approx(fine.apex_height_next, abs=1e-9)


def test_strides_do_not_depend_on_the_x_origin():
    for height, speed, angle, ttr in [
        (0.346101, 1.437387, 43.8381, False),
        (0.299879, -1.375502, -38.5322, True),
    ]:
        a, b = np.empty(codes.N_OUT), np.empty(codes.N_OUT)
        p, o = Params().record(), opts(ttr).as_record()
        run_stride(cpod_model.KERNEL, (height, speed, angle, 0.0), p, o, a, NO_SAMPLES)
        run_stride(cpod_model.KERNEL, (height, speed, angle, 1234.5), p, o, b, NO_SAMPLES)
        assert a[codes.STATUS] == b[codes.STATUS] and a[codes.PHASES] == b[codes.PHASES]
        # stance is integrated relative to the contact: everything but x is identical
        for k in (codes.PE, codes.APEX_HEIGHT_NEXT, codes.APEX_SPEED_NEXT, codes.T_STANCE):
            assert a[k] == b[k]
        assert b[codes.X_APEX_NEXT] - 1234.5 == pytest.approx(a[codes.X_APEX_NEXT], abs=1e-11)


def test_energy_is_conserved_by_flight_and_stride_energy_definitions():
    res = simulate_stride(0.36, 0.7, 35.0)
    m, g = 1.5, 9.81
    assert pytest.approx(m * g * 0.36 + 0.5 * m * 0.7**2, rel=1e-15) == res.E0
    lo = res.liftoff
    assert pytest.approx(0.5 * m * (lo.vx**2 + lo.vy**2) + m * g * lo.y, rel=1e-15) == res.E1
    assert (
        pytest.approx(0.5 * m * res.apex_speed_next**2 + m * g * res.apex_height_next, rel=1e-14)
        == res.E1
    )
    assert pytest.approx(100 * abs(res.E0 - res.E1) / res.E0, rel=1e-14) == res.PE


@pytest.mark.parametrize(
    "args",
    [
        (0.346101, 1.437387, 43.8381, False),  # rolling>toe
        (0.299879, -1.375502, -38.5322, True),  # toe>rolling>toe
    ],
)
def test_trajectory_is_continuous_across_phase_switches(args):
    height, speed, angle, ttr = args
    res = simulate_stride(height, speed, angle, toe_to_rolling=ttr, trajectory=True, dt=1e-3)
    traj = res.trajectory
    change = np.where(traj.phase.to_numpy()[1:] != traj.phase.to_numpy()[:-1])[0]
    assert len(change) == len(res.phases.split(">")) + 1  # flight, stances, flight
    for i in change:
        before, after = traj.iloc[i], traj.iloc[i + 1]
        if before.phase == "flight" or after.phase == "flight":
            assert after.t - before.t <= 1e-3 + 1e-12
            continue
        # the switch is recorded twice, at the same instant, once in each phase
        assert after.t == before.t
        for col in ("x", "y", "vx", "vy", "contact_x"):
            assert after[col] == pytest.approx(before[col], abs=1e-12)
        for col in ("force", "r", "leg_angle"):
            assert after[col] == pytest.approx(before[col], rel=1e-8)
    # touchdown and liftoff carry no force; the stride ends at the next apex
    stance = traj[traj.phase != "flight"]
    assert abs(stance.force.iloc[0]) < 1e-8 and abs(stance.force.iloc[-1]) < 1e-7
    assert traj.y.iloc[-1] == pytest.approx(res.apex_height_next, abs=1e-12)
    assert traj.vy.iloc[-1] == pytest.approx(0.0, abs=1e-12)
    assert traj.y.iloc[0] == height


def test_touchdown_at_zero_angle_takes_the_phase_the_motion_stays_in():
    # At phi_td = 0 the toe is the circle's lowest point (touchdown at y = 2 r0).
    # Gliding forward onto it, rolling would roll past the toe at once: toe stance.
    # Moving backwards the contact rolls back onto the arc: rolling stance.
    assert simulate_stride(0.3801, 0.8, 0.0).phases.startswith("toe")
    assert simulate_stride(0.3801, -0.8, 0.0).phases.startswith("rolling")
    # Falling fast, the compression shortens l faster than rolling forward lengthens
    # it, so rolling stance it is, until the contact does reach the toe.
    assert simulate_stride(0.45, 0.8, 0.0).phases == "rolling>toe"
    for height, speed in [(0.3801, 0.8), (0.3801, -0.8), (0.45, 0.8)]:
        u = simulate_stride(height, speed, 0.0)
        for ttr in (False, True):
            v = simulate_stride(height, speed, 0.0, toe_to_rolling=ttr, integrator="scipy")
            if not ttr:
                assert v.phases == u.phases


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(params=Params(EI=1e300)),
        dict(params=Params(EI=1e-300)),
        dict(speed=1e154),
        dict(speed=-1e150),
        dict(params=Params(r0=1e-100)),
        dict(params=Params(mass=1e-300)),
        dict(params=Params(g=1e300)),
        dict(height=1e300),
    ],
)
def test_no_input_makes_the_kernel_raise(kwargs):
    args = dict(height=0.36, speed=0.7, angle=35.0)
    args.update(kwargs)
    for ttr in (False, True):
        res = simulate_stride(**args, toe_to_rolling=ttr)
        assert res.status in codes.STATUS_NAMES and res.message
        json.dumps(res.to_dict(), allow_nan=False)  # strict JSON: non-finite is None


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(speed=1e308), "apex energy"),
        (dict(height=1e308), "apex energy"),
        (dict(params=Params(mass=1e308)), "apex energy"),
        (dict(params=Params(g=5e-324)), "fall from the apex"),
        (dict(params=Params(r0=1e-300)), "stiffness"),
        (dict(params=Params(EI=1e308)), "stiffness"),
    ],
)
def test_inputs_whose_scales_overflow_are_parameter_errors(kwargs, words):
    args = dict(height=0.36, speed=0.7, angle=35.0)
    args.update(kwargs)
    with pytest.raises(ParameterError, match=words):
        simulate_stride(**args)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(height=1e10),  # a 45,000 s fall: 4.5e7 samples at 1 ms
        dict(dt=5e-324),
        dict(dt=1e-7),
        dict(params=Params(g=1e-300)),
    ],
)
def test_a_trajectory_of_too_many_samples_is_refused_before_it_is_sampled(kwargs):
    args = dict(height=0.36, speed=0.7, angle=35.0, trajectory=True)
    args.update(kwargs)
    with pytest.raises(TrajectoryTooLong, match="dt") as error:
        simulate_stride(**args)
    assert isinstance(error.value, ParameterError)
    assert error.value.samples > MAX_TRAJECTORY_SAMPLES


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf, "x"])
def test_a_bad_dt_is_a_parameter_error(dt):
    with pytest.raises(ParameterError, match="dt"):
        simulate_stride(0.36, 0.7, 35.0, trajectory=True, dt=dt)


def test_near_zero_touchdown_angles_behave_as_zero():
    # A grid's rounding residue (8.9e-16 from linspace(-7, 7, 51)) must not change the
    # stride: the toe's circle angle is then below what its computed value resolves.
    for height, speed in [(0.407, 1.5), (0.3801, 0.8), (0.3801, -0.8), (0.45, 0.8)]:
        for ttr in (False, True):
            at_zero = simulate_stride(height, speed, 0.0, toe_to_rolling=ttr)
            for angle in (8.9e-16, 1e-14, 1e-13):
                near = simulate_stride(height, speed, angle, toe_to_rolling=ttr)
                assert (near.status, near.phases) == (at_zero.status, at_zero.phases)
                if at_zero.status == "ok":
                    assert pytest.approx(at_zero.PE, abs=1e-9) == near.PE
            below = simulate_stride(height, speed, -1e-14, toe_to_rolling=ttr)
            # below zero the leg starts on its toe; with re-entry it may then roll
            assert below.phases.startswith("toe") or (ttr and below.phases.startswith("rolling"))


@pytest.mark.parametrize(
    "args, status",
    [
        (dict(height=0.36, speed=0.7, angle=35.0, t_max=1e300), "ok"),
        # a fall's stance length is not known before it is sampled: the room grows
        (dict(height=0.353866, speed=-0.320364, angle=-42.4394), "fall"),
    ],
)
def test_a_finely_sampled_trajectory_is_whole(args, status):
    res = simulate_stride(**args, trajectory=True, dt=1e-6)
    stance = res.trajectory[res.trajectory.phase != "flight"]
    assert res.status == status and len(stance) > 100_000
    assert np.all(np.diff(res.trajectory.t.to_numpy()) >= 0)


def test_max_switches_is_bounded_so_the_phase_list_stays_exact():
    with pytest.raises(ParameterError, match=r"max_switches must be a whole number within 0..24"):
        simulate_stride(0.36, 0.7, 35.0, max_switches=100)


def test_options_are_checked_at_every_call_whatever_came_before():
    # A call's options are checked once per set of values: a value of another type
    # (20.0 for 20, 1 for True) is still refused after the good one was taken.
    assert simulate_stride(0.36, 0.7, 35.0, max_switches=20).status == "ok"
    with pytest.raises(ParameterError, match="max_switches"):
        simulate_stride(0.36, 0.7, 35.0, max_switches=20.0)
    assert simulate_stride(0.36, 0.7, 35.0, toe_to_rolling=True).status == "ok"
    with pytest.raises(ParameterError, match="toe_to_rolling"):
        simulate_stride(0.36, 0.7, 35.0, toe_to_rolling=1)
    with pytest.raises(ParameterError, match="rtol"):
        simulate_stride(0.36, 0.7, 35.0, rtol=[1e-8])  # (unhashable: checked afresh)
    with pytest.raises(TypeError, match="rtoll"):
        simulate_stride(0.36, 0.7, 35.0, rtoll=1e-8)


def test_a_loop_of_single_strides_is_the_batch_bit_for_bit():
    # After a model's first call simulate_stride runs the kernel's machine code
    # directly (entry_point): the same bits as the batch entry, for both models.
    from cpod import SlipParams

    ics = table2_domain_sample(40, seed=3)
    for params in (Params(damping=0.2), SlipParams()):
        table = np.tile(np.array(params.record()), (len(ics), 1))
        model = "slip" if isinstance(params, SlipParams) else "cpod"
        rows = stride_rows(ics, table, StrideOptions(model=model))
        for (h, v, a), row in zip(ics, rows, strict=True):
            result = simulate_stride(h, v, a, params)
            assert result.status == codes.STATUS_NAMES[int(row[codes.STATUS])]
            assert np.array_equal([result.E1, result.PE], row[[codes.E1, codes.PE]], equal_nan=True)
