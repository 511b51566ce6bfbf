"""gaits.png: a gait family's fixed-point apex height against its parameter (stable
solid, unstable dashed, folds and stability changes marked), over a panel of the
largest |eigenvalue|."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from cpod.report.stride_plot import save_figure  # noqa: E402


def _runs(stable: pd.Series) -> list[tuple[int, int]]:
    """Index ranges [a, b] of consecutive points of equal stability, each sharing its
    end point with the next, so that the curve is drawn without gaps."""
    runs, start = [], 0
    values = stable.to_numpy()
    for i in range(1, len(values) + 1):
        if i == len(values) or values[i] != values[start]:
            runs.append((start, min(i, len(values) - 1)))
            start = i
    return runs


def save_gaits_plot(family: pd.DataFrame, path: Path | str, title: str) -> Path:
    """Write gaits.png of a family (cpod.gait.families' columns)."""
    fig, (top, low) = plt.subplots(2, 1, figsize=(7, 5.2), dpi=120, sharex=True,
                                   height_ratios=(1.4, 1))  # fmt: skip
    try:
        parameter = str(family.parameter.iloc[0]) if len(family) else "parameter"
        for a, b in _runs(family.stable):
            part = family.iloc[a : b + 1]
            stable = bool(family.stable.iloc[a])
            style = dict(color="tab:blue", ls="-") if stable else dict(color="tab:red", ls="--")
            top.plot(part.value, part.height, lw=1.8, **style)
            low.plot(part.value, part.abs_eigenvalue_max, lw=1.4, **style)
        for name, marker in (("fold", "o"), ("stability change", "x")):
            marked = family[family.event.str.contains(name, regex=False)]
            top.plot(marked.value, marked.height, marker, color="black", ms=6, ls="none",
                     label=name)  # fmt: skip
        top.plot([], [], color="tab:blue", label="stable")
        top.plot([], [], color="tab:red", ls="--", label="unstable")
        top.legend(fontsize=8)
        top.set_ylabel("fixed-point apex height [m]")
        top.set_title(title, fontsize=9)
        low.axhline(1.0, color="0.5", lw=0.8)
        low.set_ylabel("largest |eigenvalue|")
        low.set_xlabel(parameter)
        low.set_yscale("log")
        fig.tight_layout()
        return save_figure(fig, Path(path))
    finally:
        plt.close(fig)
