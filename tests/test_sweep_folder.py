"""The output folder: only cpod's files are touched, what is read back is verified,
one sweep at a time, and a sweep stopped at any moment loses nothing."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpod.output_folder import FolderLock, FolderRefused
from cpod.sweep.config import load_config
from cpod.sweep.runner import SweepRefused, run_sweep
from tests.test_sweep import GRID, TABLES, same_tables, write

# Slow strides (the scipy path, a few ms each), so that a sweep lasts long enough to
# be stopped part-way; 25 chunks of 10 strides.
SLOW = """
name: slow
solver: {integrator: scipy}
grid:
  height: {start: 1.9, stop: 1.9, num: 1, scale: r0}
  speed: {start: -3, stop: 3, num: 25, scale: r0}
  angle: {start: -30, stop: 30, num: 10}
"""
N_SLOW = 25 * 10


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    config = load_config(write(tmp, GRID))
    run_sweep(config, tmp / "out", workers=2, quiet=True)
    return config, tmp / "out"


def copy_of(out: Path, tmp_path: Path, name: str = "o") -> Path:
    shutil.copytree(out, tmp_path / name)
    return tmp_path / name


# --- never touch what cpod did not make -------------------------------------------


@pytest.mark.parametrize("force", [False, True])
def test_a_users_file_in_the_output_folder_is_refused_and_kept(reference, tmp_path, force):
    config, _ = reference
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "strides.csv").write_text("my own data\n")
    with pytest.raises(FolderRefused, match=r"holds files cpod did not write \(.*strides.csv"):
        run_sweep(config, tmp_path / "o", force=force, quiet=True)
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["strides.csv"]  # no lock either
    assert (tmp_path / "o" / "strides.csv").read_text() == "my own data\n"


@pytest.mark.parametrize("manifest", [None, b"", b'{"config_hash": "ab', b"null", b"[]"])
@pytest.mark.parametrize("force", [False, True])
def test_results_whose_manifest_is_gone_or_not_one_are_refused(
    reference, tmp_path, manifest, force
):
    """Without a manifest, strides.* cannot be told from a user's files."""
    config, out = reference
    folder = copy_of(out, tmp_path)
    if manifest is None:
        (folder / "manifest.json").unlink()
    else:
        (folder / "manifest.json").write_bytes(manifest)
    other = load_config(write(tmp_path, GRID.replace("num: 7", "num: 3")))
    before = {name: (folder / name).read_bytes() for name in TABLES}
    with pytest.raises(FolderRefused, match="strides"):
        run_sweep(other, folder, force=force, quiet=True)
    assert {name: (folder / name).read_bytes() for name in TABLES} == before


def test_force_replaces_cpods_results_and_reports_only(reference, tmp_path):
    from cpod.output_folder import write_report_record

    config, out = reference
    folder = copy_of(out, tmp_path)
    (folder / "table2.csv").write_text("a report of the old results")
    write_report_record(folder, ["table2.csv"])
    other = load_config(write(tmp_path, GRID.replace("num: 7", "num: 3")))
    with pytest.raises(SweepRefused, match="different config"):
        run_sweep(other, folder, quiet=True)
    assert same_tables(folder, out)
    (folder / "notes.txt").write_text("a user's notes")
    with pytest.raises(FolderRefused, match="notes.txt"):
        run_sweep(other, folder, force=True, quiet=True)
    (folder / "notes.txt").unlink()
    report = run_sweep(other, folder, force=True, quiet=True)
    assert report.n_strides == 3 * 9 * 11 * 2
    assert sorted(p.name for p in folder.iterdir()) == [
        ".cpod.lock", "manifest.json", "strides.csv", "strides.parquet",
    ]  # fmt: skip


def test_a_foreign_file_among_the_chunks_is_refused(reference, tmp_path):
    config, out = reference
    (tmp_path / "o" / "chunks").mkdir(parents=True)
    (tmp_path / "o" / "chunks" / "plan.json").write_text(
        json.dumps({"config_hash": config.hash, "kernel": "k", "tables": "t", "n_strides": 1})
    )
    (tmp_path / "o" / "chunks" / "data.npy").write_bytes(b"mine")
    with pytest.raises(FolderRefused, match="data.npy"):
        run_sweep(config, tmp_path / "o", quiet=True)
    (tmp_path / "o" / "chunks" / "data.npy").unlink()
    (tmp_path / "o" / "chunks" / "plan.json").write_text("{not json")  # then not a plan
    with pytest.raises(FolderRefused, match="chunks"):
        run_sweep(config, tmp_path / "o", force=True, quiet=True)


@pytest.mark.parametrize(
    "plant",
    [
        "folder named strides.csv",
        "folder named like a temporary file",
        "a report.json cpod did not write",
        "a report.json naming the tables",
        "a report.json naming the lock",
        "folder named .cpod.lock",
        "link named .cpod.lock",
    ],
)
@pytest.mark.parametrize("force", [False, True])
def test_what_only_looks_like_cpods_is_refused_and_kept(reference, tmp_path, plant, force):
    config, out = reference
    folder = copy_of(out, tmp_path)
    user = tmp_path / "users"
    user.mkdir()
    (user / "data.txt").write_text("precious")
    if plant == "folder named strides.csv":
        (folder / "strides.csv").unlink()
        shutil.copytree(user, folder / "strides.csv")
    elif plant == "folder named like a temporary file":
        shutil.copytree(user, folder / f".notes.1.{'ab' * 16}.tmp")
    elif plant.startswith("a report.json"):
        names = {"cpod did not write": ["data"], "naming the tables": ["strides.csv"],
                 "naming the lock": [".cpod.lock"]}[plant.split(" ", 2)[2]]  # fmt: skip
        made_by = {} if "did not write" in plant else {"made_by": "cpod report"}
        (folder / "report.json").write_text(json.dumps({**made_by, "files": names}))
        shutil.copytree(user, folder / "data")
    elif plant == "folder named .cpod.lock":
        (folder / ".cpod.lock").unlink()
        shutil.copytree(user, folder / ".cpod.lock")
    else:
        (folder / ".cpod.lock").unlink()
        (folder / ".cpod.lock").symlink_to(tmp_path / "target")
    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    with pytest.raises(FolderRefused, match="holds files cpod did not write"):
        run_sweep(config, folder, force=force, quiet=True)
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before
    assert not (tmp_path / "target").exists()


def test_a_sweep_killed_as_it_starts_its_chunks_is_resumed(reference, tmp_path):
    """Its chunks folder appears whole, with the plan: one killed before is still a
    temporary folder of cpod's, removed by the next run."""
    config, out = reference
    staging = tmp_path / "o" / f".chunks.1.{'cd' * 16}.tmp"
    staging.mkdir(parents=True)
    (staging / "plan.json").write_text("{}")
    assert run_sweep(config, tmp_path / "o", quiet=True).computed > 0
    assert not staging.exists() and same_tables(tmp_path / "o", out)


def test_an_output_folder_inside_a_sweeps_chunks_is_refused(reference, tmp_path):
    config, _ = reference
    (tmp_path / "o" / "chunks").mkdir(parents=True)
    (tmp_path / "o" / "chunks" / "plan.json").write_text("{}")
    with pytest.raises(FolderRefused, match="inside the chunks folder of a sweep"):
        run_sweep(config, tmp_path / "o" / "chunks" / "sub", quiet=True)


def test_an_out_through_a_missing_folder_is_checked_where_it_leads(reference, tmp_path):
    config, _ = reference
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FolderRefused, match="notes.txt"):
        run_sweep(config, tmp_path / "new" / "..", quiet=True)
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("name", ["chunks", f".chunks.1.{'ef' * 16}.tmp"])
def test_a_link_named_like_a_chunks_folder_is_refused_and_not_followed(reference, tmp_path, name):
    config, _ = reference
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "plan.json").write_text("{}")
    (victim / "rows-000000000000-000000000010-00000000.arrow").write_text("mine")
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / name).symlink_to(victim)
    with pytest.raises(FolderRefused, match="holds files cpod did not write"):
        run_sweep(config, tmp_path / "o", quiet=True)
    assert sorted(p.name for p in victim.iterdir()) == [
        "plan.json", "rows-000000000000-000000000010-00000000.arrow",
    ]  # fmt: skip


def test_a_report_into_a_sweeps_chunks_is_refused(reference, tmp_path):
    from cpod.report.report import ReportError, make_report

    _, out = reference
    (tmp_path / "o" / "chunks").mkdir(parents=True)
    (tmp_path / "o" / "chunks" / "plan.json").write_text("{}")
    with pytest.raises(ReportError, match="inside the chunks folder of a sweep"):
        make_report(out, tmp_path / "o" / "chunks")
    assert [p.name for p in (tmp_path / "o" / "chunks").iterdir()] == ["plan.json"]


# --- verify what is read back -------------------------------------------------------


def damaged_copies(data: bytes) -> list[bytes]:
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0x10
    return [data[: len(data) // 2], bytes(flipped), data[:100] + bytes(100) + data[200:], b""]


@pytest.mark.parametrize("name", TABLES)
def test_damaged_tables_are_computed_again(reference, tmp_path, name):
    config, out = reference
    for i, damaged in enumerate(damaged_copies((out / name).read_bytes())):
        folder = copy_of(out, tmp_path, f"o{i}")
        (folder / name).write_bytes(damaged)
        again = run_sweep(config, folder, quiet=True)
        assert not again.up_to_date and again.computed == again.n_strides
        assert same_tables(folder, out)


def test_damaged_chunks_are_computed_again(reference, tmp_path, monkeypatch):
    """A resumed sweep checks every stored chunk (checksum, schema, rows) first."""
    import cpod.sweep.runner as runner
    from cpod.sweep.chunks import ChunkStore

    config, out = reference
    folder = tmp_path / "o"
    real_remove = ChunkStore.remove
    monkeypatch.setattr(ChunkStore, "remove", lambda self: None)  # keep the chunks
    run_sweep(config, folder, workers=1, chunk_size=100, quiet=True)
    monkeypatch.setattr(ChunkStore, "remove", real_remove)
    chunks = sorted((folder / "chunks").glob("rows-*.arrow"))
    assert len(chunks) == 14
    for path, damaged in zip(chunks[1:5], damaged_copies(chunks[0].read_bytes()), strict=True):
        path.write_bytes(damaged)
    renamed = chunks[6].with_name(chunks[6].name[:-14] + "00000000.arrow")
    chunks[6].rename(renamed)  # a checksum that is not the file's
    # a whole chunk of the same rows, from a sweep of another config
    from cpod.sweep.chunks import read_chunk, save_chunk

    table = read_chunk(chunks[7], config.hash)
    chunks[7].unlink()
    save_chunk(folder / "chunks", 700, table, "another config's hash")
    for name in ("manifest.json", *TABLES):
        (folder / name).unlink()
    computed = []
    real = runner.run_chunk
    monkeypatch.setattr(
        runner, "run_chunk", lambda start, inputs, *a: computed.append(len(inputs)) or
        real(start, inputs, *a)
    )  # fmt: skip
    report = run_sweep(config, folder, workers=1, chunk_size=100, quiet=True)
    assert sum(computed) == report.computed == 6 * 100
    assert same_tables(folder, out)


# --- one sweep per folder ------------------------------------------------------------


def test_a_second_sweep_into_a_folder_being_written_is_refused(reference, tmp_path):
    config, _ = reference
    (tmp_path / "o").mkdir()
    lock = FolderLock(tmp_path / "o")
    lock.acquire()
    try:
        with pytest.raises(FolderRefused, match="another cpod sweep is writing there"):
            run_sweep(config, tmp_path / "o", quiet=True)
    finally:
        lock.release()
    assert run_sweep(config, tmp_path / "o", quiet=True).computed > 0


# --- stopped at any moment -----------------------------------------------------------


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("slow")
    config = load_config(write(tmp, SLOW))
    run_sweep(config, tmp / "out", workers=2, executor="thread", chunk_size=10, quiet=True)
    return tmp / "out"


def slow_sweep(tmp_path: Path, executor: str, **popen) -> tuple[subprocess.Popen, Path, list]:
    out = tmp_path / "o"
    args = [sys.executable, "-m", "cpod", "sweep", str(write(tmp_path, SLOW)), "--out",
            str(out), "--workers", "2", "--chunk-size", "10", "--executor", executor,
            "--quiet"]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)  # fmt: skip
    return proc, out, args


def chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("rows-*.arrow")) if (out / "chunks").is_dir() else []


def wait_for_chunks(out: Path, proc: subprocess.Popen, at_least: int) -> None:
    deadline = time.time() + 60
    while len(chunk_files(out)) < at_least:
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "the sweep made no progress"
        time.sleep(0.02)


def children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_resume_after_sigkill_computes_only_what_is_missing(slow_reference, tmp_path):
    proc, out, args = slow_sweep(tmp_path, "thread", start_new_session=True)
    wait_for_chunks(out, proc, at_least=5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = chunk_files(out)
    kept_rows = sum(int(p.name.split("-")[2]) - int(p.name.split("-")[1]) for p in kept)
    assert 5 <= len(kept) < 25 and not (out / "strides.csv").exists()
    resumed = subprocess.run(args, capture_output=True, text=True)  # (the lock is not stale)
    assert resumed.returncode == 0, resumed.stderr
    assert int(resumed.stdout.split("; ")[1].split()[0]) == N_SLOW - kept_rows
    assert same_tables(out, slow_reference)
    assert sorted(p.name for p in out.iterdir()) == [
        ".cpod.lock", "manifest.json", "strides.csv", "strides.parquet",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("executor", "signum"), [("thread", signal.SIGINT), ("process", signal.SIGTERM)]
)
def test_a_signal_stops_with_one_line_and_nothing_is_lost(
    slow_reference, tmp_path, executor, signum
):
    proc, out, args = slow_sweep(tmp_path, executor)
    wait_for_chunks(out, proc, at_least=3)
    workers = children(proc.pid)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum
    assert err.count("\n") == 1 and "interrupted" in err, err
    saved = sum(int(p.name.split("-")[2]) - int(p.name.split("-")[1]) for p in chunk_files(out))
    assert f"interrupted: {saved} of {N_SLOW} strides are saved" in err
    time.sleep(0.3)
    assert not any(alive(pid) for pid in workers)
    # the rerun of a stopped sweep (threads gave their chunks up mid-way), as after SIGKILL
    assert subprocess.run(args, capture_output=True).returncode == 0
    assert same_tables(out, slow_reference)


def test_workers_die_with_a_parent_killed_by_sigkill(tmp_path):
    proc, out, _ = slow_sweep(tmp_path, "process")
    wait_for_chunks(out, proc, at_least=2)
    workers = children(proc.pid)
    assert workers
    proc.kill()
    proc.communicate()
    deadline = time.time() + 5
    while any(alive(pid) for pid in workers) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(alive(pid) for pid in workers)
