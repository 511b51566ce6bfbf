"""A validated config expanded into its strides, in the config's order: one float64 row
of N_INPUT values each, height [m], speed [m/s], angle [deg], then the model's params in
the kernel's order (input_columns).  A grid's rows are computed from their indices."""

from __future__ import annotations

import contextlib
import math
import os
import threading
import warnings
from functools import partial
from pathlib import Path

import numpy as np

from cpod.gait.stride_config import PARAM_DEFAULTS
from cpod.params import bound_of
from cpod.sweep.config import IC_NAMES, SCALES, ConfigError, SweepConfig


def input_columns(kind: str) -> tuple[str, ...]:
    """The names of an input row's values for model ``kind``."""
    return IC_NAMES + tuple(PARAM_DEFAULTS[kind])


INPUT_COLUMNS = input_columns("cpod")
N_INPUT = len(INPUT_COLUMNS)
_E0_RULE = "the energy E0 = m (v^2/2 + g h) of a stride must be finite and > 0"
_UNITS = {"height": " m", "speed": " m/s", "damping": " N s/m", "hip_torque": " N m"}
_LOCK = threading.RLock()  # several workers may ask for a config's arrays at once


def axis_values(axis: dict) -> np.ndarray:
    """The unscaled values of one canonical grid axis."""
    if "values" in axis:
        return np.asarray(axis["values"], dtype=float)
    return np.linspace(axis["start"], axis["stop"], axis["num"])


def count_strides(config: SweepConfig) -> int:
    """Number of strides, without expanding them."""
    r = config.resolved
    if "grid" in r:
        return math.prod(a["num"] if "num" in a else len(a["values"]) for a in r["grid"].values())
    return r["sample"]["n"] if "sample" in r else len(r["points"])


def _cached(config: SweepConfig, key: str, build) -> np.ndarray:
    """``build()`` as a read-only array, built once per config."""
    if key not in config._cache:
        with _LOCK:  # re-entrant: a grid's whole expansion reads its axes
            if key not in config._cache:
                array = build()
                array.flags.writeable = False
                config._cache[key] = array
    return config._cache[key]


def _grid_axes(config: SweepConfig) -> dict[str, np.ndarray]:
    grid = config.resolved["grid"]
    return {k: _cached(config, f"axis {k}", partial(axis_values, a)) for k, a in grid.items()}


def _column(config: SweepConfig) -> dict[str, int]:
    return {name: j for j, name in enumerate(input_columns(config.kind))}


def _with_params(config: SweepConfig, n: int, varied) -> np.ndarray:
    """An (n, N_INPUT) array holding the params' values in the columns not ``varied``."""
    inputs = np.empty((n, N_INPUT))
    for name, j in _column(config).items():
        if name not in varied:
            inputs[:, j] = config.params[name]
    return inputs


def _scaled(config: SweepConfig, inputs: np.ndarray, spec: dict[str, dict]) -> np.ndarray:
    """The columns whose axis or range has a scale (r0, leg_length) times each row's."""
    column = _column(config)
    for name, axis in spec.items():
        if axis["scale"] is not None:
            with np.errstate(over="ignore", under="ignore"):  # refused when checked
                inputs[:, column[name]] *= inputs[:, column[axis["scale"]]]
    return inputs


def _sample(config: SweepConfig) -> np.ndarray:
    from scipy.stats import qmc  # imported only when sampling (it is slow to import)

    s = config.resolved["sample"]
    n, d, ranges = s["n"], len(s["ranges"]), s["ranges"]
    inputs = _with_params(config, n, ranges)
    if s["method"] == "random":
        unit = np.random.default_rng(s["seed"]).random((n, d))
    elif s["method"] == "lhs":
        unit = qmc.LatinHypercube(d=d, rng=s["seed"]).random(n)
    else:
        with warnings.catch_warnings():  # a Sobol' sample of any size is still a sample
            warnings.simplefilter("ignore", UserWarning)
            unit = qmc.Sobol(d=d, scramble=True, rng=s["seed"]).random(n)
    column = _column(config)
    for j, (name, span) in enumerate(ranges.items()):
        inputs[:, column[name]] = span["start"] + unit[:, j] * (span["stop"] - span["start"])
    del unit
    return _scaled(config, inputs, ranges)


def _points(config: SweepConfig) -> np.ndarray:
    points = config.resolved["points"]
    inputs = np.empty((len(points), N_INPUT))
    for j, name in enumerate(input_columns(config.kind)):
        default = config.params.get(name, math.nan)
        inputs[:, j] = [p.get(name, default) for p in points]
    return inputs


def chunk_inputs(config: SweepConfig, start: int, stop: int) -> np.ndarray:
    """Rows ``start:stop`` of expand_inputs(config), bit for bit, as a new writeable array."""
    n = count_strides(config)
    if not 0 <= start <= stop <= n:
        raise IndexError(f"rows {start}:{stop} are outside the config's {n} strides")
    if "grid" not in config.resolved:
        return np.array(expand_inputs(config)[start:stop], order="C", copy=True)
    axes = _grid_axes(config)
    out = _with_params(config, stop - start, axes)
    # C order over the axes as written: the first axis varies slowest
    index = np.unravel_index(np.arange(start, stop), tuple(len(v) for v in axes.values()))
    column = _column(config)
    for (name, values), ix in zip(axes.items(), index, strict=True):
        out[:, column[name]] = values[ix]
    return _scaled(config, out, config.resolved["grid"])


def expand_inputs(config: SweepConfig) -> np.ndarray:
    """All strides as one read-only (n, N_INPUT) array, built once (a sweep: chunk_inputs)."""
    if "grid" in config.resolved:
        build = partial(chunk_inputs, config, 0, count_strides(config))
    else:
        build = partial(_sample if "sample" in config.resolved else _points, config)
    return _cached(config, "inputs", build)


def available_memory() -> int | None:
    """Bytes this process may still allocate: MemAvailable (or the free pages), lowered
    to what a cgroup v2 memory limit leaves; None where neither can be read."""
    try:
        lines = Path("/proc/meminfo").read_text().splitlines()
        available = next(int(x.split()[1]) * 1024 for x in lines if x.startswith("MemAvailable:"))
    except (OSError, ValueError, IndexError, StopIteration):
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, OSError, ValueError):
            return None
    with contextlib.suppress(OSError, ValueError):
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = int(Path("/sys/fs/cgroup/memory.current").read_text())
        if limit != "max":
            available = min(available, max(int(limit) - used, 0))
    return available


def _check_memory(config: SweepConfig, key: str, need: int, what: str) -> None:
    available = available_memory()
    if available is not None and need > available:
        gb = [f"{n / 1e9:.1f} GB" if n >= 1e8 else f"{n / 1e6:.1f} MB" for n in (need, available)]
        problem = f"{what} need about {gb[0]} of memory, more than the {gb[1]}"
        raise ConfigError(config.source, key, f"{problem} available: split the sweep")


def _energy(inputs: dict[str, np.ndarray]) -> np.ndarray:
    """The energy E0 at the apex of each stride, as the kernel computes it."""
    m, v, g, h = inputs["mass"], inputs["speed"], inputs["g"], inputs["height"]
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        return 0.5 * m * (v * v + 0.0) + m * g * h


def _first_bad(name: str, values: np.ndarray, scaled: str = "") -> tuple[int, str] | None:
    """The first value of ``name`` (or "E0") a stride must not receive, and why, or None."""
    if name == "angle":
        bad, rule = ~((values > -90.0) & (values < 90.0)), "angle must be within (-90, 90) degrees"
    else:  # the bound the records check (cpod.params.bound_of)
        bound = bound_of(name)
        within = np.isfinite(values) | ((values == np.inf) if bound.get("infinite") else False)
        if "above" in bound:
            within &= values > bound["above"]
            rule = f"{name} must be > {bound['above']:g}"
        elif "at_least" in bound:
            within &= values >= bound["at_least"]
            rule = f"{name} must be >= {bound['at_least']:g}"
        else:
            rule = ""
        bad = ~within
    if not bad.any():
        return None
    i = int(np.flatnonzero(bad)[0])
    value = float(values[i])
    if name == "E0":
        return i, f"{_E0_RULE}, got {value!r} J"
    if not math.isfinite(value) and not (bound_of(name).get("infinite") and value == math.inf):
        rule = f"{name} must be finite"
    unit = _UNITS.get(name, "")
    return i, f"{rule}, got {value!r}{unit}{f' once scaled by {scaled}' if scaled else ''}"


def check_inputs(config: SweepConfig) -> None:
    """Raise ConfigError unless every value every stride receives is finite and in range
    (params first: a bad r0 would show as a bad scaled height), and it fits in memory."""
    r = config.resolved
    if "grid" in r:
        return _check_grid(config)
    if "sample" in r:  # scipy's samplers hold up to 3 copies of the unit sample
        n, d = r["sample"]["n"], len(r["sample"]["ranges"])
        need = 8 * n * (max(3 * d, d + N_INPUT) + 3)
        _check_memory(config, "sample.n", need, f"{n:,} sampled strides")
    names = input_columns(config.kind)
    columns = dict(zip(names, expand_inputs(config).T, strict=True))
    for name in names[len(IC_NAMES) :] + IC_NAMES + ("E0",):
        found = _first_bad(name, _energy(columns) if name == "E0" else columns[name])
        if found is not None:
            i, problem = found
            sub = "" if name == "E0" else f".{name}"
            if "sample" in r:
                key = f"sample.ranges{sub}"
            else:  # a parameter the point does not set comes from params (checked there)
                key = f"points[{i}]{sub}" if not sub or name in r["points"][i] else f"params{sub}"
            raise ConfigError(config.source, key, problem)


def _check_grid(config: SweepConfig) -> None:
    """Axis by axis, rather than over the product: a scaled value is extreme at the
    extreme r0 values (rounding is monotonic), E0 at the extremes of every input."""
    grid = config.resolved["grid"]
    spaced = {k: a["num"] for k, a in grid.items() if "values" not in a}
    if spaced:  # np.linspace holds about three arrays of the axis at once
        largest = max(spaced, key=spaced.__getitem__)
        total = sum(spaced.values())
        _check_memory(config, f"grid.{largest}.num", 24 * total, f"{total:,} axis values")
    axes = _grid_axes(config)
    received = {k: np.array([v]) for k, v in config.params.items()} | axes
    unit = received[SCALES[config.kind]]
    r0 = np.array([unit.min(), unit.max()])  # unscaled, checked first
    names = input_columns(config.kind)[len(IC_NAMES) :] + IC_NAMES
    for name in [name for name in names if name in axes]:
        found = _first_bad(name, axes[name])
        if found is None and grid[name]["scale"] is not None:
            with np.errstate(over="ignore", under="ignore"):
                received[name] = np.concatenate([axes[name] * r0[0], axes[name] * r0[-1]])
            found = _first_bad(name, received[name], scaled=grid[name]["scale"])
        if found is not None:
            raise ConfigError(config.source, f"grid.{name}", found[1])
    # the inputs of the highest E0, then of the lowest
    extremes = {k: np.array([np.abs(v).max(), np.abs(v).min()]) for k, v in received.items()}
    found = _first_bad("E0", _energy(extremes))
    if found is not None:
        raise ConfigError(config.source, "grid", found[1])
