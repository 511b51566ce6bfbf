"""Runs, controllers and periodic gaits: against the published SLIP self-stability
study, brute-force iteration of the map and the growth of a perturbation."""

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from cpod import ParameterError, Params, SlipParams, simulate_stride
from cpod.gait import (
    EnergyRegulator,
    FixedAngle,
    RaibertSpeed,
    apex_map,
    find_periodic_gait,
    simulate_run,
)
from cpod.gait.controllers import LinearFeedback, RaibertEnergy, controller_from
from cpod.gait.families import FamilyRefused, FamilySpec, follow_family
from cpod.gait.periodic import RESIDUAL_TOL
from cpod.sim import codes, run_kernel
from cpod.sim.batch import run_rows
from cpod.sim.options import StrideOptions

# Seyfarth, Geyer, Guenther & Blickhan, J. Biomech. 35:649 (2002): m = 80 kg, l0 = 1 m,
# k = 20 kN/m, the energy of 5 m/s at 1 m apex height; alpha0 from the horizontal.
SEYFARTH = SlipParams(mass=80.0, leg_length=1.0, stiffness=20e3, g=9.81)
SEYFARTH_ENERGY = 80.0 * (0.5 * 5.0**2 + 9.81 * 1.0)


def angle_of_attack(alpha0):
    return 90.0 - alpha0


def test_slip_survives_24_steps_in_a_narrow_window_of_angles_of_attack():
    """From 1 m at 5 m/s the runner survives 24 steps only for alpha0 within a window
    about 2.5 deg wide around 67.5 deg (ours: 66.25 .. 68.75 at 0.25 deg), and falls
    within a few steps outside it, as in Seyfarth et al.'s Fig. 2."""
    survived = [
        a0
        for a0 in np.arange(64.0, 71.01, 0.25)
        if simulate_run(1.0, 5.0, angle_of_attack(a0), 24, SEYFARTH).n_ok == 24
    ]
    assert survived == pytest.approx(list(np.arange(66.25, 68.76, 0.25)))
    assert simulate_run(1.0, 5.0, angle_of_attack(64.0), 24, SEYFARTH).n_ok < 8
    assert simulate_run(1.0, 5.0, angle_of_attack(70.0), 24, SEYFARTH).n_ok < 4


def test_the_fixed_point_solver_agrees_with_iterating_a_stable_gait():
    gait = find_periodic_gait(angle_of_attack(68.0), SEYFARTH, energy=SEYFARTH_ENERGY)
    assert gait.found and gait.stable and gait.residual <= 1e-10
    assert gait.phases == "stance" and gait.energy == SEYFARTH_ENERGY
    (eigen,) = gait.eigenvalues
    assert -1.0 < eigen.real < 0.0 and eigen.imag == 0.0  # an oscillating approach
    assert gait.eigenvalue_error < 1e-6
    run = simulate_run(1.0, 5.0, angle_of_attack(68.0), 60, SEYFARTH)
    assert run.status == "ok"
    assert run.final_height == pytest.approx(gait.height, abs=1e-9)
    # its eigenvalue is the rate at which the run approaches it
    errors = (run.strides.height - gait.height).to_numpy()
    ratios = errors[4:8] / errors[3:7]  # (later the errors are at the map's rounding)
    assert ratios == pytest.approx(np.full(4, eigen.real), abs=2e-3)


def test_an_unstable_gaits_eigenvalue_is_the_growth_of_a_small_perturbation():
    params = SlipParams()  # the C-Pod's equivalent SLIP: its gaits are unstable
    gait = find_periodic_gait(20.0, params, energy=6.0)
    (eigen,) = gait.eigenvalues
    assert gait.found and not gait.stable and eigen.real > 1.0
    h = gait.height + 1e-7
    growth = []
    for _ in range(3):
        v = math.sqrt(2 * (6.0 / params.mass - params.g * h))
        h_next = apex_map(h, v, 20.0, params).height
        growth.append((h_next - gait.height) / (h - gait.height))
        h = h_next
    assert growth == pytest.approx([eigen.real] * 3, rel=1e-3)


def test_the_full_map_of_a_damped_torqued_runner_has_isolated_fixed_points():
    """With damping and a hip torque the energy is not conserved: the fixed point of
    (height, speed) -> (height', speed') balances the damper's loss with the torque's
    work (and the spring's energy left at liftoff), and its two eigenvalues are those
    of the map's Jacobian."""
    params = dataclasses.replace(SEYFARTH, damping=20.0, hip_torque=10.0)
    gait = find_periodic_gait(22.0, params, guess=(0.9379, 5.2177))
    assert gait.found and gait.residual <= 1e-10 and len(gait.eigenvalues) == 2
    step = simulate_stride(gait.height, gait.speed, 22.0, params)
    assert step.W_damping + step.W_release == pytest.approx(step.W_torque, rel=1e-7)
    # the Jacobian's eigenvalues against one-sided differences of another step
    d = 1e-6
    image = np.array(apex_map(gait.height + d, gait.speed, 22.0, params)[:2])
    column = (image - np.array([gait.height, gait.speed])) / d
    image2 = np.array(apex_map(gait.height, gait.speed + d, 22.0, params)[:2])
    jac = np.column_stack([column, (image2 - np.array([gait.height, gait.speed])) / d])
    assert sorted(np.abs(np.linalg.eigvals(jac))) == pytest.approx(
        sorted(abs(e) for e in gait.eigenvalues), abs=1e-4
    )


def test_a_conservative_run_keeps_its_energy_and_a_full_runs_ledger_adds_up():
    run = simulate_run(1.0, 5.0, angle_of_attack(68.0), 30, SEYFARTH)
    assert np.all(np.abs(run.strides.E1 - run.strides.E0) <= 1e-9 * run.strides.E0)
    params = Params(damping=0.3, hip_torque=0.02)
    full = simulate_run(0.3326779, -1.7279543, -38.29348, 5, params)
    ok = full.strides[full.strides.status == "ok"]
    assert len(ok) >= 1
    total = ok.E1.iloc[-1] - ok.E0.iloc[0]
    ledger = (ok.W_torque - ok.W_damping - ok.W_release + ok.E_model).sum()
    assert total == pytest.approx(ledger, abs=1e-12)


def test_strides_chain_apex_to_apex():
    run = simulate_run(0.36, 0.7, 35.0, 5)
    rows = run.strides
    assert rows.stride.tolist() == list(range(len(rows)))
    for a, b in zip(rows.itertuples(), rows.iloc[1:].itertuples(), strict=False):
        assert (b.height, b.speed) == (a.apex_height_next, a.apex_speed_next)
        assert abs(b.E0 - a.E1) <= 1e-14 * a.E1
    assert run.n_ok == (rows.status == "ok").sum()
    assert run.status == rows.status.iloc[-1]
    first = simulate_stride(0.36, 0.7, 35.0)
    assert rows.apex_height_next.iloc[0] == first.apex_height_next  # the very stride


def test_raibert_and_energy_controllers_choose_each_stride():
    raibert = RaibertSpeed(angle0=20.0, gain=5.0, target_speed=0.8)
    run = simulate_run(0.37, 0.5, 0.0, 4, SlipParams(), raibert)
    expected = [20.0 + 5.0 * (v - 0.8) for v in run.strides.speed]
    assert run.strides.angle.tolist() == pytest.approx(expected, rel=1e-15)
    regulator = EnergyRegulator(torque0=0.01, gain=0.05, target_energy=6.0)
    run = simulate_run(0.4, 0.8, 15.0, 4, SlipParams(damping=0.3), regulator)
    expected = [0.01 + 0.05 * (6.0 - e) for e in run.strides.E0]
    assert run.strides.hip_torque.tolist() == pytest.approx(expected, rel=1e-12)
    assert raibert(run_kernel_apex(0.4, 20.0))[0] == 60.0  # saturates at max_angle


def run_kernel_apex(height, speed):
    from cpod.gait.controllers import Apex

    return Apex(0, height, speed, 1.0, 10.0, 0.0)


def test_a_user_controller_is_any_callable():
    seen = []

    def halve_the_angle(apex):
        seen.append(apex.stride)
        return apex.angle / (2**apex.stride), None

    run = simulate_run(0.4, 0.8, 16.0, 3, SlipParams(), halve_the_angle)
    assert seen == list(range(len(run.strides)))
    assert run.strides.angle.tolist()[:2] == [16.0, 8.0]


@pytest.mark.parametrize("controller", [FixedAngle(), RaibertSpeed(15.0, 4.0, 1.0),
                                        EnergyRegulator(0.0, 0.02, 6.2),
                                        RaibertEnergy(15.0, 4.0, 1.0, 0.0, 0.02, 6.2),
                                        LinearFeedback(0.4, 0.9, 15.0, 0.0, 30.0, 4.0, 0.1,
                                                       0.02)])  # fmt: skip
def test_the_compiled_run_is_the_python_run(controller):
    params = SlipParams(damping=0.2)
    python = simulate_run(0.4, 0.9, 15.0, 8, params, controller)
    ics = np.array([[0.4, 0.9, 15.0]])
    table = np.array([params.record()])
    options = StrideOptions(model="slip")
    out, summary = run_rows(ics, table, options, controller.as_array(), 8)
    assert summary[0, run_kernel.RUN_N_OK] == python.n_ok
    assert codes.STATUS_NAMES[int(summary[0, run_kernel.RUN_STATUS])] == python.status
    assert summary[0, run_kernel.RUN_HEIGHT] == python.final_height
    assert summary[0, run_kernel.RUN_SPEED] == python.final_speed
    assert out[0, codes.APEX_HEIGHT_NEXT] == python.strides.apex_height_next.iloc[0]


def test_a_gait_family_passes_its_fold_where_stability_changes():
    """Seyfarth's stable gait at alpha0 = 68 deg, followed to flatter angles: the
    stable and an unstable branch meet at a fold (a saddle-node: eigenvalue +1)."""
    spec = FamilySpec("angle", 22.0, 26.0, 0.25, 22.0, SEYFARTH_ENERGY, None, (0.9403,))
    points = follow_family(spec, SEYFARTH)
    folds = [p for p in points if "fold" in p["event"]]
    assert len(folds) == 1 and "stability change" in folds[0]["event"]
    assert abs(folds[0]["abs_eigenvalue_max"] - 1.0) < 0.1
    assert points[0]["stable"] and not points[-1]["stable"]
    assert all(p["residual"] <= RESIDUAL_TOL for p in points)
    fold_angle = folds[0]["value"]
    assert 23.5 < fold_angle < 23.8  # alpha0 about 66.3 deg, the window's flat end


@pytest.mark.parametrize(
    "spec, words",
    [
        ("raibert:angle0=20,gain=5", "missing setting target_speed"),
        ("raibert:angle0=20,gain=5,target_speed=1,speed=2", "unknown setting 'speed'"),
        ("raibert:angle0=200,gain=5,target_speed=1", "angle0 must be within"),
        ("energy:torque0=0,gain=1,target_energy=-1", "target_energy must be > 0"),
        ("hopper", "controller must be one of"),
        ("raibert:angle0", "write it as name=value"),
        ("energy:torque0=x,gain=1,target_energy=1", "torque0: must be a number"),
        ("raibert:angle0=20,angle0=30,gain=5,target_speed=1", "given twice"),
        ("energy:torque0=1_0,gain=1,target_energy=1", "must be a number"),
    ],
)
def test_bad_controller_settings_are_parameter_errors(spec, words):
    with pytest.raises(ParameterError, match=words):
        controller_from(spec)


@pytest.mark.parametrize("strides", [0, -1, 1.5, True])
def test_a_run_needs_a_whole_number_of_strides(strides):
    with pytest.raises(ParameterError, match="strides"):
        simulate_run(0.36, 0.7, 35.0, strides)


def test_a_run_and_a_sweeps_run_have_their_own_stride_limits():
    from cpod.gait.run_config import MAX_SWEEP_RUN_STRIDES
    from cpod.gait.runs import MAX_RUN_STRIDES

    assert (MAX_SWEEP_RUN_STRIDES, MAX_RUN_STRIDES) == (10_000, 100_000)
    with pytest.raises(ParameterError, match=r"^strides must be within 1\.\.100,000, got 100001$"):
        simulate_run(0.36, 0.7, 35.0, MAX_RUN_STRIDES + 1)


def test_a_controllers_unusable_angle_names_the_stride():
    with pytest.raises(ParameterError, match="stride 0: the controller's angle"):
        simulate_run(0.36, 0.7, 35.0, 3, controller=lambda apex: (120.0, None))
    with pytest.raises(ParameterError, match="must return"):
        simulate_run(0.36, 0.7, 35.0, 3, controller=lambda apex: 5.0)


def test_cpod_run_prints_each_stride_and_draws_the_run(capsys, tmp_path):
    from cpod.cli import main

    args = ["run", "--height", "0.36", "--speed", "0.7", "--angle", "35", "--strides", "3"]
    with pytest.raises(SystemExit) as info:
        main([*args, "--plot", str(tmp_path / "run.png"), "--animate", str(tmp_path / "r.gif")])
    out = capsys.readouterr().out
    assert info.value.code == 0
    assert [line.split()[1] for line in out.splitlines()[:3]] == ["0", "1", "2"]
    assert "run         ok: 3 of 3 strides" in out
    from PIL import Image

    with Image.open(tmp_path / "r.gif") as gif:
        run = simulate_run(0.36, 0.7, 35.0, 3)
        seconds = sum(r.t_stance for r in run.strides.itertuples())  # at least the stances
        assert gif.n_frames >= 30 * seconds
    assert (tmp_path / "run.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(SystemExit):
        main([*args, "--json"])
    data = json.loads(capsys.readouterr().out)
    assert data["n_ok"] == 3 and len(data["strides"]) == 3
    assert set(data["strides"][0]) >= {"stride", "height", "speed", "angle", "W_damping"}


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--strides", "0"], "strides must be within"),
        (["--controller", "raibert:gain=5"], "missing setting"),
        (["--animate", "run.mp4"], "--animate run.mp4: give a file name ending in .gif"),
    ],
)
def test_cpod_run_bad_input_is_one_line(capsys, extra, words):
    from cpod.cli import main

    with pytest.raises(SystemExit) as info:
        main(["run", "--height", "0.36", "--speed", "0.7", "--angle", "35", *extra])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1 and words in err


GAITS = """
name: seyfarth
model: {kind: slip}
params: {mass: 80, leg_length: 1.0, stiffness: 20000}
gait: {angle: 22.0, energy: 1784.8, guess: 0.94}
family: {parameter: angle, start: 22.0, stop: 24.0, step: 0.25}
"""


def test_cpod_gaits_writes_the_family(capsys, tmp_path):
    from cpod.cli import main

    (tmp_path / "g.yaml").write_text(GAITS)
    with pytest.raises(SystemExit) as info:
        main(["gaits", str(tmp_path / "g.yaml"), "--out", str(tmp_path / "out")])
    assert info.value.code == 0
    table = pd.read_csv(tmp_path / "out" / "gaits.csv")
    assert table.stable.iloc[0] and not table.stable.iloc[-1]
    assert table.event.fillna("").str.contains("fold").sum() == 1
    assert (tmp_path / "out" / "gaits.png").exists()
    assert "fold, stability change" in capsys.readouterr().out


@pytest.mark.parametrize(
    "change, key",
    [
        (("family: {parameter: angle", "family: {parameter: colour"), "family.parameter"),
        (("guess: 0.94", "guess: [0.94, 5.0, 1.0]"), "gait.guess"),
        (("stiffness: 20000", "r0: 0.2"), "params.r0"),
        (("step: 0.25", "step: -1"), "family.step"),
        (("guess: 0.94", "guess: 3.0"), "gait.guess"),  # no gait near it
        (("start: 22.0", "start: 95.0"), "family.start"),  # refused before anything runs
        (("{mass: 80,", "{damping: 1.0, mass: 80,"), "params"),  # no energy levels
    ],
)
def test_bad_gaits_configs_are_one_line(capsys, tmp_path, change, key):
    from cpod.cli import main

    (tmp_path / "g.yaml").write_text(GAITS.replace(*change))
    with pytest.raises(SystemExit) as info:
        main(["gaits", str(tmp_path / "g.yaml"), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert f"g.yaml: {key}:" in err


@pytest.mark.parametrize(
    "text, problem", [("", "is empty"), ("[1]", "must hold a mapping of sections, got a list")]
)
def test_a_gaits_config_that_is_no_mapping_is_one_line(capsys, tmp_path, text, problem):
    from cpod.cli import main

    (tmp_path / "g.yaml").write_text(text)
    with pytest.raises(SystemExit) as info:
        main(["gaits", str(tmp_path / "g.yaml"), "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().endswith(f"g.yaml: {problem}")


def test_cpod_gaits_replaces_only_its_own_files(capsys, tmp_path):
    from cpod.cli import main

    (tmp_path / "g.yaml").write_text(GAITS)
    out = tmp_path / "out"
    out.mkdir()
    (out / "gaits.csv").write_text("a user's table\n")
    with pytest.raises(SystemExit) as info:
        main(["gaits", str(tmp_path / "g.yaml"), "--out", str(out)])
    assert info.value.code == 2 and "not written by cpod" in capsys.readouterr().err
    assert (out / "gaits.csv").read_text() == "a user's table\n"
    (out / "gaits.csv").unlink()
    for _ in range(2):  # its own files it replaces
        with pytest.raises(SystemExit) as info:
            main(["gaits", str(tmp_path / "g.yaml"), "--out", str(out)])
        assert info.value.code == 0


def test_a_runs_trajectory_is_capped_as_a_strides_is():
    from cpod.sim.trajectory import TrajectoryTooLong

    with pytest.raises(TrajectoryTooLong, match="give a larger dt"):
        simulate_run(1.0, 5.0, angle_of_attack(68.0), 10, SEYFARTH, trajectory=True, dt=1e-6)


@pytest.mark.parametrize(
    "kwargs, words",
    [({"energy": math.nan}, "energy must be finite"), ({"guess": "x"}, "guess must be a number")],
)
def test_find_periodic_gait_checks_its_arguments(kwargs, words):
    with pytest.raises(ParameterError, match=words):
        find_periodic_gait(20.0, SlipParams(), **kwargs)


def test_a_family_on_energy_levels_cannot_follow_damping():
    """Damping changes a stride's energy: no family of one energy level follows it."""
    spec = FamilySpec("damping", 0.0, 20.0, 5.0, 22.0, SEYFARTH_ENERGY, None, (0.9403,))
    with pytest.raises(FamilyRefused, match="cannot follow damping") as info:
        follow_family(spec, SEYFARTH)
    assert info.value.key == "family.parameter"


def test_a_family_says_why_it_ends(monkeypatch):
    from cpod.gait import families

    monkeypatch.setattr(families, "MAX_POINTS", 40)  # (2000 by default: the same path)
    spec = FamilySpec("angle", 22.0, 26.0, 1e-9, 22.0, SEYFARTH_ENERGY, None, (0.9403,))
    points = follow_family(spec, SEYFARTH)
    assert len(points) == 40 and points[-1]["event"].startswith("ended: 40 points")
    with pytest.raises(ParameterError, match="conserves energy"):
        follow_family(FamilySpec("angle", 22.0, 24.0, 0.5, 22.0, None, None, (0.94, 5.1)),
                      SEYFARTH)  # fmt: skip


def test_an_animation_of_a_run_over_100_s_is_refused():
    from cpod.report.run_plot import AnimationTooLong, frame_times

    run = simulate_run(1.0, 5.0, angle_of_attack(68.0), 400, SEYFARTH, trajectory=True, dt=0.01)
    assert run.n_ok == 400
    with pytest.raises(AnimationTooLong, match="give fewer strides"):
        frame_times(run)
