"""Table 2 of the paper from a sweep's strides: apex-to-apex PE by stride group."""

from __future__ import annotations

import math

import pandas as pd

from cpod.sim.codes import STATUS_NAMES

GROUPS = ("all", "rolling_only", "toe_only", "both")
GROUP_TITLES = {
    "all": "All strides considered",
    "rolling_only": "Strides with only rolling stance",
    "toe_only": "Strides with only toe-stance",
    "both": "Strides with both stance phases",
}
# The paper's Table 2: mean, standard deviation and maximum of PE [%].
PAPER_TABLE2 = {
    "all": (1.88, 1.66, 6.03),
    "rolling_only": (2.16, 1.48, 5.92),
    "toe_only": (0.00, 0.00, 0.00),
    "both": (2.35, 1.59, 6.03),
}
TABLE2_COLUMNS = ("group", "n", "mean", "std", "max", "paper_mean", "paper_std", "paper_max")


def group_stats(pe: pd.Series) -> tuple[int, float, float, float]:
    """n, mean, sample standard deviation (ddof = 1) and max of PE; NaN where there
    are too few strides to say."""
    n = int(pe.count())
    mean = float(pe.mean()) if n else math.nan
    std = float(pe.std(ddof=1)) if n > 1 else math.nan
    return n, mean, std, float(pe.max()) if n else math.nan


def table2(strides: pd.DataFrame) -> pd.DataFrame:
    """Table 2 over the ok strides of ``strides`` (a sweep's results table)."""
    ok = strides[strides["status"] == "ok"]
    rows = []
    for group in GROUPS:
        pe = ok["PE"] if group == "all" else ok.loc[ok["stride_class"] == group, "PE"]
        rows.append((group, *group_stats(pe), *PAPER_TABLE2[group]))
    return pd.DataFrame(rows, columns=list(TABLE2_COLUMNS))


def status_counts(strides: pd.DataFrame) -> pd.DataFrame:
    """Strides per status, every status listed (in cpod's order), with its share."""
    counts = strides["status"].value_counts()
    total = len(strides)
    rows = [
        (s, int(counts.get(s, 0)), 100.0 * counts.get(s, 0) / total if total else math.nan)
        for s in STATUS_NAMES
    ]
    return pd.DataFrame(rows, columns=["status", "count", "percent"])


def split_by(strides: pd.DataFrame, param: str, make) -> pd.DataFrame:
    """``make(strides)`` for each value of ``param``, stacked with a leading column."""
    parts = []
    for value, part in strides.groupby(param, sort=True):
        table = make(part)
        table.insert(0, param, value)
        parts.append(table)
    return pd.concat(parts, ignore_index=True)


def _cell(mean: float, std: float) -> str:
    if math.isnan(mean):
        return "–"
    return f"{mean:.2f} ± {std:.2f}" if not math.isnan(std) else f"{mean:.2f}"


def _number(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.2f}"


def table2_markdown(table: pd.DataFrame, counts: pd.DataFrame, title: str) -> str:
    """Table 2 as Markdown, ours beside the paper's, and the status counts below."""
    lines = [
        f"### {title}",
        "",
        "| | n | μ ± σ for PE (ours) | PE_max (ours) | μ ± σ for PE (paper) | PE_max (paper) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in table.itertuples(index=False):
        lines.append(
            f"| {GROUP_TITLES[row.group]} | {row.n} | {_cell(row.mean, row.std)} | "
            f"{_number(row.max)} | {row.paper_mean:.2f} ± {row.paper_std:.2f} | "
            f"{row.paper_max:.2f} |"
        )
    toe = table[table.group == "toe_only"].iloc[0]
    if toe.n:
        lines += ["", f"Toe-only strides: largest PE {toe['max']:.2g} %."]
    total = int(counts["count"].sum())
    lines += [
        "",
        f"Status of all {total} strides (Table 2 is over the ok ones):",
        "",
        "| status | strides | % |",
        "|---|---:|---:|",
    ]
    for row in counts.itertuples(index=False):
        lines.append(f"| {row.status} | {row.count} | {row.percent:.1f} |")
    return "\n".join(lines) + "\n"
