"""cpod report: Table 2, Fig. 3 and Fig. 2 rebuilt from a sweep's results folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cpod.params import PARAM_NAMES
from cpod.report.fig3 import save_fig3
from cpod.report.representative import save_fig2
from cpod.report.table2 import split_by, status_counts, table2, table2_markdown
from cpod.sweep.storage import CSV, MANIFEST, PARQUET, write_atomic


class ReportError(ValueError):
    """A results folder that cannot be reported on (one line for the user)."""


@dataclass(frozen=True)
class Report:
    results_dir: Path
    out_dir: Path
    files: list[Path]
    markdown: str


NUMERIC_COLUMNS = ("height", "speed", "angle", "mass", "r0", "EI", "g", "PE")


def _read_strides(results_dir: Path) -> tuple[pd.DataFrame, Path]:
    for name, read in (
        (PARQUET, pd.read_parquet),
        (CSV, lambda p: pd.read_csv(p, keep_default_na=False, na_values=[""])),
    ):
        path = results_dir / name
        if path.exists():
            try:
                return read(path), path
            except Exception as error:  # pyarrow and pandas raise many kinds
                raise ReportError(f"{path}: cannot be read: {error}".splitlines()[0]) from None
    raise ReportError(f"{results_dir}: no {PARQUET} or {CSV} (run cpod sweep first)")


def load_results(results_dir: Path) -> tuple[pd.DataFrame, dict]:
    """A sweep's strides (strides.parquet, else strides.csv) and its manifest."""
    if not results_dir.is_dir():
        raise ReportError(f"{results_dir}: no such folder")
    strides, path = _read_strides(results_dir)
    try:
        manifest = json.loads((results_dir / MANIFEST).read_text())
    except FileNotFoundError:
        raise ReportError(f"{results_dir}: no {MANIFEST} (run cpod sweep first)") from None
    except (OSError, ValueError) as error:
        raise ReportError(f"{results_dir / MANIFEST}: cannot be read: {error}") from None
    config = manifest.get("config") if isinstance(manifest, dict) else None
    if not isinstance(config, dict) or not {"model", "solver"} <= set(config):
        raise ReportError(f"{results_dir / MANIFEST}: not a cpod sweep manifest (no config)")
    for column in (*NUMERIC_COLUMNS, "status", "stride_class", "phases", "toe_to_rolling"):
        if column not in strides:
            raise ReportError(f"{path}: the table has no {column!r} column")
    for column in NUMERIC_COLUMNS:
        if not pd.api.types.is_float_dtype(strides[column]) and not pd.api.types.is_integer_dtype(
            strides[column]
        ):
            raise ReportError(f"{path}: column {column!r} is not numeric")
    strides["stride_class"] = strides["stride_class"].fillna("")
    return strides, manifest


def make_report(
    results_dir: Path, out_dir: Path | None = None, by: str | None = None, groups: bool = False
) -> Report:
    """Write table2.csv, table2.md, status_counts.csv, fig3.png and fig2.png (with
    ``by``, table2-by-<by>.csv etc. and fig3-by-<by>.png) for one results folder."""
    strides, manifest = load_results(results_dir)
    out_dir = results_dir if out_dir is None else out_dir
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ReportError(f"{out_dir}: cannot write the report there: {error.strerror}") from None
    name = manifest.get("name", results_dir.name)
    if by is not None and by not in PARAM_NAMES:
        raise ReportError(f"--by {by}: must be a model parameter ({', '.join(PARAM_NAMES)})")
    if by is not None and strides[by].nunique() < 2:
        raise ReportError(
            f"--by {by}: not swept in {results_dir} (every stride has {by} = "
            f"{strides[by].iloc[0]:g})"
        )
    suffix = "" if by is None else f"-by-{by}"
    files = []
    if by is None:
        table = table2(strides)
        counts = status_counts(strides)
        markdown = table2_markdown(table, counts, f"Table 2 from {name}")
    else:
        table = split_by(strides, by, table2)
        counts = split_by(strides, by, status_counts)
        markdown = "".join(
            table2_markdown(table2(part), status_counts(part), f"Table 2 from {name}, {by} = {v:g}")
            + "\n"
            for v, part in strides.groupby(by, sort=True)
        )
    for stem, frame in ((f"table2{suffix}", table), (f"status_counts{suffix}", counts)):
        text = frame.to_csv(index=False, lineterminator="\n")
        files.append(_write_text(out_dir / f"{stem}.csv", text))
    files.append(_write_text(out_dir / f"table2{suffix}.md", markdown))
    files.append(save_fig3(strides, out_dir / f"fig3{suffix}.png", name, by=by, groups=groups))
    if by is None:
        drawn = save_fig2(strides, manifest["config"], out_dir / "fig2.png")
        if drawn is not None:
            files.append(drawn[0])
    return Report(results_dir, out_dir, files, markdown)


def _write_text(path: Path, text: str) -> Path:
    write_atomic(path, lambda handle: handle.write(text.encode()))
    return path


def results_folders(root: Path = Path("results")) -> list[Path]:
    """Every folder under ``root`` that holds sweep results."""
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if (p / PARQUET).exists() or (p / CSV).exists())
