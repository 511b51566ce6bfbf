"""Fig. 3 of the paper: PE against initial apex height, mean and +-1 std per height."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cpod.report.stride_plot import save_figure  # noqa: E402
from cpod.report.table2 import GROUP_TITLES  # noqa: E402

# More distinct heights than this and they are taken to be sampled, and binned.
MAX_DISTINCT_HEIGHTS = 60
N_BINS = 20


def height_bins(heights: pd.Series) -> tuple[pd.Series, str]:
    """The x value of every stride: its height, or the centre of its height bin."""
    distinct = np.unique(heights)
    if len(distinct) <= MAX_DISTINCT_HEIGHTS:
        return heights, "grid heights"
    edges = np.linspace(distinct[0], distinct[-1], N_BINS + 1)
    index = np.clip(np.searchsorted(edges, heights, side="right") - 1, 0, N_BINS - 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return pd.Series(centres[index], index=heights.index), f"{N_BINS} height bins"


def pe_by_height(pe: pd.Series, x: pd.Series) -> pd.DataFrame:
    """Per height (x, aligned with pe): n, mean and sample std (ddof = 1) of PE."""
    grouped = pe.groupby(x.loc[pe.index])
    return pd.DataFrame({"n": grouped.count(), "mean": grouped.mean(), "std": grouped.std(ddof=1)})


def save_fig3(
    strides: pd.DataFrame, path: Path, title: str, by: str | None = None, groups: bool = False
) -> Path:
    """Write Fig. 3: one series for all ok strides (or one per value of ``by``), and
    with ``groups`` one per stride group too."""
    ok = strides[strides["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    try:
        series: list[tuple[str, pd.DataFrame]] = []
        if by is None:
            series.append(("all ok strides", ok))
            if groups:
                for group in ("rolling_only", "toe_only", "both"):
                    series.append((GROUP_TITLES[group].lower(), ok[ok.stride_class == group]))
        else:
            for value, part in ok.groupby(by, sort=True):
                series.append((f"{by} = {value:g}", part))
        x, binning = height_bins(ok["height"])
        distinct = np.unique(x)
        spacing = float(np.diff(distinct).min()) if len(distinct) > 1 else 0.0
        # series side by side at each height, so their bars do not hide each other
        offsets = np.linspace(-0.25, 0.25, len(series)) * spacing if len(series) > 1 else [0.0]
        for (label, part), offset in zip(series, offsets, strict=True):
            if part.empty:
                continue
            stats = pe_by_height(part["PE"], x)
            ax.errorbar(
                stats.index + offset,
                stats["mean"],
                yerr=stats["std"].fillna(0.0),
                fmt="o",
                ms=4,
                capsize=2,
                lw=1,
                label=label,
            )
        ax.set_xlabel("initial apex height $y_h$ [m]")
        ax.set_ylabel("apex-to-apex energy change PE [%]")
        ax.set_title(f"{title}: PE against initial apex height ({binning})", fontsize=9)
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, path)
    finally:
        plt.close(fig)
    return path
