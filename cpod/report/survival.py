"""survival.png: the steps-to-fall map of a sweep of runs, n_ok over two swept axes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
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


def save_survival_plot(
    strides: pd.DataFrame, path: Path, axes: tuple[str, str], strides_per_run: int, title: str
) -> Path:
    """n_ok over ``axes`` (the mean over any other swept input), one cell per pair of
    values; the colour scale runs to the strides each run attempted."""
    x, y = axes
    grid = strides.pivot_table(index=y, columns=x, values="n_ok", aggfunc="mean")
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=120)
    try:
        mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy(), shading="nearest",
                             vmin=0, vmax=strides_per_run, cmap="viridis")  # fmt: skip
        fig.colorbar(mesh, ax=ax, label="strides to fall (n_ok)")
        ax.set_xlabel(f"{x} [{UNITS.get(x, '')}]")
        ax.set_ylabel(f"{y} [{UNITS.get(y, '')}]")
        others = [c for c in strides.columns if c in UNITS and c not in axes
                  and strides[c].nunique() > 1]  # fmt: skip
        more = f"; mean over {', '.join(others)}" if others else ""
        ax.set_title(f"{title}: strides reached of {strides_per_run}{more}", fontsize=9)
        fig.tight_layout()
        return save_figure(fig, path)
    finally:
        plt.close(fig)
