"""Sweep configs (YAML): schema, defaults and validation. Every problem, in the YAML
(cpod.config_file), the values as written (here) or as the strides receive them
(initial_conditions), is one ConfigError naming the file and key (``grid.height.num``)."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cpod.config_file import (
    ConfigError,
    Refused,
    checked_choice,
    checked_mapping,
    checked_name,
    checked_number,
    checked_whole,
    join_key,
    read_sections,
    shown_value,
)
from cpod.gait.stride_config import checked_names, options_from, resolve_stride_sections
from cpod.models import MODEL_NAMES, model_module
from cpod.params import UNBOUNDED_NAMES
from cpod.sim.options import StrideOptions

IC_NAMES = ("height", "speed", "angle")
SAMPLE_METHODS = ("random", "lhs", "sobol")
SCALES = {kind: model_module(kind).SCALE_FIELD for kind in MODEL_NAMES}  # each's length unit
SCALED_NAMES = ("height", "speed")  # lengths and speeds, in units of r0 (and r0 per s)
TOP_KEYS = ("name", "params", "model", "solver", "run", "grid", "sample", "points")
MAX_STRIDES = 100_000_000  # a sweep's results are one table: beyond this, split the sweep
MAX_SEED = 2**64 - 1


@dataclass(frozen=True)
class SweepConfig:
    """A validated config; ``resolved``: canonical, defaults filled in (hashed, recorded)."""

    source: str
    name: str
    resolved: dict[str, Any]
    # arrays built from ``resolved`` once, read-only (cpod.sweep.initial_conditions)
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def params(self) -> dict[str, float]:
        return self.resolved["params"]

    @property
    def model(self) -> dict[str, Any]:
        return self.resolved["model"]

    @property
    def kind(self) -> str:
        """The model: 'cpod' or 'slip'."""
        return self.resolved["model"]["kind"]

    @property
    def solver(self) -> dict[str, Any]:
        return self.resolved["solver"]

    @property
    def hash(self) -> str:
        """SHA-256 of the resolved config, name excluded; keys sorted, but the grid's axes
        and the sample's ranges (whose order decides the rows) hashed as ordered lists."""
        body = {k: v for k, v in self.resolved.items() if k != "name"}
        if "grid" in body:
            body["grid"] = list(body["grid"].items())
        if "sample" in body:
            body["sample"] = {**body["sample"], "ranges": list(body["sample"]["ranges"].items())}
        text = json.dumps(body, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _count(key: str, count: int, what: str = "strides") -> int:
    if count > MAX_STRIDES:
        shown = f"{count:,}" if count < 10**18 else f"about 10^{int(count.bit_length() * 0.30103)}"
        problem = f"{shown} {what} is more than one sweep holds ({MAX_STRIDES:,})"
        raise Refused(key, f"{problem}: split it")
    return count


def _scale(key: str, name: str, scale: Any, kind: str) -> str | None:
    if scale is not None:
        checked_choice(join_key(key, "scale"), scale, (SCALES[kind],))
        if name not in SCALED_NAMES:
            raise Refused(
                join_key(key, "scale"), f"only {' and '.join(SCALED_NAMES)} can be scaled"
            )
    return scale


def _apart(key: str, start: float, stop: float) -> None:
    if not math.isfinite(stop - start):
        raise Refused(key, "start and stop are too far apart: stop - start overflows")


def _axis(key: str, name: str, spec: Any, kind: str) -> dict:
    """One grid axis, canonical: {"values": [...]} or {"start", "stop", "num"}, + "scale".
    Listed values of a parameter with no upper bound (UNBOUNDED_NAMES: friction) may be
    inf."""
    infinite = name in UNBOUNDED_NAMES
    if isinstance(spec, list):
        if not spec:
            raise Refused(key, "must list at least one value")
        return {
            "values": [
                checked_number(join_key(key, i), v, infinite=infinite) for i, v in enumerate(spec)
            ],
            "scale": None,
        }
    if isinstance(spec, bool | int | float):
        return {"values": [checked_number(key, spec, infinite=infinite)], "scale": None}
    if not isinstance(spec, dict):
        shapes = "a list of values, a number or {start, stop, num or step}"
        raise Refused(key, f"must be {shapes}, got {shown_value(spec)}")
    checked_mapping(key, spec, ("start", "stop", "num", "step", "scale"), ("start", "stop"))
    start = checked_number(join_key(key, "start"), spec["start"])
    stop = checked_number(join_key(key, "stop"), spec["stop"])
    scale = _scale(key, name, spec.get("scale"), kind)
    _apart(key, start, stop)
    if ("num" in spec) == ("step" in spec):
        raise Refused(key, "give exactly one of num or step")
    if "num" in spec:
        num_key = join_key(key, "num")
        num = _count(num_key, checked_whole(num_key, spec["num"], 1), "values")
        if num == 1 and start != stop:
            raise Refused(num_key, "is 1 but start != stop (give a list instead)")
    else:
        step = checked_number(join_key(key, "step"), spec["step"], positive=True)
        if stop < start:
            raise Refused(join_key(key, "stop"), f"must be >= start with step, got {stop!r}")
        steps = (stop - start) / step
        if not steps < MAX_STRIDES:
            raise Refused(join_key(key, "step"), f"gives more than {MAX_STRIDES:,} values")
        num = int(math.floor(steps * (1 + 1e-12) + 1e-9)) + 1
        stop = start + (num - 1) * step
    return {"start": start, "stop": stop, "num": num, "scale": scale}


def _names(key: str, value: Any, kind: str, missing: str = "") -> dict:
    """A mapping of IC_NAMES (all required) and model ``kind``'s params."""
    return checked_names(key, value, kind, missing, IC_NAMES)


def _grid(grid: Any, kind: str) -> dict:
    _names("grid", grid, kind, "missing: a grid needs height, speed and angle")
    axes = {name: _axis(join_key("grid", name), name, spec, kind) for name, spec in grid.items()}
    _count("grid", math.prod(a["num"] if "num" in a else len(a["values"]) for a in axes.values()))
    return axes


def _sample(sample: Any, kind: str) -> dict:
    checked_mapping("sample", sample, ("method", "n", "seed", "ranges"), ("method", "n", "ranges"))
    method = checked_choice("sample.method", sample["method"], SAMPLE_METHODS)
    n = _count("sample.n", checked_whole("sample.n", sample["n"], 1))
    seed = checked_whole("sample.seed", sample.get("seed", 0), 0, MAX_SEED)
    missing = "missing: sample height, speed and angle"
    ranges = _names("sample.ranges", sample["ranges"], kind, missing)
    resolved = {}
    for name, spec in ranges.items():
        key = join_key("sample.ranges", name)
        if isinstance(spec, dict):
            checked_mapping(key, spec, ("start", "stop", "scale"), ("start", "stop"))
            low, high = spec["start"], spec["stop"]
            scale = _scale(key, name, spec.get("scale"), kind)
        elif isinstance(spec, list) and len(spec) == 2:
            (low, high), scale = spec, None
        else:
            raise Refused(key, "must be [low, high] or {start, stop, scale}")
        low, high = checked_number(key, low), checked_number(key, high)
        if high < low:
            raise Refused(key, f"high end {high!r} is below the low end {low!r}")
        _apart(key, low, high)
        resolved[name] = {"start": low, "stop": high, "scale": scale}
    return {"method": method, "n": n, "seed": seed, "ranges": resolved}


def _points(points: Any, kind: str) -> list[dict]:
    if not isinstance(points, list) or not points:
        raise Refused("points", "must be a non-empty list of {height, speed, angle} mappings")
    resolved = []
    for i, point in enumerate(points):
        key = join_key("points", i)
        _names(key, point, kind, "missing")
        # ranges are checked once expanded, with the params the point does not set
        resolved.append(
            {
                k: checked_number(join_key(key, k), v, infinite=k in UNBOUNDED_NAMES)
                for k, v in point.items()
            }
        )
    return resolved


def _resolve(data: Any, default_name: str) -> dict:
    checked_mapping("", data, TOP_KEYS)
    name = checked_name("name", data.get("name", default_name))
    resolved = {"name": name, **resolve_stride_sections(data)}
    kind = resolved["model"]["kind"]
    if "run" in data:  # each row a run of strides (cpod.gait.run_config)
        from cpod.gait.run_config import resolve_run

        resolved["run"] = resolve_run(data["run"], resolved["solver"])
    kinds = [k for k in ("grid", "sample", "points") if k in data]
    if not kinds:
        raise Refused("", "no initial conditions: give one of grid, sample or points")
    if len(kinds) > 1:
        both = " and ".join(kinds)
        raise Refused(kinds[1], f"give only one of grid, sample or points, not {both}")
    given = kinds[0]
    build = {"grid": _grid, "sample": _sample, "points": _points}[given]
    resolved[given] = build(data[given], kind)
    if given != "points":  # params that are axes (or sampled) are resolved per stride
        for axis in resolved["grid"] if given == "grid" else resolved["sample"]["ranges"]:
            resolved["params"].pop(axis, None)
    return resolved


def parse_config(data: Any, source: str, default_name: str = "sweep") -> SweepConfig:
    """Validate a config's data (as loaded from YAML) into a SweepConfig."""
    try:
        resolved = _resolve(data, default_name)
    except Refused as error:
        raise ConfigError(source, error.key, error.problem) from None
    config = SweepConfig(source=source, name=resolved["name"], resolved=resolved)
    # imported here: initial_conditions builds on this module's SweepConfig
    from cpod.sweep.initial_conditions import check_inputs

    check_inputs(config)
    return config


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config file.

    Parameters
    ----------
    path : str or Path
        A YAML file of at most ``cpod.config_file.MAX_FILE_BYTES`` (the sections are
        described in README.md, *Config*).

    Returns
    -------
    SweepConfig
        The validated config, defaults filled in (a sample is drawn here, a grid is
        never built whole).

    Raises
    ------
    ConfigError
        For any problem with the file, its YAML or its values, before anything
        runs: ``str()`` is one line, "FILE: KEY: problem".
    """
    path = Path(path)
    return parse_config(read_sections(path), str(path), default_name=path.stem)


def stride_options(config: SweepConfig) -> StrideOptions:
    """The model and solver options every stride of the config runs with."""
    return options_from(config.model, config.solver)
