"""Fig. 2 from a sweep: a representative stride of it, simulated again with its
trajectory and drawn with its leg snapshots in phases I / II / III."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from cpod.models import model_module
from cpod.report.stride_plot import save_stride_plot


def representative_stride(strides: pd.DataFrame) -> pd.Series | None:
    """The ok stride that goes through both stance phases (so all three phases show)
    whose PE is closest to that group's median; any ok stride if none has both."""
    ok = strides[strides["status"] == "ok"]
    both = ok[ok["stride_class"] == "both"]
    pool = both if len(both) else ok
    if pool.empty:
        return None
    distance = (pool["PE"] - pool["PE"].median()).abs()
    return pool.loc[distance.idxmin()]


def save_fig2(strides: pd.DataFrame, config: dict, path: Path) -> tuple[Path, pd.Series] | None:
    """Simulate the representative stride again (same model and solver as the sweep)
    and draw it; None when the sweep has no ok stride."""
    from cpod.sim.stride import simulate_stride

    row = representative_stride(strides)
    if row is None:
        return None
    model, solver = config["model"], config["solver"]
    cls = model_module(model["kind"]).Params
    params = cls(**{name: float(row[name]) for name in (f.name for f in dataclasses.fields(cls))})
    result = simulate_stride(
        row["height"],
        row["speed"],
        row["angle"],
        params,
        bool(row["toe_to_rolling"]),
        trajectory=True,
        integrator=solver["integrator"],
        rtol=solver["rtol"],
        atol=solver["atol"],
        fall_height=model["fall_height"],
        t_max=model["t_max"],
        touchdown_angle=model["touchdown_angle"],
    )
    title = (
        f"Representative stride: apex {row['height']:.4g} m, {row['speed']:.4g} m/s, "
        f"touchdown angle {row['angle']:.4g} deg"
    )
    save_stride_plot(result, params, path, title)
    return path, row
