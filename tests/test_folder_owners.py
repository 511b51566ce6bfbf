"""A command replaces only what it wrote: a folder is one command's output (a sweep's
results with the reports made from them, a report's, a gait family's), and no
command writes into a folder another command's output is in."""

import json

import pytest

from cpod.cli import main

SWEEP = "name: one\ngrid: {height: [0.36], speed: [0.7], angle: [35]}\n"
GAITS = """
name: seyfarth
model: {kind: slip}
params: {mass: 80, leg_length: 1.0, stiffness: 20000}
gait: {angle: 22.0, energy: 1784.8, guess: 0.94}
family: {parameter: angle, start: 22.0, stop: 22.5, step: 0.25}
"""


def cpod(capsys, *args):
    with pytest.raises(SystemExit) as exit_info:
        main([str(a) for a in args])
    captured = capsys.readouterr()
    return exit_info.value.code, captured.err


@pytest.fixture
def configs(tmp_path):
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    (tmp_path / "gaits.yaml").write_text(GAITS)
    return tmp_path / "sweep.yaml", tmp_path / "gaits.yaml"


def files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def assert_refused(result, command, owner):
    code, err = result
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"{command}: error: ") and f"holds the output of {owner}" in err


def test_a_sweep_with_force_keeps_a_gait_family(capsys, configs, tmp_path):
    sweep, gaits = configs
    family = tmp_path / "family"
    assert cpod(capsys, "gaits", gaits, "--out", family)[0] == 0
    assert json.loads((family / "report.json").read_text())["made_by"] == "cpod gaits"
    before = files(family)
    for force in ([], ["--force"]):
        result = cpod(capsys, "sweep", sweep, "--out", family, "--quiet", *force)
        assert_refused(result, "cpod sweep", "cpod gaits")
        assert files(family) == before
    assert cpod(capsys, "sweep", sweep, "--out", tmp_path / "results", "--quiet")[0] == 0
    result = cpod(capsys, "report", tmp_path / "results", "--out", family)
    assert_refused(result, "cpod report", "cpod gaits")
    assert files(family) == before
    assert cpod(capsys, "gaits", gaits, "--out", family)[0] == 0  # (its own: replaced)


def test_gaits_and_reports_stay_out_of_another_commands_folder(capsys, configs, tmp_path):
    sweep, gaits = configs
    results, other, reports = tmp_path / "results", tmp_path / "other", tmp_path / "reports"
    for folder in (results, other):
        assert cpod(capsys, "sweep", sweep, "--out", folder, "--quiet")[0] == 0
    assert cpod(capsys, "report", results)[0] == 0  # (into its own results: the design's)
    assert cpod(capsys, "report", results, "--out", reports)[0] == 0
    before = {folder: files(folder) for folder in (results, other, reports)}
    assert_refused(cpod(capsys, "gaits", gaits, "--out", results), "cpod gaits", "cpod sweep")
    assert_refused(cpod(capsys, "gaits", gaits, "--out", reports), "cpod gaits", "cpod report")
    assert_refused(
        cpod(capsys, "report", results, "--out", other), "cpod report", "cpod sweep"
    )  # (the reports of one sweep's results in another's: its --force would remove them)
    result = cpod(capsys, "sweep", sweep, "--out", reports, "--quiet", "--force")
    assert_refused(result, "cpod sweep", "cpod report")
    assert {folder: files(folder) for folder in (results, other, reports)} == before


def test_a_gait_family_an_earlier_version_recorded_is_the_gaits(capsys, configs, tmp_path):
    """Before, cpod gaits recorded its files as made by cpod report."""
    sweep, gaits = configs
    family = tmp_path / "family"
    family.mkdir()
    (family / "gaits.csv").write_text("an earlier family\n")
    record = {"made_by": "cpod report", "files": ["gaits.csv", "gaits.png"]}
    (family / "report.json").write_text(json.dumps(record))
    result = cpod(capsys, "sweep", sweep, "--out", family, "--quiet", "--force")
    assert_refused(result, "cpod sweep", "cpod gaits")
    assert (family / "gaits.csv").read_text() == "an earlier family\n"
    assert cpod(capsys, "gaits", gaits, "--out", family)[0] == 0
    assert json.loads((family / "report.json").read_text())["made_by"] == "cpod gaits"


def test_the_lock_names_the_command_that_holds_it(tmp_path):
    from cpod.output_folder import GAITS, FolderLock, FolderRefused

    held = FolderLock(tmp_path, GAITS)
    held.acquire()
    try:
        with pytest.raises(FolderRefused, match="another cpod gaits is writing there"):
            FolderLock(tmp_path).acquire()
    finally:
        held.release()


def test_a_clones_results_folder_takes_its_sweep_again(capsys, configs, tmp_path):
    # results/ commits a sweep's reports, not its manifest and tables: the folder holds
    # only a report, made from the results swept there, and make reproduce sweeps it.
    sweep, _ = configs
    results = tmp_path / "results"
    assert cpod(capsys, "sweep", sweep, "--out", results, "--quiet")[0] == 0
    assert cpod(capsys, "report", results)[0] == 0
    assert json.loads((results / "report.json").read_text())["of"] == "."
    for name in ("manifest.json", "strides.csv", "strides.parquet"):
        (results / name).unlink()
    report = set(files(results))
    assert cpod(capsys, "sweep", sweep, "--out", results, "--quiet", "--force")[0] == 0
    assert cpod(capsys, "report", results)[0] == 0  # (--force took the old report away)
    assert report <= set(files(results))
    # A report of another folder's results is no sweep's: refused as before.
    reports = tmp_path / "reports"
    assert cpod(capsys, "report", results, "--out", reports)[0] == 0
    assert "of" not in json.loads((reports / "report.json").read_text())
    result = cpod(capsys, "sweep", sweep, "--out", reports, "--quiet", "--force")
    assert_refused(result, "cpod sweep", "cpod report")
