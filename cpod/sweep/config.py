"""Sweep configs (YAML): schema, defaults and validation.

Every problem is reported before anything runs, as one ConfigError naming the file,
the key (a dotted path such as ``grid.height.num``) and what is wrong with it.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cpod.params import PARAM_NAMES, Params
from cpod.sim.options import INTEGRATORS

IC_NAMES = ("height", "speed", "angle")
AXIS_NAMES = IC_NAMES + PARAM_NAMES
SAMPLE_METHODS = ("random", "lhs", "sobol")
SCALES = ("r0",)
SCALED_NAMES = ("height", "speed")  # lengths and speeds, in units of r0 (and r0 per s)
TOP_KEYS = ("name", "params", "model", "solver", "grid", "sample", "points")
MODEL_DEFAULTS = {"toe_to_rolling": False, "fall_height": 0.05, "t_max": 5.0}
SOLVER_DEFAULTS = {"integrator": "fast", "rtol": 1.0e-10, "atol": 1.0e-12}
PARAM_DEFAULTS = Params().as_dict()


# libyaml's parser when PyYAML has it (a long points: list loads ~10x faster).
_BASE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
# A sweep holds its inputs in memory (56 bytes a stride): beyond this, split it.
MAX_STRIDES = 100_000_000
_NAME = re.compile(r"^[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,99}$")
_FLOAT_TEXT = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


class _DuplicateKey(yaml.MarkedYAMLError):
    pass


class _Loader(_BASE_LOADER):  # type: ignore[misc, valid-type]
    """Safe loading that refuses a key given twice in one mapping (PyYAML would
    silently keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str) and key in seen:
                raise _DuplicateKey(
                    problem=f"duplicate key {key!r}", problem_mark=key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


class ConfigError(ValueError):
    """A config that cannot be run: ``str()`` is the one line to show the user."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{source}: {key}: {problem}" if key else f"{source}: {problem}")


@dataclass(frozen=True)
class SweepConfig:
    """A validated config. ``resolved`` is the config with every default filled in,
    in canonical form: what the hash is taken of and what manifest.json records."""

    source: str
    name: str
    resolved: dict[str, Any]
    # the expanded strides, built once (validation needs them, and so does the run)
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def params(self) -> dict[str, float]:
        return self.resolved["params"]

    @property
    def model(self) -> dict[str, Any]:
        return self.resolved["model"]

    @property
    def solver(self) -> dict[str, Any]:
        return self.resolved["solver"]

    @property
    def hash(self) -> str:
        """SHA-256 of the resolved config (name excluded: it only says where to write).

        Mappings are hashed with sorted keys, except the grid's axes and the sample's
        ranges, whose order decides the order of the rows (or which sampled column
        feeds which variable): they are hashed as ordered lists."""
        body = {k: v for k, v in self.resolved.items() if k != "name"}
        if "grid" in body:
            body["grid"] = [[name, axis] for name, axis in body["grid"].items()]
        if "sample" in body:
            ranges = body["sample"]["ranges"]
            body["sample"] = {**body["sample"], "ranges": [[k, v] for k, v in ranges.items()]}
        text = json.dumps(body, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


class _Checker:
    """Validation helpers that know the file they report against."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.source, key, problem)

    def mapping(self, key: str, value: Any, allowed: tuple[str, ...] | None) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a mapping, got {_shown(value)}")
        for k in value:
            if not isinstance(k, str):
                raise self.fail(key, f"keys must be names, got {k!r}")
            if allowed is not None and k not in allowed:
                raise self.fail(
                    _join(key, k), f"unknown key (expected one of {', '.join(allowed)})"
                )
        return value

    def number(self, key: str, value: Any) -> float:
        if isinstance(value, str) and _FLOAT_TEXT.match(value.strip()):
            value = float(value)  # YAML 1.1 reads 1e-8 (no dot) as text
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {_shown(value)}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(key, f"must be finite, got {value!r}")
        return number

    def positive(self, key: str, value: Any) -> float:
        number = self.number(key, value)
        if number <= 0.0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        return number

    def whole(self, key: str, value: Any, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be a whole number, got {_shown(value)}")
        if value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {_shown(value)}")
        return value

    def choice(self, key: str, value: Any, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}, got {_shown(value)}")
        return value

    def physical(self, key: str, name: str, value: float) -> float:
        """Range check of one initial condition or parameter value, in SI units."""
        if name in PARAM_NAMES or name == "height":
            if value <= 0.0:
                raise self.fail(key, f"{name} must be > 0, got {value!r}")
        elif name == "angle" and not -90.0 < value < 90.0:
            raise self.fail(key, f"angle must be within (-90, 90) degrees, got {value!r}")
        return value


def _join(key: str, sub: str | int) -> str:
    if isinstance(sub, int):
        return f"{key}[{sub}]"
    return f"{key}.{sub}" if key else sub


def _shown(value: Any) -> str:
    if isinstance(value, dict | list):
        return f"a {'mapping' if isinstance(value, dict) else 'list'}"
    return repr(value)


def _read_yaml(path: Path) -> dict:
    source = str(path)
    if not path.exists():
        raise ConfigError(source, "", "no such file")
    if path.is_dir():
        raise ConfigError(source, "", "is a folder, not a config file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(source, "", f"cannot be read: {error}") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        kind = "" if isinstance(error, _DuplicateKey) else "YAML syntax error: "
        raise ConfigError(source, "", f"{where}{kind}{problem}") from None
    if data is None:
        raise ConfigError(source, "", "is empty")
    if not isinstance(data, dict):
        raise ConfigError(source, "", f"must hold a mapping of sections, got {_shown(data)}")
    return data


def _scale(check: _Checker, key: str, name: str, scale: Any) -> str | None:
    if scale is None:
        return None
    check.choice(_join(key, "scale"), scale, SCALES)
    if name not in SCALED_NAMES:
        raise check.fail(_join(key, "scale"), f"only {' and '.join(SCALED_NAMES)} can be scaled")
    return scale


def _axis(check: _Checker, key: str, name: str, spec: Any) -> dict:
    """One grid axis in canonical form: {"values": [...]} or {"start", "stop", "num"},
    plus "scale" (null or "r0")."""
    if isinstance(spec, list):
        if not spec:
            raise check.fail(key, "must list at least one value")
        return {
            "values": [check.number(_join(key, i), v) for i, v in enumerate(spec)],
            "scale": None,
        }
    if isinstance(spec, bool | int | float):
        return {"values": [check.number(key, spec)], "scale": None}
    if not isinstance(spec, dict):
        raise check.fail(
            key,
            f"must be a list of values, a number or {{start, stop, num or step}}, "
            f"got {_shown(spec)}",
        )
    check.mapping(key, spec, ("start", "stop", "num", "step", "scale"))
    for needed in ("start", "stop"):
        if needed not in spec:
            raise check.fail(_join(key, needed), "missing")
    start = check.number(_join(key, "start"), spec["start"])
    stop = check.number(_join(key, "stop"), spec["stop"])
    scale = _scale(check, key, name, spec.get("scale"))
    if ("num" in spec) == ("step" in spec):
        raise check.fail(key, "give exactly one of num or step")
    if "num" in spec:
        num = check.whole(_join(key, "num"), spec["num"], 1)
        _count(check, _join(key, "num"), num, "values")
        if num == 1 and start != stop:
            raise check.fail(_join(key, "num"), "is 1 but start != stop (give a list instead)")
    else:
        step = check.positive(_join(key, "step"), spec["step"])
        if stop < start:
            raise check.fail(_join(key, "stop"), f"must be >= start with step, got {stop!r}")
        steps = (stop - start) / step
        if not steps < MAX_STRIDES:
            raise check.fail(_join(key, "step"), f"gives more than {MAX_STRIDES:,} values")
        num = int(math.floor(steps * (1 + 1e-12) + 1e-9)) + 1
        stop = start + (num - 1) * step
    return {"start": start, "stop": stop, "num": num, "scale": scale}


def _grid(check: _Checker, grid: Any) -> dict:
    check.mapping("grid", grid, AXIS_NAMES)
    for name in IC_NAMES:
        if name not in grid:
            raise check.fail(_join("grid", name), "missing: a grid needs height, speed and angle")
    axes = {}
    total = 1
    for name, spec in grid.items():
        axes[name] = _axis(check, _join("grid", name), name, spec)  # overrides params
        total *= len(axes[name]["values"]) if "values" in axes[name] else axes[name]["num"]
    _count(check, "grid", total)
    return axes


def _sample(check: _Checker, sample: Any) -> dict:
    check.mapping("sample", sample, ("method", "n", "seed", "ranges"))
    for needed in ("method", "n", "ranges"):
        if needed not in sample:
            raise check.fail(_join("sample", needed), "missing")
    method = check.choice("sample.method", sample["method"], SAMPLE_METHODS)
    n = _count(check, "sample.n", check.whole("sample.n", sample["n"], 1))
    seed = check.whole("sample.seed", sample.get("seed", 0), 0)
    ranges = check.mapping("sample.ranges", sample["ranges"], AXIS_NAMES)
    for name in IC_NAMES:
        if name not in ranges:
            raise check.fail(
                _join("sample.ranges", name), "missing: sample height, speed and angle"
            )
    resolved = {}
    for name, spec in ranges.items():
        key = _join("sample.ranges", name)
        scale = None  # a sampled parameter overrides its params value
        if isinstance(spec, dict):
            check.mapping(key, spec, ("start", "stop", "scale"))
            for needed in ("start", "stop"):
                if needed not in spec:
                    raise check.fail(_join(key, needed), "missing")
            low, high = spec["start"], spec["stop"]
            scale = _scale(check, key, name, spec.get("scale"))
        elif isinstance(spec, list) and len(spec) == 2:
            low, high = spec
        else:
            raise check.fail(key, "must be [low, high] or {start, stop, scale}")
        low, high = check.number(key, low), check.number(key, high)
        if high < low:
            raise check.fail(key, f"high end {high!r} is below the low end {low!r}")
        resolved[name] = {"start": low, "stop": high, "scale": scale}
    return {"method": method, "n": n, "seed": seed, "ranges": resolved}


def _points(check: _Checker, points: Any) -> list[dict]:
    if not isinstance(points, list) or not points:
        raise check.fail("points", "must be a non-empty list of {height, speed, angle} mappings")
    resolved = []
    for i, point in enumerate(points):
        key = _join("points", i)
        check.mapping(key, point, AXIS_NAMES)
        row = {}
        for name in IC_NAMES:
            if name not in point:
                raise check.fail(_join(key, name), "missing")
        for name, value in point.items():
            row[name] = check.physical(
                _join(key, name), name, check.number(_join(key, name), value)
            )
        resolved.append(row)
    return resolved


def _section(check: _Checker, data: dict, key: str, allowed: tuple[str, ...]) -> dict:
    """An optional section: absent or empty (null) means the defaults."""
    value = data.get(key)
    return {} if value is None else check.mapping(key, value, allowed)


def _count(check: _Checker, key: str, count: int, what: str = "strides") -> int:
    if count > MAX_STRIDES:
        raise check.fail(
            key, f"{count:,} {what} is more than one sweep holds ({MAX_STRIDES:,}): split it"
        )
    return count


def parse_config(data: Any, source: str, default_name: str = "sweep") -> SweepConfig:
    """Validate a config's data (as loaded from YAML) into a SweepConfig."""
    check = _Checker(source)
    check.mapping("", data, TOP_KEYS)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not _NAME.match(name):
        raise check.fail(
            "name",
            "must be a plain folder name (up to 100 letters, digits and . _ + -), "
            f"got {_shown(name)}",
        )
    given_params = _section(check, data, "params", PARAM_NAMES)
    params = {k: check.positive(_join("params", k), v) for k, v in given_params.items()}
    model = dict(MODEL_DEFAULTS)
    for k, v in _section(check, data, "model", tuple(MODEL_DEFAULTS)).items():
        key = _join("model", k)
        model[k] = check.boolean(key, v) if k == "toe_to_rolling" else check.positive(key, v)
    solver = dict(SOLVER_DEFAULTS)
    for k, v in _section(check, data, "solver", tuple(SOLVER_DEFAULTS)).items():
        key = _join("solver", k)
        solver[k] = (
            check.choice(key, v, INTEGRATORS) if k == "integrator" else check.positive(key, v)
        )
    given = [k for k in ("grid", "sample", "points") if k in data]
    if len(given) != 1:
        problem = (
            "no initial conditions: give one of grid, sample or points"
            if not given
            else f"give only one of grid, sample or points, not {' and '.join(given)}"
        )
        raise check.fail(given[1] if len(given) > 1 else "", problem)
    resolved: dict[str, Any] = {
        "name": name,
        # params that are axes (or sampled, or set per point) are resolved per stride
        "params": {**{k: v for k, v in PARAM_DEFAULTS.items()}, **params},
        "model": model,
        "solver": solver,
    }
    kind = given[0]
    if kind == "grid":
        resolved["grid"] = _grid(check, data["grid"])
        for axis in resolved["grid"]:
            resolved["params"].pop(axis, None)
    elif kind == "sample":
        resolved["sample"] = _sample(check, data["sample"])
        for axis in resolved["sample"]["ranges"]:
            resolved["params"].pop(axis, None)
    else:
        resolved["points"] = _points(check, data["points"])
    config = SweepConfig(source=source, name=name, resolved=resolved)
    from cpod.sweep.points import check_points  # range checks need the expanded values

    check_points(config)
    return config


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config file (ConfigError on any problem)."""
    path = Path(path)
    return parse_config(_read_yaml(path), str(path), default_name=path.stem)
