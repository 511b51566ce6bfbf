"""The configs shipped in configs/ are valid, and table2.yaml is dense enough."""

from pathlib import Path

import numpy as np
import pytest

from cpod.models import cpod as cpod_model
from cpod.sim import codes
from cpod.sim.batch import stride_rows
from cpod.sweep.config import load_config, parse_config, stride_options
from cpod.sweep.initial_conditions import N_INPUT, chunk_inputs, count_strides, expand_inputs

ALL = sorted(Path(__file__).resolve().parents[1].joinpath("configs").glob("*.yaml"))
GAITS = [p for p in ALL if p.name.startswith("gaits-")]  # cpod gaits configs
CONFIGS = [p for p in ALL if p not in GAITS]


@pytest.mark.parametrize("path", GAITS, ids=lambda p: p.name)
def test_shipped_gaits_configs_are_valid(path):
    from cpod.gait.config import load_gaits_config

    assert load_gaits_config(path).name == path.stem


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_are_valid(path):
    config = load_config(path)
    assert config.name == path.stem
    n = count_strides(config)
    whole = expand_inputs(config)
    assert whole.shape == (n, N_INPUT) and not np.any(np.isnan(whole))
    for start, stop in [(0, min(n, 8000)), (n // 3, n // 3 + 1), (max(n - 8000, 0), n)]:
        assert chunk_inputs(config, start, stop).tobytes() == whole[start:stop].tobytes()


def simulated(config) -> tuple[np.ndarray, np.ndarray]:
    """(inputs, kernel output rows) of every stride of a config."""
    inputs = expand_inputs(config)
    return inputs, stride_rows(inputs[:, :3], inputs[:, 3:], stride_options(config))


def mean_pe(config) -> float:
    _, out = simulated(config)
    return float(np.mean(out[out[:, codes.STATUS] == codes.OK, codes.PE]))


def test_table2_grid_is_dense_enough():
    """Doubling every axis of configs/table2.yaml moves the mean PE by < 0.1 points."""
    config = load_config(next(p for p in CONFIGS if p.name == "table2.yaml"))
    doubled = {k: v for k, v in config.resolved.items() if k != "grid"}
    doubled["grid"] = {
        name: {
            "start": axis["start"],
            "stop": axis["stop"],
            "num": 2 * axis["num"] - 1,
            **({"scale": axis["scale"]} if axis["scale"] else {}),
        }
        for name, axis in config.resolved["grid"].items()
    }
    finer = parse_config(doubled, "doubled")
    assert abs(mean_pe(finer) - mean_pe(config)) < 0.1


def test_rolling_only_loss_peaks_at_the_domain_corner_below_the_papers_maximum():
    """README: within the Table 2 domain no rolling-only stride loses more than
    4.32 % (the paper reports 5.92 %); the largest loss is at its corner."""
    inputs, out = simulated(load_config(CONFIGS[0].parent / "rolling-only-edge.yaml"))
    ok = out[:, codes.STATUS] == codes.OK
    rolling_only = ok & (out[:, codes.PHASES] == cpod_model.ROLLING)
    assert codes.decode_phases(cpod_model.ROLLING, cpod_model.PHASE_NAMES) == "rolling"
    assert rolling_only.sum() > 30_000
    worst = np.flatnonzero(rolling_only)[np.argmax(out[rolling_only, codes.PE])]
    assert 4.31 < out[worst, codes.PE] < 4.33
    assert inputs[worst, 0] == 2 * 0.19 and inputs[worst, 2] == 45.0
