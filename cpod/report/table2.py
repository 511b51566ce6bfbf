"""Table 2 of the paper from a sweep's strides: apex-to-apex PE by stride group (one
group, all, for SLIP), and the energy ledger by the same groups."""

from __future__ import annotations

import math

import pandas as pd

from cpod.models import model_module
from cpod.sim.codes import STATUS_NAMES
from cpod.sweep.tables import LEDGER_COLUMNS

GROUPS = ("all", "rolling_only", "toe_only", "both")
GROUP_TITLES = {
    "all": "All strides considered",
    "rolling_only": "Strides with only rolling stance",
    "toe_only": "Strides with only toe-stance",
    "both": "Strides with both stance phases",
}
TABLE2_COLUMNS = ("group", "n", "mean", "std", "max", "paper_mean", "paper_std", "paper_max")


def group_stats(pe: pd.Series) -> tuple[int, float, float, float]:
    """n, mean, sample standard deviation (ddof = 1) and max of PE; NaN where there
    are too few strides to say."""
    n = int(pe.count())
    mean = float(pe.mean()) if n else math.nan
    std = float(pe.std(ddof=1)) if n > 1 else math.nan
    return n, mean, std, float(pe.max()) if n else math.nan


def _groups(strides: pd.DataFrame, kind: str):
    """(group, its ok strides) for each of the model's groups."""
    ok = strides[strides["status"] == "ok"]
    for group in model_module(kind).STRIDE_GROUPS:
        yield group, ok if group == "all" else ok[ok["stride_class"] == group]


def table2(strides: pd.DataFrame, kind: str = "cpod") -> pd.DataFrame:
    """Table 2 over the ok strides of ``strides`` (a sweep's results table of model
    ``kind``); the paper's values beside the C-Pod's (none for SLIP)."""
    rows = []
    paper_table = model_module(kind).PAPER_TABLE2 or {}
    for group, part in _groups(strides, kind):
        paper = paper_table.get(group, (math.nan,) * 3)
        rows.append((group, *group_stats(part["PE"]), *paper))
    return pd.DataFrame(rows, columns=list(TABLE2_COLUMNS))


def ledger_table(strides: pd.DataFrame, kind: str = "cpod") -> pd.DataFrame:
    """Per group of ok strides: n, then the mean, min and max of each ledger column
    (cpod.sweep.tables.LEDGER_COLUMNS: energies [J], min_normal_force [N],
    max_friction_ratio, torque_limited_time [s])."""
    rows = []
    for group, part in _groups(strides, kind):
        row: dict = {"group": group, "n": len(part)}
        for name in LEDGER_COLUMNS:
            values = part[name]
            row[f"{name}_mean"] = float(values.mean()) if len(part) else math.nan
            row[f"{name}_min"] = float(values.min()) if len(part) else math.nan
            row[f"{name}_max"] = float(values.max()) if len(part) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def ledger_markdown(table: pd.DataFrame) -> str:
    """The ledger table as Markdown: the mean and the max of each column per group
    (the min of min_normal_force)."""
    head = " | ".join(f"{name} mean / {_extreme(name)}" for name in LEDGER_COLUMNS)
    lines = [
        "Energy ledger of the ok strides [J; N for the normal force]:",
        "",
        f"| | n | {head} |",
        "|---|---:|" + "---:|" * len(LEDGER_COLUMNS),
    ]
    for row in table.to_dict("records"):
        cells = " | ".join(
            f"{_general(row[f'{name}_mean'])} / {_general(row[f'{name}_{_extreme(name)}'])}"
            for name in LEDGER_COLUMNS
        )
        lines.append(f"| {GROUP_TITLES[row['group']]} | {row['n']} | {cells} |")
    return "\n".join(lines) + "\n"


def _extreme(name: str) -> str:
    return "min" if name == "min_normal_force" else "max"


def _general(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.3g}"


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


def table2_markdown(
    table: pd.DataFrame, counts: pd.DataFrame, title: str, ledger: pd.DataFrame | None = None
) -> str:
    """Table 2 as Markdown, ours beside the paper's, the status counts below (and the
    energy ledger, if given)."""
    lines = [
        f"### {title}",
        "",
        "| | n | μ ± σ for PE (ours) | PE_max (ours) | μ ± σ for PE (paper) | PE_max (paper) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in table.itertuples(index=False):
        lines.append(
            f"| {GROUP_TITLES[row.group]} | {row.n} | {_cell(row.mean, row.std)} | "
            f"{_number(row.max)} | {_cell(row.paper_mean, row.paper_std)} | "
            f"{_number(row.paper_max)} |"
        )
    toe = table[table.group == "toe_only"]
    if len(toe) and toe.iloc[0].n:
        lines += ["", f"Toe-only strides: largest PE {toe.iloc[0]['max']:.2g} %."]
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
    text = "\n".join(lines) + "\n"
    return text if ledger is None else f"{text}\n{ledger_markdown(ledger)}"
