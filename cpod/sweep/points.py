"""A validated config expanded into the strides to simulate, in the config's order.

The result is one float64 array of shape (n, 7): height [m], speed [m/s], angle
[deg], then mass, r0, EI, g, so that a chunk of rows is all a worker needs.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from cpod.params import PARAM_NAMES
from cpod.sweep.config import IC_NAMES, ConfigError, SweepConfig

INPUT_COLUMNS = IC_NAMES + PARAM_NAMES
N_INPUT = len(INPUT_COLUMNS)


def axis_values(axis: dict) -> np.ndarray:
    """The unscaled values of one canonical grid axis."""
    if "values" in axis:
        return np.asarray(axis["values"], dtype=float)
    return np.linspace(axis["start"], axis["stop"], axis["num"])


def _unit_sample(method: str, n: int, d: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc  # imported only when sampling (it is slow to import)

    if method == "random":
        return np.random.default_rng(seed).random((n, d))
    if method == "lhs":
        return qmc.LatinHypercube(d=d, rng=seed).random(n)
    with warnings.catch_warnings():  # a Sobol' sample of any size is still a sample
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d=d, scramble=True, rng=seed).random(n)


def count_strides(config: SweepConfig) -> int:
    """Number of strides without expanding them."""
    r = config.resolved
    if "grid" in r:
        return math.prod(
            len(a["values"]) if "values" in a else a["num"] for a in r["grid"].values()
        )
    if "sample" in r:
        return r["sample"]["n"]
    return len(r["points"])


def _columns(config: SweepConfig) -> tuple[dict[str, np.ndarray], dict[str, str | None]]:
    """Unscaled values of every input column, and which are scaled by r0."""
    r = config.resolved
    scales: dict[str, str | None] = {}
    if "grid" in r:
        names = list(r["grid"])
        mesh = np.meshgrid(*(axis_values(r["grid"][k]) for k in names), indexing="ij")
        cols = {k: m.ravel() for k, m in zip(names, mesh, strict=True)}
        scales = {k: r["grid"][k]["scale"] for k in names}
    elif "sample" in r:
        s = r["sample"]
        names = list(s["ranges"])
        unit = _unit_sample(s["method"], s["n"], len(names), s["seed"])
        cols = {}
        for j, k in enumerate(names):
            low, high = s["ranges"][k]["start"], s["ranges"][k]["stop"]
            cols[k] = low + unit[:, j] * (high - low)
            scales[k] = s["ranges"][k]["scale"]
    else:
        n = len(r["points"])
        cols = {k: np.array([p.get(k, np.nan) for p in r["points"]]) for k in INPUT_COLUMNS}
        cols = {k: v for k, v in cols.items() if not np.all(np.isnan(v))}
        for k in list(cols):
            if k in PARAM_NAMES:
                cols[k] = np.where(np.isnan(cols[k]), r["params"][k], cols[k])
        assert all(len(v) == n for v in cols.values())
    return cols, scales


def expand_inputs(config: SweepConfig) -> np.ndarray:
    """All strides of the config as an (n, 7) array in the config's order (built once
    per config, read-only)."""
    cached = config._cache.get("inputs")
    if cached is not None:
        return cached
    cols, scales = _columns(config)
    n = count_strides(config)
    inputs = np.empty((n, N_INPUT))
    for j, name in enumerate(INPUT_COLUMNS):
        inputs[:, j] = cols[name] if name in cols else config.params[name]
    r0 = inputs[:, INPUT_COLUMNS.index("r0")]
    for j, name in enumerate(INPUT_COLUMNS):
        if scales.get(name) == "r0":
            inputs[:, j] *= r0
    inputs.flags.writeable = False
    config._cache["inputs"] = inputs
    return inputs


def _where(config: SweepConfig, name: str) -> str:
    r = config.resolved
    if "grid" in r:
        return f"grid.{name}"
    if "sample" in r:
        return f"sample.ranges.{name}"
    return "points"


def check_points(config: SweepConfig) -> None:
    """Range checks on the expanded values (after scaling by each stride's r0); the
    parameters first, since a bad r0 would otherwise show as a bad scaled height."""
    inputs = expand_inputs(config)
    for j, name in enumerate(INPUT_COLUMNS[3:], start=3):
        if np.any(inputs[:, j] <= 0):
            bad = float(inputs[:, j][inputs[:, j] <= 0][0])
            raise ConfigError(
                config.source, _where(config, name), f"{name} must be > 0, got {bad!r}"
            )
    height = inputs[:, 0]
    angle = inputs[:, 2]
    if np.any(height <= 0):
        bad = float(height[height <= 0][0])
        raise ConfigError(
            config.source, _where(config, "height"), f"height must be > 0, got {bad!r} m"
        )
    if np.any((angle <= -90) | (angle >= 90)):
        bad = float(angle[(angle <= -90) | (angle >= 90)][0])
        raise ConfigError(
            config.source,
            _where(config, "angle"),
            f"angle must be within (-90, 90) degrees, got {bad!r}",
        )
