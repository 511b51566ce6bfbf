"""Sweep config validation: every problem is one line naming the file and the key."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml

from cpod.sweep.config import ConfigError, load_config, parse_config
from cpod.sweep.points import expand_inputs

GOOD = """
name: demo
grid:
  height: {start: 1.0, stop: 2.0, num: 3, scale: r0}
  speed: [-1.0, 1.0]
  angle: {start: -45, stop: 45, step: 45}
"""


def config_from(text, tmp_path, name="c.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


BAD = [
    # (yaml text, key named in the message, words in the problem)
    ("", "", "is empty"),
    ("grid: [1, 2\n", "", "YAML syntax error"),
    ("- 1\n- 2\n", "", "must hold a mapping"),
    ("name: x\n", "", "no initial conditions"),
    ("colour: red\n" + GOOD, "colour", "unknown key"),
    (GOOD.replace("speed:", "sped:"), "grid.sped", "unknown key"),
    (GOOD + "params: {mass: heavy}\n", "params.mass", "must be a number"),
    (GOOD + "params: {EI: .inf}\n", "params.EI", "must be finite"),
    (GOOD + "params: {EI: .nan}\n", "params.EI", "must be finite"),
    (GOOD + "params: {mass: 0}\n", "params.mass", "must be > 0"),
    (GOOD + "params: {g: -9.81}\n", "params.g", "must be > 0"),
    (GOOD + "solver: {rtol: -1.0e-10}\n", "solver.rtol", "must be > 0"),
    (GOOD + "solver: {atol: 0}\n", "solver.atol", "must be > 0"),
    (GOOD + "solver: {integrator: rk4}\n", "solver.integrator", "must be one of fast, scipy"),
    (GOOD + "model: {toe_to_rolling: 1}\n", "model.toe_to_rolling", "must be true or false"),
    (GOOD + "model: {t_max: 0}\n", "model.t_max", "must be > 0"),
    (GOOD.replace("num: 3", "num: 0"), "grid.height.num", "must be >= 1"),
    (GOOD.replace("num: 3", "num: 2.5"), "grid.height.num", "must be a whole number"),
    (GOOD.replace("step: 45", "step: -45"), "grid.angle.step", "must be > 0"),
    (GOOD.replace("stop: 45", "stop: 95"), "grid.angle", "angle must be within (-90, 90)"),
    (
        GOOD.replace("start: 1.0, stop: 2.0", "start: -1.0, stop: 2.0"),
        "grid.height",
        "height must be > 0",
    ),
    (GOOD.replace("scale: r0", "scale: m"), "grid.height.scale", "must be one of r0"),
    (
        GOOD.replace("step: 45}", "step: 45, scale: r0}"),
        "grid.angle.scale",
        "only height and speed",
    ),
    (GOOD.replace("  angle: {start: -45, stop: 45, step: 45}\n", ""), "grid.angle", "missing"),
    (GOOD.replace("num: 3", "num: 3, step: 1"), "grid.height", "exactly one of num or step"),
    (GOOD.replace("speed: [-1.0, 1.0]", "speed: []"), "grid.speed", "at least one value"),
    (GOOD + "points: [{height: 0.4, speed: 0, angle: 5}]\n", "points", "give only one of"),
    ("sample: {method: halton, n: 10, ranges: {}}\n", "sample.method", "must be one of"),
    ("sample: {method: lhs, n: 0, ranges: {}}\n", "sample.n", "must be >= 1"),
    (
        "sample: {method: lhs, n: 5, ranges: {height: [0.2, 0.3], angle: [-5, 5]}}\n",
        "sample.ranges.speed",
        "missing",
    ),
    (
        "sample: {method: lhs, n: 5, ranges: {height: [0.3, 0.2], speed: [0, 1], angle: [0, 1]}}\n",
        "sample.ranges.height",
        "is below the low end",
    ),
    ("points: []\n", "points", "non-empty list"),
    ("points: [{height: 0.4, speed: 0}]\n", "points[0].angle", "missing"),
    ("points: [{height: 0.4, speed: 0, angle: 5, EI: -1}]\n", "points[0].EI", "EI must be > 0"),
    ("points: [{height: 0.4, speed: fast, angle: 5}]\n", "points[0].speed", "must be a number"),
    ("name: a/b\n" + GOOD.replace("name: demo\n", ""), "name", "plain folder name"),
    ('name: "a\\0b"\n' + GOOD.replace("name: demo\n", ""), "name", "plain folder name"),
    (f"name: {'x' * 101}\n" + GOOD.replace("name: demo\n", ""), "name", "plain folder name"),
    (GOOD + "params: []\n", "params", "must be a mapping"),
    (GOOD + "params: 0\n", "params", "must be a mapping"),
    (GOOD + "model: ''\n", "model", "must be a mapping"),
    (GOOD + "params: {mass: 1, mass: 2}\n", "", "duplicate key 'mass'"),
    (
        GOOD.replace("num: 3", "num: 100000000000000000000"),
        "grid.height.num",
        "more than one sweep holds",
    ),
    (
        GOOD.replace("num: 3", "num: 100000").replace(
            "speed: [-1.0, 1.0]", "speed: {start: 0, stop: 1, num: 100000}"
        ),
        "grid",
        "more than one sweep holds",
    ),
    (
        GOOD.replace("step: 45", "step: 1.0e-300").replace("stop: 45", "stop: 89"),
        "grid.angle.step",
        "gives more than",
    ),
    (
        "sample: {method: lhs, n: 100000000000000, ranges: {height: [0.3, 0.4], speed: [0, 1], "
        "angle: [0, 1]}}\n",
        "sample.n",
        "more than one sweep holds",
    ),
    (GOOD + "  r0: [-0.1, 0.2]\n", "grid.r0", "r0 must be > 0"),
]


@pytest.mark.parametrize("text, key, words", BAD, ids=[b[1] or b[2] for b in BAD])
def test_bad_configs_are_one_clear_line(tmp_path, text, key, words):
    path = config_from(text, tmp_path)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert info.value.key == key
    assert words in message
    assert "\n" not in message


def test_exponents_without_a_dot_are_numbers(tmp_path):
    # YAML 1.1 reads 1e-8 as text; a user writing it means the number.
    config = load_config(config_from(GOOD + "solver: {rtol: 1e-8, atol: 1E-11}\n", tmp_path))
    assert config.solver["rtol"] == 1e-8 and config.solver["atol"] == 1e-11


def test_the_hash_follows_the_order_of_axes_and_ranges():
    def grid(order):
        axes = {"height": "[0.3, 0.4]", "speed": "[0, 1]", "angle": "[5, 10]"}
        return parse_config(
            yaml.safe_load("grid: {" + ", ".join(f"{k}: {axes[k]}" for k in order) + "}"), "a.yaml"
        )

    # the same strides in another order are other results (rows are in grid order)
    assert grid(["height", "speed", "angle"]).hash != grid(["angle", "speed", "height"]).hash
    text = "sample: {{method: lhs, n: 8, ranges: {{{}}}}}"
    ranges = ["height: [0.3, 0.4]", "speed: [0, 1]", "angle: [5, 10]"]
    a = parse_config(yaml.safe_load(text.format(", ".join(ranges))), "a")
    b = parse_config(yaml.safe_load(text.format(", ".join(ranges[::-1]))), "b")
    assert a.hash != b.hash  # each sampled column feeds another variable
    # while the order of params keys does not matter
    p1 = parse_config(yaml.safe_load(GOOD + "params: {mass: 2, EI: 3}"), "a")
    p2 = parse_config(yaml.safe_load(GOOD + "params: {EI: 3, mass: 2}"), "a")
    assert p1.hash == p2.hash


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="is a folder"):
        load_config(tmp_path)


def test_cli_reports_a_bad_config_with_exit_code_2(tmp_path):
    path = config_from(GOOD.replace("num: 3", "num: 0"), tmp_path)
    run = subprocess.run(
        [sys.executable, "-m", "cpod", "sweep", str(path), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr.strip() == (
        f"cpod sweep: error: {path}: grid.height.num: must be >= 1, got 0"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--workers", "0"], "--workers must be >= 1"),
        (
            ["--executor", "dask", "--address", "notaurl"],
            "--address must look like tcp://HOST:PORT",
        ),
        (["--out", "/proc/cpod-cannot-write-here"], "cannot write results there"),
        (["--chunk-size", "0"], "--chunk-size must be >= 1"),
        (["--out", "A_FILE"], "cannot write results there"),
        (["--executor", "threads"], "--executor must be one of thread, process, dask"),
        (["--address", "tcp://127.0.0.1:8786"], "--address needs --executor dask"),
    ],
)
def test_cli_flag_errors(tmp_path, flags, words):
    path = config_from(GOOD, tmp_path)
    (tmp_path / "a-file").write_text("not a folder")
    flags = [str(tmp_path / "a-file") if f == "A_FILE" else f for f in flags]
    run = subprocess.run(
        [sys.executable, "-m", "cpod", "sweep", str(path), *flags], capture_output=True, text=True
    )
    assert run.returncode == 2 and words in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


def test_defaults_are_filled_in_and_the_hash_is_of_the_content():
    config = parse_config(yaml.safe_load(GOOD), "a.yaml")
    assert config.model == {"toe_to_rolling": False, "fall_height": 0.05, "t_max": 5.0}
    assert config.solver == {"integrator": "fast", "rtol": 1e-10, "atol": 1e-12}
    assert config.params == {"mass": 1.5, "r0": 0.19, "EI": 2.7859, "g": 9.81}
    same = parse_config(yaml.safe_load(GOOD.replace("name: demo", "name: other")), "b.yaml")
    assert same.hash == config.hash  # where results go is not what they are
    other = parse_config(yaml.safe_load(GOOD + "params: {EI: 3.0}\n"), "a.yaml")
    assert other.hash != config.hash


def test_grid_is_the_cartesian_product_in_config_order():
    config = parse_config(yaml.safe_load(GOOD + "  mass: [1.0, 2.0]\n"), "a.yaml")
    inputs = expand_inputs(config)
    assert inputs.shape == (3 * 2 * 3 * 2, 7)
    # the first axis varies slowest, the last fastest
    assert list(inputs[:4, 0]) == [0.19] * 4
    assert list(inputs[:2, 3]) == [1.0, 2.0]
    assert list(inputs[:6:2, 2]) == [-45.0, 0.0, 45.0]
    np.testing.assert_allclose(np.unique(inputs[:, 0]), [0.19, 0.285, 0.38])


def test_scale_uses_each_grid_points_r0():
    config = parse_config(
        yaml.safe_load(
            "grid: {height: {start: 2, stop: 2, num: 1, scale: r0}, speed: [1], angle: [5], "
            "r0: [0.1, 0.2]}"
        ),
        "a.yaml",
    )
    inputs = expand_inputs(config)
    np.testing.assert_allclose(inputs[:, 0], [0.2, 0.4])
    np.testing.assert_allclose(inputs[:, 4], [0.1, 0.2])


@pytest.mark.parametrize("method", ["random", "lhs", "sobol"])
def test_samples_are_reproducible_and_in_range(method):
    text = (
        f"sample: {{method: {method}, n: 64, seed: 3, ranges: {{height: {{start: 1, "
        "stop: 2, scale: r0}, speed: [-1, 1], angle: [-45, 45], EI: [1, 5]}}"
    )
    a = expand_inputs(parse_config(yaml.safe_load(text), "a.yaml"))
    b = expand_inputs(parse_config(yaml.safe_load(text), "a.yaml"))
    assert np.array_equal(a, b)
    assert np.all((a[:, 0] >= 0.19) & (a[:, 0] <= 0.38))
    assert np.all((a[:, 5] >= 1) & (a[:, 5] <= 5))
    c = expand_inputs(parse_config(yaml.safe_load(text.replace("seed: 3", "seed: 4")), "a"))
    assert not np.array_equal(a, c)


def test_an_axis_overrides_its_params_value():
    # issue #3's own example gives mass in params and as a grid axis: the axis wins
    config = parse_config(
        yaml.safe_load(GOOD + "  mass: [1.5, 3.0]\nparams: {mass: 1.5, EI: 3}"), "a"
    )
    inputs = expand_inputs(config)
    assert sorted(set(inputs[:, 3])) == [1.5, 3.0] and set(inputs[:, 5]) == {3.0}
    assert "mass" not in config.params


def test_points_with_their_own_params():
    config = parse_config(
        yaml.safe_load(
            "points: [{height: 0.36, speed: 0.7, angle: 35}, {height: 0.4, speed: 0, angle: 5, "
            "mass: 3}]"
        ),
        "a.yaml",
    )
    inputs = expand_inputs(config)
    assert inputs[:, 3].tolist() == [1.5, 3.0]
    assert inputs[0, :3].tolist() == [0.36, 0.7, 35.0]
