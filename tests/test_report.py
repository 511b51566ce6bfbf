"""cpod report: Table 2's numbers against the sweep's own strides, the files, --by;
what it reads is checked, and it writes only over files a report wrote."""

import shutil
import textwrap

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from cpod.cli import main
from cpod.models.cpod import PAPER_TABLE2
from cpod.output_folder import file_record, read_json, read_report_record, write_json
from cpod.report.report import ReportError, make_report, make_reports
from cpod.report.results import STRIDES_SCHEMA, load_results
from cpod.report.table2 import TABLE2_COLUMNS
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
REPORT_FILES = ["fig2.png", "fig3.png", "ledger.csv", "status_counts.csv", "table2.csv"]
REPORT_FILES.append("table2.md")


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    path = tmp / "small.yaml"
    path.write_text(textwrap.dedent(CONFIG))
    run_sweep(load_config(path), tmp / "results", workers=1, quiet=True)
    return tmp / "results"


@pytest.fixture(scope="module")
def reported(swept, tmp_path_factory):
    """A report of ``swept``, made once."""
    return make_report(swept, tmp_path_factory.mktemp("reported"))


def copy_of(swept, folder):
    shutil.copytree(swept, folder)
    return folder


def rewrite(folder, change, name="strides.parquet", recount=False):
    """Write ``change(table)`` over a table of ``folder`` and record the new file in
    the manifest (with ``recount``, its rows and statuses too), as a sweep would."""
    path = folder / name
    parquet = name == "strides.parquet"
    table = change(pq.read_table(path) if parquet else pa_csv.read_csv(path))
    pq.write_table(table, path) if parquet else pa_csv.write_csv(table, path)
    manifest = read_json(folder / "manifest.json")
    manifest["outputs"][name] = file_record(path)
    if recount:
        status = table["status"].to_pylist()
        manifest["n_strides"] = len(status)
        manifest["status_counts"] = {s: status.count(s) for s in sorted(set(status))}
    write_json(folder / "manifest.json", manifest)
    return folder


def test_table2_numbers_match_the_strides(swept, reported):
    table = pd.read_csv(reported.out_dir / "table2.csv")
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
    counts = pd.read_csv(reported.out_dir / "status_counts.csv")
    assert counts["count"].sum() == len(strides)
    assert dict(zip(counts.status, counts["count"], strict=True))["ok"] == len(ok)
    assert "| All strides considered |" in reported.markdown
    assert "1.88 ± 1.66" in reported.markdown


def test_report_files_are_recorded_and_reproducible(swept, reported, tmp_path):
    assert sorted(p.name for p in reported.files) == REPORT_FILES
    assert read_report_record(reported.out_dir) == REPORT_FILES
    assert (reported.out_dir / "fig2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = make_report(swept, copy_of(reported.out_dir, tmp_path / "again"))  # replaces them
    for a, b in zip(sorted(reported.files), sorted(again.files), strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert read_report_record(again.out_dir) == REPORT_FILES


def test_report_by_a_swept_parameter(swept, reported, tmp_path):
    out = copy_of(reported.out_dir, tmp_path / "out")
    report = make_report(swept, out, by="EI")
    table = pd.read_csv(out / "table2-by-EI.csv")
    assert table.EI.unique().tolist() == [2.0, 2.7859]
    assert len(table) == 8
    whole = pd.read_csv(out / "table2.csv")
    assert table.groupby("group", sort=False).n.sum().tolist() == whole.n.tolist()
    assert "EI = 2.7859" in report.markdown
    assert (out / "fig3-by-EI.png").exists()
    assert read_report_record(out) == sorted(
        REPORT_FILES
        + ["fig3-by-EI.png", "ledger-by-EI.csv", "status_counts-by-EI.csv"]
        + ["table2-by-EI.csv", "table2-by-EI.md"]
    )


def test_the_csv_reads_as_the_parquet(swept, tmp_path):
    copy = copy_of(swept, tmp_path / "copy")
    (copy / "strides.parquet").unlink()
    from_csv, _ = load_results(copy)
    from_parquet, _ = load_results(swept)
    pd.testing.assert_frame_equal(from_csv, from_parquet)
    assert from_parquet.dtypes["toe_to_rolling"] == np.dtype(bool)
    assert (from_parquet.stride_class == "").sum() == (from_parquet.status != "ok").sum()


def test_the_schema_is_the_one_a_sweep_writes(swept):
    written = pq.read_schema(swept / "strides.parquet")
    decoded = [
        (f.name, f.type.value_type if pa.types.is_dictionary(f.type) else f.type) for f in written
    ]
    assert decoded == [(f.name, f.type) for f in STRIDES_SCHEMA]
    header = (swept / "strides.csv").read_text().splitlines()[0]
    assert header.replace('"', "").split(",") == STRIDES_SCHEMA.names


def test_report_errors(swept, tmp_path):
    with pytest.raises(ReportError, match="no such folder"):
        make_report(tmp_path / "nope")
    with pytest.raises(ReportError, match="no strides.parquet or strides.csv"):
        make_report(tmp_path)
    with pytest.raises(ReportError, match="--by height: must be a parameter of the sweep.s model"):
        make_report(swept, tmp_path, by="height")
    with pytest.raises(ReportError, match="--by mass: not swept"):
        make_report(swept, tmp_path, by="mass")
    assert list(tmp_path.iterdir()) == []


def test_cli_report(swept, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_code:
        main(["report", str(swept), "--out", str(tmp_path / "out")])
    stdout = capsys.readouterr().out
    assert exit_code.value.code == 0
    assert "Strides with only toe-stance" in stdout and "wrote" in stdout
    flipped = copy_of(swept, tmp_path / "flipped")
    data = bytearray((flipped / "strides.parquet").read_bytes())
    data[len(data) // 2] ^= 0x10
    (flipped / "strides.parquet").write_bytes(data)
    for folder, words in ((tmp_path / "none", "no such folder"), (flipped, "CRC-32")):
        with pytest.raises(SystemExit) as exit_code:
            main(["report", str(folder)])
        stderr = capsys.readouterr().err
        assert exit_code.value.code == 2 and stderr.startswith("cpod report: error: ")
        assert words in stderr and len(stderr.splitlines()) == 1


@pytest.mark.parametrize("name, n_flips", [("strides.parquet", 300), ("strides.csv", 100)])
def test_every_flipped_byte_is_refused(swept, tmp_path, name, n_flips):
    """One changed byte anywhere in the table read (header, data, footer) is refused:
    the CRC-32 of the whole file sees any change of up to 32 bits."""
    folder = copy_of(swept, tmp_path / "flipped")
    if name == "strides.csv":
        (folder / "strides.parquet").unlink()
    path = folder / name
    original = path.read_bytes()
    rng = np.random.default_rng(12)
    ends = [*range(64), *range(len(original) - 64, len(original))]
    positions = sorted({*ends, *rng.integers(0, len(original), n_flips).tolist()})
    out = tmp_path / "out"
    for position in positions:
        data = bytearray(original)
        data[position] ^= int(rng.integers(1, 256))
        path.write_bytes(data)
        with pytest.raises(ReportError) as refused:
            make_report(folder, out)
        message = str(refused.value)
        assert message.startswith(f"{path}: ") and "\n" not in message, position
    for changed in (original[:-1], original + b"\n", b""):
        path.write_bytes(changed)
        with pytest.raises(ReportError, match="bytes where the manifest records"):
            make_report(folder, out)
    assert not out.exists()


def test_what_does_not_match_the_manifest_or_the_schema_is_refused(swept, tmp_path):
    """Tables the manifest records (as if a faulty sweep had written them) are refused
    all the same when their columns, types or rows are not a sweep's."""

    def case(name, change, table="strides.parquet", recount=False):
        folder = copy_of(swept, tmp_path / name)
        if table == "strides.csv":
            (folder / "strides.parquet").unlink()
        return rewrite(folder, change, table, recount)

    def column(table, name, values):
        return table.set_column(table.schema.get_field_index(name), name, values)

    text_pe = pa.array(["lots"] * 2574)
    cases = {
        "strides.parquet: column 'PE' is string, not double": case(
            "text", lambda t: column(t, "PE", text_pe)
        ),
        "strides.parquet: the table has no 'mass' column": case(
            "nomass", lambda t: t.drop_columns("mass")
        ),
        "strides.parquet: the table has an unknown column 'x'": case(
            "extra", lambda t: t.append_column("x", pa.array([1.0] * 2574))
        ),
        "strides.parquet: column 'status' has empty values": case(
            "null", lambda t: column(t, "status", pa.nulls(2574, pa.string()))
        ),
        "strides.parquet: 2573 strides where the manifest records 2574": case(
            "short", lambda t: t.slice(1)
        ),
        "strides.parquet: unknown status 'good'": case(
            "unknown", lambda t: column(t, "status", pa.array(["good"] * 2574)), recount=True
        ),
        "strides.parquet: 0 strides of status 'fall' where the manifest records": case(
            "counts", lambda t: column(t, "status", pa.array(["ok"] * 2574))
        ),
        "strides.csv: cannot be read: ": case(
            "csv", lambda t: column(t, "PE", text_pe), table="strides.csv"
        ),
    }
    folder = copy_of(swept, tmp_path / "garbage")
    (folder / "strides.parquet").write_bytes(b"not parquet")
    cases["strides.parquet: 11 bytes where the manifest records"] = folder
    for name, manifest in (("list", "[1]"), ("empty", "{}")):
        folder = copy_of(swept, tmp_path / name)
        (folder / "manifest.json").write_text(manifest)
        cases["manifest.json: not a whole cpod sweep manifest"] = folder
    folder = copy_of(swept, tmp_path / "nosolver")
    manifest = read_json(folder / "manifest.json")
    del manifest["config"]["solver"]
    write_json(folder / "manifest.json", manifest)
    cases["manifest.json: the config has no valid solver.integrator"] = folder
    folder = copy_of(swept, tmp_path / "nomanifest")
    (folder / "manifest.json").unlink()
    cases["nomanifest: no manifest.json (run cpod sweep first)"] = folder
    for words, folder in cases.items():
        with pytest.raises(ReportError) as refused:
            make_report(folder, tmp_path / "out")
        assert words in str(refused.value) and "\n" not in str(refused.value)
    assert not (tmp_path / "out").exists()
    (tmp_path / "a-file").write_text("")
    with pytest.raises(ReportError, match="cannot write the report there"):
        make_report(swept, tmp_path / "a-file")


def test_files_that_no_report_wrote_are_never_replaced(swept, reported, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "fig3.png").write_bytes(b"mine")
    with pytest.raises(ReportError) as refused:
        make_report(swept, out)
    assert str(refused.value) == (
        f"{out / 'fig3.png'}: not written by cpod report (not in report.json); "
        "move it away or use --out"
    )
    assert [p.name for p in out.iterdir()] == ["fig3.png"]
    assert (out / "fig3.png").read_bytes() == b"mine"
    ours = copy_of(reported.out_dir, tmp_path / "ours")  # a report's files, but one
    (ours / "table2.md").unlink()
    (ours / "table2.md").write_text("my notes")
    write_json(ours / "report.json", {"made_by": "cpod report", "files": ["table2.csv"]})
    with pytest.raises(ReportError, match="status_counts.csv: not written by cpod report"):
        make_report(swept, ours)
    (ours / "report.json").write_text('{"notes": "mine"}')
    with pytest.raises(ReportError, match="report.json: not a cpod report record"):
        make_report(swept, ours)
    assert (ours / "table2.md").read_text() == "my notes"


def test_an_earlier_reports_fig2_goes_when_there_is_no_ok_stride(swept, reported, tmp_path):
    folder = copy_of(swept, tmp_path / "no-ok")
    rewrite(folder, lambda t: t.filter(pa.compute.not_equal(t["status"], "ok")), recount=True)
    out = copy_of(reported.out_dir, tmp_path / "out")
    report = make_report(folder, out)
    assert "fig2.png" not in [p.name for p in report.files] and not (out / "fig2.png").exists()
    assert read_report_record(out) == REPORT_FILES  # (fig2.png stays recorded: harmless)


def test_several_reports_never_write_into_one_folder(swept, tmp_path):
    a = copy_of(swept, tmp_path / "a" / "results")
    b = copy_of(swept, tmp_path / "b" / "results")
    out = tmp_path / "out"
    with pytest.raises(ReportError, match=r"both would be reported into .*out/results"):
        make_reports([a, b], out)
    with pytest.raises(ReportError, match="given twice"):
        make_reports([a, b.parent.parent / "a" / ".." / "a" / "results"])
    with pytest.raises(ReportError, match="given twice"):
        make_reports([a, a], out)
    assert not out.exists() and read_report_record(a) is None
    c = copy_of(swept, tmp_path / "c")
    reports = make_reports([a, c], out, by="EI")
    assert [r.out_dir for r in reports] == [out / "results", out / "c"]
    assert [r.files[0].name for r in reports] == ["table2-by-EI.csv"] * 2


def test_force_removes_the_reports_of_the_results_it_replaces(swept, tmp_path):
    folder = copy_of(swept, tmp_path / "results")
    make_report(folder, by="EI")
    assert (folder / "table2-by-EI.md").exists() and (folder / "report.json").exists()
    other = tmp_path / "other.yaml"
    other.write_text("grid: {height: [0.36], speed: [0.7], angle: [35]}\n")
    run_sweep(load_config(other), folder, workers=1, force=True, quiet=True)
    assert not list(folder.glob("table2*")) and not list(folder.glob("fig*.png"))
    assert len(pd.read_parquet(folder / "strides.parquet")) == 1


SLIP_CONFIG = """
name: slip-small
model: {kind: slip}
params: {damping: 0.5}
grid:
  height: {start: 1.05, stop: 1.3, num: 4, scale: leg_length}
  speed: [0.5, 1.0, 1.5]
  angle: [5, 15, 25]
  stiffness: [200, 400]
"""


def test_a_slip_sweep_reports_one_group_and_its_ledger(tmp_path):
    path = tmp_path / "slip.yaml"
    path.write_text(textwrap.dedent(SLIP_CONFIG))
    run_sweep(load_config(path), tmp_path / "results", workers=1, quiet=True)
    strides, _ = load_results(tmp_path / "results")
    assert {"leg_length", "stiffness", "damping", "hip_torque"} <= set(strides.columns)
    assert "r0" not in strides.columns
    ok = strides[strides.status == "ok"]
    assert len(ok) > 10 and (ok.phases == "stance").all() and (ok.W_damping > 0).all()
    # the ledger closes for every stride of the sweep
    assert (ok.E_model.abs() <= 1e-9 * ok.E0).all()
    report = make_report(tmp_path / "results", tmp_path / "out")
    table = pd.read_csv(tmp_path / "out" / "table2.csv")
    assert table.group.tolist() == ["all"] and table.n.tolist() == [len(ok)]
    assert table.paper_mean.isna().all()
    ledger = pd.read_csv(tmp_path / "out" / "ledger.csv")
    assert ledger.W_damping_mean.iloc[0] == pytest.approx(ok.W_damping.mean(), rel=1e-12)
    assert ledger.W_damping_max.iloc[0] == ok.W_damping.max()
    assert "Energy ledger" in report.markdown
    make_report(tmp_path / "results", tmp_path / "by", by="stiffness")
    by = pd.read_csv(tmp_path / "by" / "table2-by-stiffness.csv")
    assert by.stiffness.tolist() == [200.0, 400.0]
    with pytest.raises(
        ReportError, match=r"--by r0: must be a parameter of the sweep's model \(slip\)"
    ):
        make_report(tmp_path / "results", tmp_path / "by", by="r0")


def test_pictures_ask_the_model_how_to_draw_its_leg_and_name_its_phases():
    import math

    from cpod.models import cpod as cpod_model
    from cpod.models import slip as slip_model
    from cpod.report.stride_plot import leg_points, phase_legend

    assert phase_legend(cpod_model) == "I flight, II rolling stance, III toe stance"
    assert phase_legend(slip_model) == "I flight, II stance"
    flight = {"x": 0.0, "y": 0.5, "leg_angle": 0.0, "phase": "flight", "r": 0.19,
              "contact_x": math.nan}  # fmt: skip
    for params in (cpod_model.Params(), slip_model.Params()):  # (both legs 0.38 m long)
        xs, ys = leg_points(flight, params)
        assert (xs[0], ys[0]) == pytest.approx((0.0, 0.5)), params  # the hip
        assert (xs[-1], ys[-1]) == pytest.approx((0.0, 0.5 - 0.38)), params  # the foot
    stance = {**flight, "phase": "stance", "contact_x": 0.1}
    xs, ys = leg_points(stance, slip_model.Params())
    assert (xs[-1], ys[-1]) == pytest.approx((0.1, 0.0))
