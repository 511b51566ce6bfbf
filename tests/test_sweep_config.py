"""Sweep config validation: every problem is one line naming the file and the key;
a config's strides, whole or chunk by chunk."""

import json
import math
import os
import subprocess
import sys
import textwrap
import time
import tracemalloc

import numpy as np
import pytest
import yaml

from cpod.cli import main
from cpod.config_file import MAX_FILE_BYTES
from cpod.sweep import initial_conditions
from cpod.sweep.config import ConfigError, load_config, parse_config, stride_options
from cpod.sweep.initial_conditions import (
    INPUT_COLUMNS,
    N_INPUT,
    chunk_inputs,
    count_strides,
    expand_inputs,
    input_columns,
)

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
    (GOOD + "params: {damping: -1}\n", "params.damping", "must be >= 0"),
    (GOOD + "params: {hip_torque: .inf}\n", "params.hip_torque", "must be finite"),
    (GOOD + "params: {leg_length: 0.4}\n", "params.leg_length", "is a parameter of SLIP"),
    (GOOD + "model: {kind: slip}\nparams: {r0: 0.2}\n", "params.r0", "of the C-Pod"),
    (GOOD + "model: {kind: hopper}\n", "model.kind", "must be one of cpod, slip"),
    (GOOD + "model: {touchdown_angle: hip}\n", "model.touchdown_angle", "leg, virtual_leg"),
    (GOOD + "model: {kind: slip, toe_to_rolling: true}\n", "model.toe_to_rolling", "C-Pod"),
    (GOOD.replace("speed:", "stiffness: [300]\n  speed:"), "grid.stiffness", "of SLIP"),
    (GOOD + "model: {kind: slip}\n", "grid.height.scale", "must be one of leg_length"),
    (GOOD.replace("speed:", "damping: [1, -2]\n  speed:"), "grid.damping", "must be >= 0"),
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
    (GOOD + "params: {mass: 1, mass: 2}\n", "params.mass", "duplicate key 'mass'"),
    ("grid:\n  height: [1]\n  height: [2]\n", "grid.height", "line 3, column 3: duplicate key"),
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
    ("points: [{height: 0.4, speed: 0, angle: 5, mass: 0}]\n", "points[0].mass", "mass must be"),
    ("points: [{height: 0.4, speed: 0, angle: 90}]\n", "points[0].angle", "within (-90, 90)"),
    ("points: [{height: -0.4, speed: 0, angle: 5}]\n", "points[0].height", "height must be > 0"),
]

GRID = "grid: {height: [0.3], speed: [0], angle: [5]}\n"
SAMPLE = "sample: {method: lhs, n: 5, ranges: {height: [0.2, 0.3], speed: [0, 1], angle: [0, 1]}}\n"
BIG = "1" + "0" * 400  # 10**400: an int beyond float range
# Values that are numbers as written but not once spaced, scaled or combined.
NOT_FINITE = [
    (GRID.replace("[0]", "[.nan]"), "grid.speed[0]", "must be finite, got nan"),
    (GRID.replace("[0]", "[-.inf]"), "grid.speed[0]", "must be finite, got -inf"),
    (GRID + "params: {mass: .nan}\n", "params.mass", "must be finite"),
    (GRID + f"params: {{mass: {BIG}}}\n", "params.mass", "must be finite"),
    (GRID.replace("[0.3]", f"[{BIG}]"), "grid.height[0]", "must be finite"),
    (GRID.replace("[0]", "{start: 1e400, stop: 1, num: 2}"), "grid.speed.start", "finite"),
    (GRID + "model: {t_max: .inf}\n", "model.t_max", "must be finite"),
    (SAMPLE.replace("seed", "x").replace("n: 5", f"n: 5, seed: {BIG}"), "sample.seed", "<="),
    (SAMPLE.replace("n: 5", f"n: {BIG}"), "sample.n", "more than one sweep holds"),
    (GRID.replace("[0]", f"{{start: 0, stop: 1, num: {BIG}}}"), "grid.speed.num", "more than"),
    # np.linspace(-1e308, 1e308) is nan and inf
    (GRID.replace("[0]", "{start: -1e308, stop: 1e308, num: 3}"), "grid.speed", "too far apart"),
    (GRID.replace("[0]", "{start: -1e308, stop: 1e308, step: 1e300}"), "grid.speed", "too far"),
    (SAMPLE.replace("[0, 1]", "[-1e308, 1e308]", 1), "sample.ranges.speed", "too far apart"),
    (GRID.replace("[0]", "{start: 0, stop: 1, step: 1.0e-320}"), "grid.speed.step", "more than"),
    # scaled by the largest (or the smallest) r0 of an axis
    (
        "grid: {height: {start: 1e10, stop: 1e10, num: 1, scale: r0}, speed: [0], angle: [5], "
        "r0: [0.1, 1e300]}\n",
        "grid.height",
        "height must be finite, got inf m once scaled by r0",
    ),
    (
        "grid: {height: {start: 1e-200, stop: 2e-200, num: 2, scale: r0}, speed: [0], "
        "angle: [5], r0: [1e-200, 1]}\n",
        "grid.height",
        "height must be > 0, got 0.0 m once scaled by r0",
    ),
    (
        "grid: {height: [0.3], speed: {start: -1e300, stop: 1e300, num: 2, scale: r0}, "
        "angle: [5], r0: [0.1, 1e10]}\n",
        "grid.speed",
        "speed must be finite, got -inf m/s once scaled by r0",
    ),
    (
        "sample: {method: random, n: 4, ranges: {height: {start: 1e300, stop: 1e300, scale: r0}, "
        "speed: [0, 1], angle: [0, 1], r0: [1e10, 1e10]}}\n",
        "sample.ranges.height",
        "height must be finite",
    ),
    # the energy of the fastest, highest, heaviest stride (or the slowest, lowest, lightest)
    (GRID.replace("[0]", "[0, 1e200]"), "grid", "E0 = m (v^2/2 + g h) of a stride must be"),
    (GRID + "params: {mass: 1e300, g: 1e10}\n", "grid", "got inf J"),
    (GRID.replace("[0.3]", "[1e-300]").replace("}", ", mass: [1, 1e-300]}"), "grid", "0.0 J"),
    (SAMPLE.replace("[0, 1]", "[1e200, 2e200]", 1), "sample.ranges", "got inf J"),
    (
        "points: [{height: 0.3, speed: 0, angle: 5}, {height: 0.3, speed: 1e300, angle: 5}]\n",
        "points[1]",
        "got inf J",
    ),
]

# Any YAML shape, however hostile, is one line naming the file (and the key).
LAUGHS = 'a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]\n' + "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
)
HOSTILE = [
    ("? [a, b]\n: 1\n", "", "keys must be names, got a list"),
    ("{? {a: 1} : 1}\n", "", "keys must be names, got a mapping"),
    ("1: x\n", "", "keys must be names, got '1'"),
    ("~: x\n", "", "keys must be names, got '~'"),
    ("null: x\n", "", "keys must be names, got 'null'"),
    (GRID + "params: {true: 1}\n", "params", "keys must be names, got 'true'"),
    (GRID + "params: {yes: 1}\n", "params", "keys must be names, got 'yes'"),
    (GRID.replace("angle", "2.5"), "grid", "keys must be names, got '2.5'"),
    (GRID + "params: {<<: {mass: 2}}\n", "params", "merge keys (<<) are not supported"),
    ("m: &m {mass: 2}\nparams:\n  <<: *m\n" + GRID, "params", "merge keys"),
    (LAUGHS, "g", "holds more than 1,000,000 values"),
    ("a: &a [*a]\n", "a[0]", "an alias refers to a part that holds it"),
    ("a: &a {b: *a}\n", "a.b", "an alias refers to a part that holds it"),
    ("name: !!python/object/apply:os.system [ls]\n" + GRID, "name", "tag '!!python/object"),
    (GRID + "name: !!binary aGVsbG8=\n", "name", "YAML tag '!!binary' is not supported"),
    (GRID + "params: !!set {mass}\n", "params", "YAML tag '!!set' is not supported"),
    (GRID + "name: !mine x\n", "name", "YAML tag '!mine' is not supported"),
    (GRID + "name: 2020-01-01\n", "name", "reads as a date: quote it if it is text"),
    ("a: " + "[" * 40 + "]" * 40 + "\n", "a" + "[0]" * 32, "nested more than 32 levels"),
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", "", "YAML syntax error"),
    ("a: " + "- " * 5000 + "x\n", "", "YAML syntax error"),
    (GRID + f"params: {{mass: {'9' * 5000}}}\n", "params.mass", "more than 1000 digits"),
    (GRID + "params: {mass: !!int abc}\n", "", "cannot be parsed"),
    ("a: 1\n---\nb: 2\n", "", "YAML syntax error"),
    ("name: \x00\n", "", "YAML syntax error"),
    ('"a\\nb": 1\n' + GRID, "a\nb", "unknown key"),  # shown as a\nb: still one line
    ('"' + "k" * 500 + '": 1\n' + GRID, "k" * 500, "unknown key"),
]


@pytest.mark.parametrize(
    "text, key, words",
    NOT_FINITE + HOSTILE,
    ids=[f"{i}-{c[1][:20] or c[2][:20]}" for i, c in enumerate(NOT_FINITE + HOSTILE)],
)
def test_values_and_yaml_shapes_are_one_clear_line(tmp_path, text, key, words):
    path = config_from(text, tmp_path)
    started = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert time.perf_counter() - started < 5
    assert message.startswith(f"{path}: ") and "\n" not in message and len(message) < 400
    assert info.value.key == key
    assert words in message


def test_what_is_not_a_regular_config_file(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer
    (tmp_path / "to-zero.yaml").symlink_to("/dev/zero")
    with open(tmp_path / "huge.yaml", "wb") as file:
        file.truncate(MAX_FILE_BYTES + 1)
    (tmp_path / "latin1.yaml").write_bytes(b"name: caf\xe9\n")
    for name, words in [
        ("fifo.yaml", "is not a regular file"),
        ("to-zero.yaml", "is not a regular file"),
        ("huge.yaml", f"is {MAX_FILE_BYTES + 1:,} bytes, more than a config may be"),
        ("latin1.yaml", "cannot be read: not UTF-8 text"),
        ("nope.yaml", "no such file"),
    ]:
        with pytest.raises(ConfigError) as info:
            load_config(tmp_path / name)
        assert str(info.value).startswith(f"{tmp_path / name}: {words}")
    with pytest.raises(ConfigError, match="is a folder"):
        load_config(tmp_path)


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


def test_a_slip_config_runs_on_slips_parameters_with_leg_length_scaling():
    text = GOOD.replace("scale: r0", "scale: leg_length") + "model: {kind: slip}\n"
    text = text.replace("speed:", "stiffness: [200, 400]\n  speed:")
    config = parse_config(yaml.safe_load(text + "params: {leg_length: 0.5}\n"), "s.yaml")
    assert config.kind == "slip"
    assert set(config.params) == {"mass", "leg_length", "g", "damping", "hip_torque", "friction"}
    rows = expand_inputs(config)
    names = input_columns("slip")
    assert set(rows[:, names.index("height")]) == {0.5, 0.75, 1.0}  # in units of the leg
    assert set(rows[:, names.index("stiffness")]) == {200.0, 400.0}
    assert stride_options(config).model == "slip"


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


def test_cli_reports_a_bad_config_with_exit_code_2(tmp_path):
    # the one test of the real command: its stderr is the one line, its exit code 2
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
def test_cli_flag_errors(tmp_path, capsys, flags, words):
    path = config_from(GOOD, tmp_path)
    (tmp_path / "a-file").write_text("not a folder")
    flags = [str(tmp_path / "a-file") if f == "A_FILE" else f for f in flags]
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", str(path), *flags])
    stderr = capsys.readouterr().err
    assert exit_info.value.code == 2 and words in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_defaults_are_filled_in_and_the_hash_is_of_the_content():
    config = parse_config(yaml.safe_load(GOOD), "a.yaml")
    assert config.model == {
        "kind": "cpod",
        "toe_to_rolling": False,
        "touchdown_angle": "leg",
        "fall_height": 0.05,
        "t_max": 5.0,
    }
    assert config.solver == {"integrator": "fast", "rtol": 1e-10, "atol": 1e-12}
    assert config.params == {
        "mass": 1.5,
        "r0": 0.19,
        "EI": 2.7859,
        "g": 9.81,
        "damping": 0.0,
        "hip_torque": 0.0,
        "friction": math.inf,
    }
    same = parse_config(yaml.safe_load(GOOD.replace("name: demo", "name: other")), "b.yaml")
    assert same.hash == config.hash  # where results go is not what they are
    other = parse_config(yaml.safe_load(GOOD + "params: {EI: 3.0}\n"), "a.yaml")
    assert other.hash != config.hash


def test_a_config_without_model_or_solver_runs_with_the_stride_options_defaults():
    import dataclasses
    import inspect

    from cpod.sim.options import StrideOptions
    from cpod.sim.stride import simulate_stride

    assert stride_options(parse_config(yaml.safe_load(GOOD), "a.yaml")) == StrideOptions()
    # simulate_stride's keywords take the same defaults (one place: StrideOptions)
    keywords = inspect.signature(simulate_stride).parameters
    for option in dataclasses.fields(StrideOptions):
        if option.name in keywords:
            assert keywords[option.name].default == option.default, option.name


def test_grid_is_the_cartesian_product_in_config_order():
    config = parse_config(yaml.safe_load(GOOD + "  mass: [1.0, 2.0]\n"), "a.yaml")
    inputs = expand_inputs(config)
    assert inputs.shape == (3 * 2 * 3 * 2, N_INPUT)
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
    # mass given both in params and as a grid axis: the axis wins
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


CHUNKED = [
    # scaled axes, a parameter axis that scales them, spaced by num and by step, a list
    "grid: {height: {start: 1, stop: 2, num: 4, scale: r0}, r0: [0.1, 0.19, 0.3], "
    "speed: {start: -1, stop: 1, num: 5, scale: r0}, angle: {start: -45, stop: 45, step: 30}, "
    "mass: [1, 2.5]}",
    "grid: {angle: [5], speed: [0.5], height: {start: 0.2, stop: 0.4, num: 7}, EI: [1, 2, 3]}",
    "sample: {method: sobol, n: 37, seed: 2, ranges: {height: {start: 1, stop: 2, scale: r0}, "
    "speed: {start: -1, stop: 1, scale: r0}, angle: [-45, 45], r0: [0.1, 0.3], g: [9, 10]}}",
    "sample: {method: random, n: 20, ranges: {angle: [0, 5], speed: [0, 1], height: [0.2, 0.3]}}",
    "points: [{height: 0.36, speed: 0.7, angle: 35}, {height: 0.4, speed: 0, angle: 5, mass: 3}, "
    "{height: 0.3, speed: -1, angle: -5, r0: 0.2, EI: 2}]",
]


@pytest.mark.parametrize("text", CHUNKED, ids=lambda t: t.split(":")[0] + str(len(t)))
def test_chunks_are_the_rows_of_the_whole_expansion_bit_for_bit(text):
    whole = expand_inputs(parse_config(yaml.safe_load(text), "a.yaml"))
    config = parse_config(yaml.safe_load(text), "a.yaml")  # chunks of a config never expanded
    n = count_strides(config)
    assert whole.shape == (n, N_INPUT) and whole.dtype == np.float64
    bounds = sorted({0, 1, 2, n // 3, n // 2, n - 1, n})
    for start, stop in [(a, b) for a in bounds for b in bounds if a <= b]:
        chunk = chunk_inputs(config, start, stop)
        assert chunk.dtype == np.float64 and chunk.shape == (stop - start, N_INPUT)
        assert chunk.flags.c_contiguous and chunk.flags.writeable
        assert chunk.tobytes() == whole[start:stop].tobytes()
    chunk = chunk_inputs(config, 0, n)
    chunk[:] = -1.0  # a worker's chunk is its own copy
    assert chunk_inputs(config, 0, n).tobytes() == whole.tobytes()
    with pytest.raises(IndexError):
        chunk_inputs(config, 0, n + 1)


def test_chunk_rows_follow_the_grid_in_c_order():
    text = CHUNKED[0]
    config = parse_config(yaml.safe_load(text), "a.yaml")
    grid = config.resolved["grid"]
    axes = [
        np.asarray(a["values"]) if "values" in a else np.linspace(a["start"], a["stop"], a["num"])
        for a in grid.values()
    ]
    mesh = [m.ravel() for m in np.meshgrid(*axes, indexing="ij")]
    rows = chunk_inputs(config, 0, count_strides(config))
    by_name = dict(zip(grid, mesh, strict=True))
    r0 = by_name["r0"]
    assert np.array_equal(rows[:, INPUT_COLUMNS.index("height")], by_name["height"] * r0)
    assert np.array_equal(rows[:, INPUT_COLUMNS.index("speed")], by_name["speed"] * r0)
    for name in ("angle", "mass", "r0"):
        assert np.array_equal(rows[:, INPUT_COLUMNS.index(name)], by_name[name])
    assert set(rows[:, INPUT_COLUMNS.index("EI")]) == {config.params["EI"]}


def test_a_grid_of_1e8_strides_loads_and_chunks_without_being_built(tmp_path):
    path = config_from(
        "grid: {height: {start: 1, stop: 2, num: 1000, scale: r0}, "
        "speed: {start: -1, stop: 1, num: 1000, scale: r0}, angle: {start: -45, stop: 45, "
        "num: 100}}\n",
        tmp_path,
    )
    tracemalloc.start()
    try:
        config = load_config(path)
        n = count_strides(config)
        last = chunk_inputs(config, n - 3, n)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert n == 10**8 and peak < 50e6
    assert last[:, :2].tolist() == [[2 * 0.19, 0.19]] * 3  # the last height and speed
    assert np.array_equal(last[:, 2], np.linspace(-45, 45, 100)[-3:])


def test_an_expansion_that_would_not_fit_in_memory_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(initial_conditions, "available_memory", lambda: 10_000_000)
    sample = SAMPLE.replace("n: 5", "n: 1000000")
    with pytest.raises(ConfigError) as info:
        load_config(config_from(sample, tmp_path))
    assert info.value.key == "sample.n"
    assert "1,000,000 sampled strides need about 0.1 GB of memory, more than the 10.0 MB" in (
        str(info.value)
    )
    spaced = GRID.replace("[0]", "{start: 0, stop: 1, num: 1000000}")
    with pytest.raises(ConfigError) as info:
        load_config(config_from(spaced, tmp_path))
    assert info.value.key == "grid.speed.num" and "of memory" in str(info.value)
    # what fits is loaded, and where the memory cannot be told nothing is refused
    assert count_strides(load_config(config_from(SAMPLE, tmp_path))) == 5
    monkeypatch.setattr(initial_conditions, "available_memory", lambda: None)
    assert count_strides(load_config(config_from(spaced, tmp_path))) == 10**6


def test_available_memory_is_a_positive_number_of_bytes():
    available = initial_conditions.available_memory()
    assert available is None or available > 0


def test_config_errors_are_value_errors():
    with pytest.raises(ValueError, match=r"^a\.yaml: sample\.n: must be >= 1, got 0$"):
        parse_config(yaml.safe_load(SAMPLE.replace("n: 5", "n: 0")), "a.yaml")


def _modules_after(code: str, names: set[str]) -> list[str]:
    """Which of ``names`` are imported after running ``code`` in a fresh interpreter."""
    probe = f"import json, sys; {code}; print(json.dumps(sorted({names!r} & set(sys.modules))))"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=root
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_sweep_config_is_read_without_the_compiled_runs_or_scipy():
    """Its model, params and solver are read by cpod.gait.stride_config, which must not
    import the rest of cpod.gait (the compiled runs, scipy's root finders).  (The
    model's module is imported: its parameter class lives beside its compiled face.)"""
    code = "from cpod.sweep.config import load_config; load_config('configs/quick.yaml')"
    unwanted = {"cpod.sim.run_kernel", "cpod.gait.periodic", "scipy.optimize"}
    assert _modules_after(code, unwanted) == []


def test_a_gaits_config_is_read_without_the_sweep_layer():
    code = (
        "from cpod.gait.config import load_gaits_config; "
        "load_gaits_config('configs/gaits-cpod-damped.yaml')"
    )
    assert _modules_after(code, {"cpod.sweep", "cpod.report"}) == []
