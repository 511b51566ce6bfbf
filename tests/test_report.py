"""cpod report: Table 2's numbers against the sweep's own strides, the files, --by."""

import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from cpod.report.report import ReportError, make_report
from cpod.report.table2 import PAPER_TABLE2, TABLE2_COLUMNS
from cpod.sweep.config import load_config
from cpod.sweep.runner import run_sweep

CONFIG = """
name: small
grid:
  height: {start: 1.0, stop: 2.0, num: 9, scale: r0}
  speed: {start: -10, stop: 10, num: 11, scale: r0}
  angle: {start: -45, stop: 45, num: 13}
  EI: [2.0, 2.7859]
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    path = tmp / "small.yaml"
    path.write_text(textwrap.dedent(CONFIG))
    run_sweep(load_config(path), tmp / "results", workers=1, quiet=True)
    return tmp / "results"


def test_table2_numbers_match_the_strides(swept, tmp_path):
    report = make_report(swept, tmp_path)
    table = pd.read_csv(tmp_path / "table2.csv")
    assert list(table.columns) == list(TABLE2_COLUMNS)
    assert table.group.tolist() == ["all", "rolling_only", "toe_only", "both"]
    strides = pd.read_parquet(swept / "strides.parquet")
    ok = strides[strides.status == "ok"]
    phases = {
        "all": np.ones(len(ok), bool),
        "rolling_only": (ok.phases == "rolling").to_numpy(),
        "toe_only": (ok.phases == "toe").to_numpy(),
        "both": (ok.phases.str.contains("rolling") & ok.phases.str.contains("toe")).to_numpy(),
    }
    for row in table.itertuples(index=False):
        pe = ok.PE.to_numpy()[phases[row.group]]
        assert row.n == len(pe) > 1
        assert row.mean == pytest.approx(pe.mean(), rel=1e-12)
        assert row.std == pytest.approx(pe.std(ddof=1), rel=1e-12)
        assert row.max == pytest.approx(pe.max(), rel=1e-15)
        assert (row.paper_mean, row.paper_std, row.paper_max) == PAPER_TABLE2[row.group]
    assert table.n.iloc[0] == table.n.iloc[1:].sum()
    assert table.loc[table.group == "toe_only", "max"].iloc[0] < 1e-6  # toe stance conserves
    counts = pd.read_csv(tmp_path / "status_counts.csv")
    assert counts["count"].sum() == len(strides)
    assert dict(zip(counts.status, counts["count"], strict=True))["ok"] == len(ok)
    assert "| All strides considered |" in report.markdown and "1.88 ± 1.66" in report.markdown


def test_report_files_and_they_are_reproducible(swept, tmp_path):
    first = make_report(swept, tmp_path / "a")
    names = sorted(p.name for p in first.files)
    assert names == ["fig2.png", "fig3.png", "status_counts.csv", "table2.csv", "table2.md"]
    second = make_report(swept, tmp_path / "b")
    for a, b in zip(sorted(first.files), sorted(second.files), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert (tmp_path / "a" / "fig2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_by_a_swept_parameter(swept, tmp_path):
    report = make_report(swept, tmp_path, by="EI")
    table = pd.read_csv(tmp_path / "table2-by-EI.csv")
    assert table.EI.unique().tolist() == [2.0, 2.7859]
    assert len(table) == 8
    whole = pd.read_csv(make_report(swept, tmp_path / "whole").out_dir / "table2.csv")
    assert table.groupby("group", sort=False).n.sum().tolist() == whole.n.tolist()
    assert "EI = 2.7859" in report.markdown
    assert (tmp_path / "fig3-by-EI.png").exists()


def test_report_reads_the_csv_when_there_is_no_parquet(swept, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(swept, copy)
    (copy / "strides.parquet").unlink()
    from_csv = pd.read_csv(make_report(copy, tmp_path / "c").out_dir / "table2.csv")
    from_parquet = pd.read_csv(make_report(swept, tmp_path / "p").out_dir / "table2.csv")
    pd.testing.assert_frame_equal(from_csv, from_parquet)


def test_report_errors(swept, tmp_path):
    with pytest.raises(ReportError, match="no such folder"):
        make_report(tmp_path / "nope")
    with pytest.raises(ReportError, match="no strides.parquet or strides.csv"):
        make_report(tmp_path)
    with pytest.raises(ReportError, match="--by height: must be a model parameter"):
        make_report(swept, tmp_path, by="height")


def test_cli_report(swept, tmp_path):
    run = subprocess.run(
        [sys.executable, "-m", "cpod", "report", str(swept), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "Strides with only toe-stance" in run.stdout and "wrote" in run.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "cpod", "report", str(tmp_path / "none")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("cpod report: error: ")


def test_report_of_bad_folders_is_one_line(swept, tmp_path):
    import shutil

    def broken(name, edit):
        folder = tmp_path / name
        shutil.copytree(swept, folder)
        edit(folder)
        return folder

    cases = {
        "manifest.json: not a cpod sweep manifest": broken(
            "list", lambda f: (f / "manifest.json").write_text("[1]")
        ),
        "not a cpod sweep manifest (no config)": broken(
            "empty", lambda f: (f / "manifest.json").write_text("{}")
        ),
        "strides.parquet: cannot be read": broken(
            "garbage", lambda f: (f / "strides.parquet").write_bytes(b"not parquet")
        ),
    }

    def csv_only(folder, change):
        (folder / "strides.parquet").unlink()
        table = pd.read_csv(folder / "strides.csv")
        change(table).to_csv(folder / "strides.csv", index=False)

    cases["column 'PE' is not numeric"] = broken(
        "text", lambda f: csv_only(f, lambda t: t.assign(PE="lots"))
    )
    cases["has no 'mass' column"] = broken(
        "nomass", lambda f: csv_only(f, lambda t: t.drop(columns="mass"))
    )
    for words, folder in cases.items():
        with pytest.raises(ReportError, match=words.replace("(", r"\(").replace(")", r"\)")):
            make_report(folder, tmp_path / "out" / folder.name)
    (tmp_path / "a-file").write_text("")
    with pytest.raises(ReportError, match="cannot write the report there"):
        make_report(swept, tmp_path / "a-file")


def test_by_needs_a_parameter_that_was_swept(swept, tmp_path):
    with pytest.raises(ReportError, match="--by mass: not swept"):
        make_report(swept, tmp_path, by="mass")


def test_force_removes_the_reports_of_the_results_it_replaces(swept, tmp_path):
    import shutil

    folder = tmp_path / "results"
    shutil.copytree(swept, folder)
    make_report(folder)
    assert (folder / "table2.md").exists() and (folder / "fig2.png").exists()
    other = tmp_path / "other.yaml"
    other.write_text("grid: {height: [0.36], speed: [0.7], angle: [35]}\n")
    run_sweep(load_config(other), folder, workers=1, force=True, quiet=True)
    assert not list(folder.glob("table2*")) and not list(folder.glob("fig*.png"))
    assert len(pd.read_parquet(folder / "strides.parquet")) == 1
