"""cpod report: Table 2, Fig. 3, Fig. 2 (and a survival map) rebuilt from a sweep's
results folder.

What is read is checked first (cpod.report.results).  What is written goes only
where it replaces nothing but files an earlier report wrote (those its folder's
report.json names), into a folder of reports or the sweep's own results folder
(cpod.output_folder.check_owner).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cpod.models import model_module
from cpod.output_folder import (
    CSV,
    PARQUET,
    REPORT,
    FolderLock,
    FolderRefused,
    check_recorded,
    inside_chunks,
    make_folder,
    read_manifest,
    same_folder,
    write_atomic,
    write_report_record,
)
from cpod.partial_files import removed_if_stopped
from cpod.report.fig3 import save_fig3
from cpod.report.representative import representative_stride, save_fig2
from cpod.report.results import ReportError, load_results, model_kind
from cpod.report.survival import AxesError, save_survival_plot, survival_axes
from cpod.report.table2 import ledger_table, split_by, status_counts, table2, table2_markdown
from cpod.sweep.config import IC_NAMES
from cpod.sweep.initial_conditions import input_columns


@dataclass(frozen=True)
class Report:
    """What make_report made: from which folder, into which, the files, Table 2."""

    results_dir: Path
    out_dir: Path
    files: list[Path]
    markdown: str


def check_ownership(out_dir: Path, names: list[str], results_dir: Path) -> list[str]:
    """What ``out_dir``'s report.json records; refuses (ReportError) if ``out_dir`` is
    another command's output (a sweep's other than ``results_dir``'s, a gait
    family's) or if writing ``names`` there would replace a file that no report of
    cpod's wrote (cpod.output_folder.check_recorded).  An earlier report's Fig. 2
    may be removed: it is checked as well."""
    try:
        recorded = check_recorded(out_dir, REPORT, names, results_dir)
        if "fig2.png" in recorded and "fig2.png" not in names:
            check_recorded(out_dir, REPORT, ["fig2.png"], results_dir)
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    return recorded


def make_report(
    results_dir: Path,
    out_dir: Path | None = None,
    by: str | None = None,
    groups: bool = False,
    axes: tuple[str, str] | None = None,
) -> Report:
    """Write Table 2, the status counts, the energy ledger, Fig. 3 and Fig. 2 of one
    results folder (for a SLIP sweep, Table 2 has the one group ``all``).

    The files are table2.csv, table2.md (with the counts and the ledger),
    status_counts.csv, ledger.csv, fig3.png, fig2.png (Fig. 2 only if the sweep has an
    ok stride) and, for a sweep of runs, survival.png; with ``by``, the same names
    with ``-by-<by>`` (survival.png too), and no Fig. 2.
    Their names are added to ``out_dir``'s report.json before they are written.

    Parameters
    ----------
    results_dir : Path
        A sweep's results folder: manifest.json and strides.parquet (or, without
        it, strides.csv), each checked before use (see load_results).
    out_dir : Path, optional
        Where to write, made if missing; by default ``results_dir``.  Any file the
        report replaces there must be one an earlier report wrote (in report.json),
        and the folder no other command's output (another sweep's, a gait family's).
    by : str, optional
        A parameter of the sweep's model that the sweep varies: the tables and
        Fig. 3 are split by its values.
    groups : bool
        Fig. 3 gets a series for each stride group too.
    axes : (str, str), optional
        For a sweep of runs: the two swept inputs survival.png maps n_ok over
        (x, y); by default the first two of the config's axes with several values.

    Returns
    -------
    Report
        The folders, the files written (in the order written) and Table 2 as Markdown.

    Raises
    ------
    ReportError
        One line naming the file and the problem, before anything is written: the
        folder has no results or they fail a check, ``by`` is not a swept parameter,
        ``out_dir`` cannot be written or is another command's, or a file there is not
        a report's.
    """
    out_dir = results_dir if out_dir is None else out_dir
    if inside_chunks(Path(os.path.realpath(out_dir))):
        raise ReportError(f"{out_dir}: is inside the chunks folder of a sweep")
    with _no_sweep_writing(results_dir):
        return _report_locked(results_dir, out_dir, by, groups, axes)


@contextmanager
def _no_sweep_writing(results_dir: Path) -> Iterator[None]:
    """While it lasts, no sweep writes the results (read, and the report written,
    meanwhile): their folder's lock, if it is one of cpod's results."""
    results_lock = FolderLock(results_dir, REPORT)
    try:
        if read_manifest(results_dir) is not None:  # (a folder of cpod's results)
            results_lock.acquire(required=False)  # (none where cpod may only read them)
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    try:
        yield
    finally:
        results_lock.release()


def _report_locked(
    results_dir: Path, out_dir: Path, by: str | None, groups: bool, axes: tuple | None
) -> Report:
    strides, manifest = load_results(results_dir)
    survival = _checked_split(strides, manifest, results_dir, by, axes)
    suffix = "" if by is None else f"-by-{by}"
    names = [f"{stem}{suffix}.csv" for stem in ("table2", "status_counts", "ledger")]
    names += [f"table2{suffix}.md", f"fig3{suffix}.png"] + (["survival.png"] if survival else [])
    with_fig2 = by is None and representative_stride(strides) is not None
    if with_fig2:
        names.append("fig2.png")
    try:
        make_folder(out_dir, "the report")
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    check_ownership(out_dir, names, results_dir)  # (before writing anything, the lock too)
    lock = FolderLock(out_dir, REPORT)  # (a sweep there would remove a report's temporary files)
    try:
        if not same_folder(out_dir, results_dir):  # (else it is held)
            lock.acquire()
    except FolderRefused as error:
        raise ReportError(str(error)) from None
    try:
        recorded = check_ownership(out_dir, names, results_dir)
        try:
            # Recorded first: a run killed midway leaves only files that report.json names.
            write_report_record(out_dir, names, same_folder(out_dir, results_dir))
        except OSError as error:
            raise ReportError(f"{out_dir}: cannot write the report there: {error}") from None
        files, markdown = _write_report(strides, manifest, out_dir, by, groups, with_fig2, survival)
        if not with_fig2 and by is None and "fig2.png" in recorded:
            # An earlier report's Fig. 2 would pass for a stride of these results.
            (out_dir / "fig2.png").unlink(missing_ok=True)
    finally:
        lock.release()
    return Report(results_dir, out_dir, files, markdown)


def _checked_split(
    strides: pd.DataFrame, manifest: dict, results_dir: Path, by: str | None, axes: tuple | None
) -> tuple[str, str] | None:
    """The axes of survival.png (None for a sweep of single strides); ReportError for
    an ``axes`` or ``by`` these results cannot be shown by."""
    runs = "run" in manifest["config"]
    if axes is not None and not runs:
        raise ReportError(f"--axes: {results_dir} holds single strides (a sweep without run)")
    try:
        survival = survival_axes(strides, manifest["config"], axes) if runs else None
    except AxesError as error:
        raise ReportError(f"{results_dir}: {error}") from None
    params = input_columns(model_kind(manifest))[len(IC_NAMES) :]
    if by is not None and by not in params:
        model = f"the sweep's model ({model_kind(manifest)})"
        raise ReportError(f"--by {by}: must be a parameter of {model}: {', '.join(params)}")
    values = strides[by].unique() if by is not None else ()
    if by is not None and len(values) < 2:
        every = f" (every stride has {by} = {values[0]:g})" if len(values) else ""
        raise ReportError(f"--by {by}: not swept in {results_dir}{every}")
    return survival


def _write_report(
    strides: pd.DataFrame, manifest: dict, out_dir: Path, by: str | None, groups: bool,
    with_fig2: bool, survival: tuple[str, str] | None,
) -> tuple[list[Path], str]:  # fmt: skip
    name = manifest.get("name", out_dir.name)
    kind = model_kind(manifest)
    suffix = "" if by is None else f"-by-{by}"
    model = model_module(kind)
    title = f"PE of the {model.LABEL} sweep {name}"
    if model.PAPER_TABLE2:
        title = f"Table 2 from {name}"

    def markdown_of(part: pd.DataFrame, heading: str) -> str:
        return table2_markdown(table2(part, kind), status_counts(part), heading,
                               ledger_table(part, kind))  # fmt: skip

    if by is None:
        table, counts, ledger = (
            table2(strides, kind),
            status_counts(strides),
            ledger_table(strides, kind),
        )
        markdown = table2_markdown(table, counts, title, ledger)
    else:
        table = split_by(strides, by, lambda part: table2(part, kind))
        counts = split_by(strides, by, status_counts)
        ledger = split_by(strides, by, lambda part: ledger_table(part, kind))
        markdown = "".join(
            markdown_of(part, f"{title}, {by} = {v:g}") + "\n"
            for v, part in strides.groupby(by, sort=True)
        )
    files = []
    frames = ((f"table2{suffix}", table), (f"status_counts{suffix}", counts))
    for stem, frame in (*frames, (f"ledger{suffix}", ledger)):
        text = frame.to_csv(index=False, lineterminator="\n")
        files.append(_write_text(out_dir / f"{stem}.csv", text))
    files.append(_write_text(out_dir / f"table2{suffix}.md", markdown))
    fig3 = out_dir / f"fig3{suffix}.png"
    files.append(
        save_fig3(strides, fig3, name, by=by, groups=groups and len(model.STRIDE_GROUPS) > 1)
    )
    if with_fig2:
        files.append(save_fig2(strides, manifest["config"], out_dir / "fig2.png")[0])
    if survival:
        per_run = manifest["config"]["run"]["strides"]
        files.append(save_survival_plot(strides, out_dir / "survival.png", survival, per_run, name))
    return files, markdown


def make_reports(
    folders: Sequence[Path],
    out: Path | None = None,
    by: str | None = None,
    groups: bool = False,
    axes: tuple[str, str] | None = None,
) -> list[Report]:
    """make_report for each results folder, into ``out`` if one folder is given, into
    ``out/<folder name>`` if several, into each folder itself without ``out``.

    Raises ReportError, before anything is written, if two of them would write into
    the same folder (the same folder given twice, or two of the same name with
    ``out``), as well as make_report's, folder by folder."""
    targets = [
        folder if out is None else out if len(folders) == 1 else out / folder.name
        for folder in folders
    ]
    seen: dict[Path, Path] = {}
    for folder, target in zip(folders, targets, strict=True):
        key = target.resolve()
        if key not in seen:
            seen[key] = folder
            continue
        first = seen[key]
        if first.resolve() == folder.resolve():
            raise ReportError(f"{folder}: given twice")
        raise ReportError(
            f"{first} and {folder}: both would be reported into {target}; "
            "report them one at a time, each with its own --out"
        )
    return [make_report(f, t, by, groups, axes) for f, t in zip(folders, targets, strict=True)]


def _write_text(path: Path, text: str) -> Path:
    with removed_if_stopped(path):  # (a stop meanwhile leaves no temporary file)
        write_atomic(path, lambda handle: handle.write(text.encode()))
    return path


def results_folders(root: Path = Path("results")) -> list[Path]:
    """Every folder under ``root`` that holds sweep results."""
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if (p / PARQUET).exists() or (p / CSV).exists())
