"""Survival maps: sweeps whose rows are runs of strides, through the same machinery
(executors, resume, determinism), and cpod report's survival.png."""

import textwrap
import tracemalloc

import numpy as np
import pandas as pd
import pytest
import yaml

from cpod import SlipParams
from cpod.gait import RaibertSpeed, simulate_run
from cpod.report.report import ReportError, make_report
from cpod.report.survival import save_survival_plot, survival_cells
from cpod.sweep.config import ConfigError, load_config, parse_config
from cpod.sweep.runner import run_sweep

CONFIG = """
name: survival
model: {kind: slip}
params: {mass: 80, leg_length: 1.0, stiffness: 20000}
run: {strides: 12, controller: {kind: raibert, angle0: 22, gain: 2.0, target_speed: 5.0}}
grid:
  height: {start: 0.95, stop: 1.25, num: 4}
  speed: [2.5, 5.0]
  angle: {start: 20, stop: 25, num: 6}
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("survival")
    (tmp / "s.yaml").write_text(textwrap.dedent(CONFIG))
    config = load_config(tmp / "s.yaml")
    run_sweep(config, tmp / "threads", workers=2, chunk_size=7, quiet=True)
    return config, tmp


def test_each_row_is_the_run_simulate_run_gives(swept):
    config, tmp = swept
    table = pd.read_parquet(tmp / "threads" / "strides.parquet")
    assert list(table.columns[-4:]) == ["n_ok", "final_status", "final_height", "final_speed"]
    assert table.n_ok.dtype == "int64" and len(table) == 48
    controller = RaibertSpeed(22.0, 2.0, 5.0)
    params = SlipParams(mass=80, leg_length=1.0, stiffness=20000)
    for row in table.iloc[::5].itertuples():
        run = simulate_run(row.height, row.speed, row.angle, 12, params, controller)
        assert (row.n_ok, row.final_status) == (run.n_ok, run.status)
        assert (row.final_height, row.final_speed) == (run.final_height, run.final_speed)
        assert row.apex_height_next == run.strides.apex_height_next.iloc[0] or run.n_ok == 0
    assert set(table.final_status) >= {"ok"} and table.n_ok.min() < 12


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_a_run_sweep_is_byte_identical_across_executors_and_resumes(swept, tmp_path, executor):
    config, tmp = swept
    run_sweep(config, tmp_path / "p", workers=2, executor=executor, chunk_size=5, quiet=True)
    for name in ("strides.csv", "strides.parquet"):
        assert (tmp_path / "p" / name).read_bytes() == (tmp / "threads" / name).read_bytes()
    again = run_sweep(config, tmp_path / "p", quiet=True)
    assert again.up_to_date and "48 runs (first strides:" in again.summary()


def test_the_report_draws_the_steps_to_fall_map(swept, tmp_path):
    config, tmp = swept
    report = make_report(tmp / "threads", tmp_path / "r")
    assert "survival.png" in [p.name for p in report.files]
    cells = survival_cells(pd.read_parquet(tmp / "threads" / "strides.parquet"), AXES)
    assert not cells.binned and cells.n_ok.shape == (2, 4)  # (one cell per grid point)
    make_report(tmp / "threads", tmp_path / "a", axes=("speed", "height"))
    with pytest.raises(ReportError, match="--axes mass: not an axis the sweep varies"):
        make_report(tmp / "threads", tmp_path / "b", axes=("mass", "height"))


def test_axes_of_a_sweep_of_single_strides_are_refused(tmp_path):
    text = CONFIG.replace("run: {strides: 12, controller: {kind: raibert, angle0: 22, "
                          "gain: 2.0, target_speed: 5.0}}\n", "")  # fmt: skip
    (tmp_path / "s.yaml").write_text(textwrap.dedent(text))
    run_sweep(load_config(tmp_path / "s.yaml"), tmp_path / "o", quiet=True)
    with pytest.raises(ReportError, match="single strides"):
        make_report(tmp_path / "o", tmp_path / "r", axes=("angle", "height"))


@pytest.mark.parametrize(
    "run, key, words",
    [
        ("{strides: 0}", "run.strides", "must be >= 1"),
        ("{strides: 5, controller: {kind: pid}}", "run.controller.kind", "must be one of"),
        ("{strides: 5, controller: {kind: raibert, gain: 1}}", "run.controller", "missing"),
        ("{strides: 5, controller: {kind: energy, torque0: 0, gain: 1, target_energy: 0}}",
         "run.controller", "target_energy must be > 0"),
        ("{strides: 5, controller: {kind: raibert, angle0: x, gain: 1, target_speed: 1}}",
         "run.controller.angle0", "must be a number"),
        ("{strides: 5, laps: 3}", "run.laps", "unknown key"),
        ("{strides: 10001}", "run.strides", "must be <= 10000, got 10001"),
    ],
)  # fmt: skip
def test_bad_run_sections_are_one_line(run, key, words):
    text = CONFIG.split("run:")[0] + f"run: {run}\n" + "grid:" + CONFIG.split("grid:")[1]
    with pytest.raises(ConfigError) as info:
        parse_config(yaml.safe_load(text), "s.yaml")
    assert info.value.key == key and words in str(info.value)


def test_runs_need_the_compiled_integrator():
    text = CONFIG + "solver: {integrator: scipy}\n"
    with pytest.raises(ConfigError, match="run: runs are compiled"):
        parse_config(yaml.safe_load(text), "s.yaml")


def test_a_run_sweep_of_one_swept_axis_reports_without_a_map(tmp_path):
    text = CONFIG.split("grid:")[0] + "grid: {height: [1.0], speed: [5.0], angle: [22, 23]}\n"
    (tmp_path / "s.yaml").write_text(textwrap.dedent(text))
    run_sweep(load_config(tmp_path / "s.yaml"), tmp_path / "o", quiet=True)
    report = make_report(tmp_path / "o", tmp_path / "r")
    assert "survival.png" not in [p.name for p in report.files]
    assert "table2.csv" in [p.name for p in report.files]


def scattered_runs(n: int) -> pd.DataFrame:
    """n runs at sampled (all different) heights, speeds and angles."""
    rng = np.random.default_rng(0)
    values = {"height": (0.3, 0.4), "speed": (-2.0, 2.0), "angle": (-45.0, 45.0)}
    table = pd.DataFrame({k: rng.uniform(*bounds, n) for k, bounds in values.items()})
    return table.assign(n_ok=rng.integers(0, 25, n))


AXES = ("height", "speed")


def test_a_map_of_sampled_runs_takes_memory_linear_in_the_runs(tmp_path):
    def peak(n: int) -> int:
        tracemalloc.start()
        try:
            save_survival_plot(scattered_runs(n), tmp_path / f"{n}.png", AXES, 24, "s")
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    small, large = peak(250), peak(1000)
    assert large < 3 * small  # (a pivot of scattered values: 13 times, n squared)
    cells = survival_cells(scattered_runs(1000), AXES)
    assert cells.binned and cells.n_ok.size <= 1000
    assert np.nanmean(cells.n_ok) == pytest.approx(scattered_runs(1000).n_ok.mean(), rel=0.1)


def test_a_sampled_sweep_of_runs_reports_a_binned_map(tmp_path):
    text = CONFIG.split("grid:")[0] + textwrap.dedent("""
        sample:
          method: lhs
          n: 40
          seed: 1
          ranges: {height: [0.95, 1.25], speed: [2.5, 5.0], angle: [20, 25]}
        """)  # fmt: skip
    (tmp_path / "s.yaml").write_text(textwrap.dedent(text))
    run_sweep(load_config(tmp_path / "s.yaml"), tmp_path / "o", quiet=True)
    report = make_report(tmp_path / "o", tmp_path / "r")
    assert "survival.png" in [p.name for p in report.files]
    strides = pd.read_parquet(tmp_path / "o" / "strides.parquet")
    assert survival_cells(strides, AXES).binned
