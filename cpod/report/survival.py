"""survival.png: the steps-to-fall map of a sweep of runs, n_ok over two swept axes."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cpod.report.stride_plot import save_figure  # noqa: E402

UNITS = {"height": "m", "speed": "m/s", "angle": "deg", "mass": "kg", "r0": "m", "EI": "N m^2",
         "g": "m/s^2", "damping": "N s/m", "hip_torque": "N m", "leg_length": "m",
         "stiffness": "N/m"}  # fmt: skip


class AxesError(ValueError):
    """Axes that a survival map cannot be drawn over (one line for the user)."""


def survival_axes(
    strides: pd.DataFrame, config: dict, axes: tuple[str, str] | None
) -> tuple[str, str] | None:
    """The map's two axes: ``axes`` (two swept inputs), else the first two of the
    config's axes (grid order) that take more than one value (None if fewer do: no
    map, the rest of the report still)."""
    varied = [name for name in _axis_order(strides, config) if strides[name].nunique() > 1]
    if axes is None:
        return (varied[0], varied[1]) if len(varied) >= 2 else None
    for name in axes:
        if name not in varied:
            raise AxesError(f"--axes {name}: not an axis the sweep varies ({', '.join(varied)})")
    if axes[0] == axes[1]:
        raise AxesError(f"--axes {axes[0]} {axes[1]}: give two different axes")
    return axes


def _axis_order(strides: pd.DataFrame, config: dict) -> list[str]:
    first = list(config.get("grid") or config.get("sample", {}).get("ranges") or [])
    inputs = [c for c in strides.columns if c in UNITS]
    return first + [c for c in inputs if c not in first]


MAX_BINS = 100  # per axis, for a map of scattered (sampled) runs
RUNS_PER_BIN = 4  # about this many runs per bin, on average


def save_survival_plot(
    strides: pd.DataFrame, path: Path, axes: tuple[str, str], strides_per_run: int, title: str
) -> Path:
    """n_ok over ``axes`` (the mean over any other swept input), one cell per pair of
    values if the runs lie on a grid of them, else one per bin of a regular grid over
    the sampled values (memory grows with the runs, not their square); the colour scale
    runs to the strides each run attempted."""
    x, y = axes
    cells = survival_cells(strides, axes)
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=120)
    try:
        shading = "flat" if cells.binned else "nearest"
        mesh = ax.pcolormesh(cells.x, cells.y, cells.n_ok, shading=shading, vmin=0,
                             vmax=strides_per_run, cmap="viridis")  # fmt: skip
        fig.colorbar(mesh, ax=ax, label="strides to fall (n_ok)")
        ax.set_xlabel(f"{x} [{UNITS.get(x, '')}]")
        ax.set_ylabel(f"{y} [{UNITS.get(y, '')}]")
        others = [c for c in strides.columns if c in UNITS and c not in axes
                  and strides[c].nunique() > 1]  # fmt: skip
        more = f"; mean over {', '.join(others)}" if others else ""
        binned = "; mean per bin" if cells.binned else ""
        ax.set_title(f"{title}: strides reached of {strides_per_run}{more}{binned}", fontsize=9)
        fig.tight_layout()
        return save_figure(fig, path)
    finally:
        plt.close(fig)


class Cells(NamedTuple):
    """A survival map's cells (survival_cells)."""

    x: np.ndarray
    y: np.ndarray
    n_ok: np.ndarray  # rows y, columns x; NaN where no run falls
    binned: bool  # x and y are bin edges (else the grid's values)


def survival_cells(strides: pd.DataFrame, axes: tuple[str, str]) -> Cells:
    """The map's cells over ``axes`` and the mean n_ok in each.

    Parameters
    ----------
    strides : pandas.DataFrame
        The runs: the two axes' columns and ``n_ok``.
    axes : tuple of str
        The x and y columns.

    Returns
    -------
    Cells
        If every pair of the axes' values is present (a grid), x and y are those
        values (the cells' centres) and n_ok is of shape (len(y), len(x)); else
        (scattered runs: a sample) they are the edges of a regular grid of bins over
        the values' range, about RUNS_PER_BIN runs per bin and at most MAX_BINS per
        axis, and n_ok is of shape (len(y) - 1, len(x) - 1).  Either way there are
        at most as many cells as runs (a pivot of scattered values would have the
        square of their number).
    """
    x, y = axes
    nx, ny = strides[x].nunique(), strides[y].nunique()
    pairs = len(strides[[x, y]].drop_duplicates())
    if pairs == nx * ny:  # a grid: as many cells as pairs of values, at most one per run
        grid = strides.pivot_table(index=y, columns=x, values="n_ok", aggfunc="mean")
        return Cells(grid.columns.to_numpy(), grid.index.to_numpy(), grid.to_numpy(), False)
    bins = int(np.clip(np.sqrt(len(strides) / RUNS_PER_BIN), 2, MAX_BINS))
    xs, ys = strides[x].to_numpy(float), strides[y].to_numpy(float)
    edges = [np.linspace(v.min(), v.max(), bins + 1) for v in (xs, ys)]
    count, _, _ = np.histogram2d(ys, xs, bins=edges[::-1])
    total, _, _ = np.histogram2d(ys, xs, bins=edges[::-1], weights=strides["n_ok"].to_numpy(float))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
    return Cells(edges[0], edges[1], mean, True)
