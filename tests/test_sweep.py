"""cpod sweep end to end: outputs, determinism, executors, resume, failures."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cpod import simulate_stride
from cpod.sweep.config import load_config
from cpod.sweep.points import count_strides
from cpod.sweep.runner import run_sweep
from cpod.sweep.table import RESULT_COLUMNS, ROW_LAYOUT

GRID = """
name: demo
grid:
  height: {start: 1.0, stop: 2.0, num: 7, scale: r0}
  speed: {start: -10, stop: 10, num: 9, scale: r0}
  angle: {start: -45, stop: 45, num: 11}
  EI: [2.0, 2.7859]
"""
# Slow strides (the scipy path, ~1 ms each) so that a sweep lasts long enough to be
# killed part-way; the outputs are still deterministic.
SLOW = """
name: slow
solver: {integrator: scipy}
grid:
  height: {start: 1.8, stop: 2.0, num: 6, scale: r0}
  speed: {start: -3, stop: 3, num: 25, scale: r0}
  angle: {start: -30, stop: 30, num: 25}
"""


# Many fast strides in default-size chunks (8000 rows, 1 MB of rows and 2 MB of CSV
# text each: more than a pipe holds, where they are sent back), lasting a few seconds.
BIG = """
name: big
sample:
  method: random
  n: 120000
  seed: 1
  ranges:
    height: {start: 2.0, stop: 2.6, scale: r0}
    speed: {start: -10, stop: 10, scale: r0}
    angle: [-45, 45]
"""


def write(tmp_path, text, name="config.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def cli(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "cpod", "sweep", *map(str, args)],
        capture_output=True,
        text=True,
        **kw,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The demo grid swept once, one worker, one chunk size."""
    tmp = tmp_path_factory.mktemp("ref")
    config = load_config(write(tmp, GRID))
    report = run_sweep(config, tmp / "out", workers=1, chunk_size=1000, quiet=True)
    return config, tmp / "out", report


def test_outputs_columns_order_and_values(reference):
    config, out, report = reference
    table = pd.read_parquet(out / "strides.parquet")
    assert list(table.columns) == list(RESULT_COLUMNS)
    assert len(table) == report.n_strides == 7 * 9 * 11 * 2
    # rows in the config's order: the first axis slowest, the last (EI) fastest
    assert table.EI.tolist()[:4] == [2.0, 2.7859, 2.0, 2.7859]
    assert table.height.iloc[0] == pytest.approx(0.19) and table.height.iloc[-1] == 0.38
    assert set(table.status) <= {"ok", "infeasible", "scuff", "fall", "no_apex"}
    # every row is what simulate_stride gives for it
    for i in [0, 400, 777, 1200, 1385]:
        row = table.iloc[i]
        from cpod import Params

        res = simulate_stride(row.height, row.speed, row.angle, Params(EI=row.EI))
        assert (row.status, row.phases, row.message) == (res.status, res.phases, res.message)
        assert row.PE == res.PE or (np.isnan(row.PE) and np.isnan(res.PE))
    ok = table[table.status == "ok"]
    assert set(ok.stride_class) <= {"rolling_only", "toe_only", "both"} and len(ok) > 20
    assert (table[table.status != "ok"].stride_class == "").all()


def test_csv_reads_back_exactly(reference):
    _, out, _ = reference
    parquet = pd.read_parquet(out / "strides.parquet")
    csv = pd.read_csv(out / "strides.csv", keep_default_na=False, na_values=[""])
    for column in (
        "height",
        "speed",
        "angle",
        "EI",
        "E0",
        "E1",
        "PE",
        "apex_height_next",
        "t_stance",
    ):
        a, b = parquet[column].to_numpy(), csv[column].to_numpy()
        assert np.array_equal(a, b, equal_nan=True), column
    assert (csv.status == parquet.status).all()


def test_manifest(reference):
    config, out, report = reference
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config_hash"] == config.hash
    assert manifest["config"] == json.loads(json.dumps(config.resolved))
    assert manifest["status_counts"] == report.status_counts
    assert sum(manifest["status_counts"].values()) == report.n_strides
    for key in ("cpod_version", "python", "packages", "host", "started", "finished", "git"):
        assert key in manifest
    assert {"numpy", "numba", "pandas", "pyarrow"} <= set(manifest["packages"])
    assert manifest["executor"] == "thread pool, 1 thread"  # (the default)
    assert not (out / "chunks").exists()  # chunks are removed once the tables are written
    # The strides' own CPU time in the kernel: some, and no more than the run's wall
    # time on its one worker.
    assert 0 < manifest["kernel_cpu_last_run_s"] <= manifest["wall_time_last_run_s"]
    assert report.kernel_cpu == pytest.approx(manifest["kernel_cpu_last_run_s"], abs=1e-3)


@pytest.mark.parametrize("executor", ["thread", "process"])
def test_the_parent_imports_nothing_while_the_workers_compute(executor):
    """Everything the parent needs is imported before the workers start: an import
    then (pyarrow importing pandas to look for pandas objects) cost a third of a
    second of CPU beside the busy workers, and swallowed a SIGTERM that came during
    it, so that the sweep ran on to the end."""
    script = textwrap.dedent(
        """
        import sys, tempfile
        from pathlib import Path
        from cpod.sweep import runner
        from cpod.sweep.config import load_config
        real, before = runner.run_chunks, []
        def noted(*args):
            before.append(set(sys.modules))
            return real(*args)
        runner.run_chunks = noted
        folder = Path(tempfile.mkdtemp())
        (folder / "demo.yaml").write_text(sys.argv[1])
        config = load_config(folder / "demo.yaml")
        runner.run_sweep(
            config, folder / "out", workers=2, executor=sys.argv[2], chunk_size=100, quiet=True
        )
        print(" ".join(sorted(set(sys.modules) - before[0])))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script, textwrap.dedent(GRID), executor],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    imported = done.stdout.split()
    assert all(name.startswith("multiprocessing.") for name in imported), imported


def test_the_kernel_cpu_time_is_the_strides_not_loading_the_kernel():
    """In a fresh process (a spawned or dask worker) the compiled kernel loads at its
    first call, which takes a good part of a second: that is not counted as the
    strides' time, only their own few milliseconds are."""
    script = textwrap.dedent(
        """
        import time
        import numpy as np
        from cpod.sim.options import StrideOptions
        from cpod.sweep.worker import simulate_chunk
        inputs = np.array([[0.4, 0.5, 20.0, 1.5, 0.19, 2.7859, 9.81]] * 3)
        start = time.process_time()
        chunk = simulate_chunk(0, inputs, StrideOptions().as_array(), "fast")
        print(chunk.kernel_cpu, time.process_time() - start)
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    kernel_cpu, whole_call = map(float, done.stdout.split())
    assert whole_call > 0.05  # (loading the kernel: here, untimed)
    assert 0 < kernel_cpu < 0.01


@pytest.mark.parametrize(
    "executor, workers, chunk_size",
    [
        ("thread", 2, 1),
        ("thread", 2, 37),
        ("thread", 3, 37),
        ("process", 2, 1),
        ("process", 1, 5000),
    ],
)
def test_same_bytes_whatever_the_workers_and_chunks(
    reference, tmp_path, executor, workers, chunk_size
):
    """(The reference: one worker thread, chunks of 1000.)"""
    config, out, _ = reference
    run_sweep(
        config,
        tmp_path / "o",
        workers=workers,
        executor=executor,
        chunk_size=chunk_size,
        quiet=True,
    )
    for name in ("strides.csv", "strides.parquet"):
        assert (tmp_path / "o" / name).read_bytes() == (out / name).read_bytes()


@pytest.fixture
def pools_forked(monkeypatch) -> list[bool]:
    """Whether each process pool the test opens is forked (True) or spawned; starting
    with this process's main thread alone, which the in-process fork tests need
    (they run before the dask tests, whose thread pool lives on in this process)."""
    import threading

    from cpod.sweep import executors

    forked: list[bool] = []
    real_open = executors.ExecutorHandle.open

    def open_and_note(self):
        executor = real_open(self)
        forked.append(self.forked)
        return executor

    monkeypatch.setattr(executors.ExecutorHandle, "open", open_and_note)
    executors.wait_for_closing_pools()  # (an earlier test's)
    assert threading.active_count() == 1, f"threads left running: {threading.enumerate()}"
    return forked


@pytest.mark.parametrize("other_thread", [False, True])
def test_forked_or_spawned_workers_give_the_same_bytes(
    reference, tmp_path, pools_forked, other_thread
):
    """Forked workers inherit the inputs and are sent only which rows to run; beside
    another thread a fork is not safe, so the pool is spawned and sent the inputs."""
    import threading

    config, out, _ = reference
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    if other_thread:
        other.start()
    try:
        run_sweep(config, tmp_path / "o", workers=2, executor="process", chunk_size=37, quiet=True)
    finally:
        stop.set()
        if other_thread:
            other.join()
    assert pools_forked == [not other_thread]
    for name in ("strides.csv", "strides.parquet"):
        assert (tmp_path / "o" / name).read_bytes() == (out / name).read_bytes()


def test_the_pool_closes_in_the_background_and_the_next_one_forks(
    reference, tmp_path, pools_forked
):
    """run_sweep returns while its workers exit; the next sweep's pool waits for that
    (a fork beside the closing thread would not be safe) and forks again."""
    import multiprocessing
    import threading

    from cpod.sweep import executors

    config, out, _ = reference
    for i in range(2):  # the second right after the first
        run_sweep(
            config, tmp_path / f"o{i}", workers=2, executor="process", chunk_size=37, quiet=True
        )
    assert pools_forked == [True, True]
    executors.wait_for_closing_pools()
    assert threading.active_count() == 1
    assert multiprocessing.active_children() == []
    for i in range(2):
        assert (tmp_path / f"o{i}" / "strides.csv").read_bytes() == (
            out / "strides.csv"
        ).read_bytes()


def test_a_worker_without_the_inputs_says_so():
    from cpod.sim.options import StrideOptions
    from cpod.sweep.worker import sweep_inherited_chunk

    with pytest.raises(RuntimeError, match="not forked from a sweep"):
        sweep_inherited_chunk(0, 1, StrideOptions(), True, "unused")


@pytest.mark.parametrize("workers", [1, 2, 7])
@pytest.mark.parametrize("gaps", [[(0, 100_000)], [(0, 37), (500, 20_001), (30_000, 30_002)]])
def test_chunks_cover_the_rows_in_order_and_shrink_only_at_the_end(gaps, workers):
    """Guided self-scheduling: each chunk at most 1/workers of the rows left (and
    at most the chunk size, at least 1/64 of it but where a gap ends), so there are
    few chunks: the full ones and about workers x log2(64) smaller ones."""
    from cpod.sweep.schedule import chunks_of

    size = 8000
    chunks = list(chunks_of(gaps, size, workers))
    starts_and_stops = [(a, b) for a, b, _ in chunks]
    covered = [row for a, b in starts_and_stops for row in (a, b)]
    assert covered == sorted(covered) and all(tries == 0 for *_, tries in chunks)
    assert sum(b - a for a, b in starts_and_stops) == sum(b - a for a, b in gaps)
    assert {a for a, _ in starts_and_stops} >= {a for a, _ in gaps}
    ends = {b for _, b in gaps}
    left = sum(b - a for a, b in gaps)
    for a, b in starts_and_stops:
        assert b - a <= min(size, max(size // 64, -(-left // workers)))
        assert b - a >= size // 64 or b in ends
        left -= b - a
    total = sum(b - a for a, b in gaps)
    assert len(chunks) <= total // size + len(gaps) + workers * 6 + 1


def test_dask_local_cluster_gives_the_same_bytes(reference, tmp_path):
    config, out, _ = reference
    report = run_sweep(
        config, tmp_path / "o", workers=2, executor="dask", chunk_size=200, quiet=True
    )
    assert report.computed == report.n_strides
    for name in ("strides.csv", "strides.parquet"):
        assert (tmp_path / "o" / name).read_bytes() == (out / name).read_bytes()
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["executor"] == "dask LocalCluster, 2 workers"
    assert 0 < report.kernel_cpu <= 2 * report.wall_time  # (sent back by dask's workers)


def test_dask_on_an_existing_scheduler(reference, tmp_path):
    from distributed import LocalCluster

    config, out, _ = reference
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        run_sweep(
            config,
            tmp_path / "o",
            workers=1,  # fewer than the scheduler's threads: those count
            executor="dask",
            address=cluster.scheduler_address,
            chunk_size=500,
            quiet=True,
        )
    assert (tmp_path / "o" / "strides.csv").read_bytes() == (out / "strides.csv").read_bytes()
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["executor"].endswith(", 2 threads")


def test_a_scheduler_without_workers_is_said_and_the_sweep_starts_when_one_joins(
    reference, tmp_path
):
    """dask waits without a word for workers to join a scheduler; cpod says so, in
    one line, and the sweep runs once a worker is there."""
    from distributed import LocalCluster

    config, out, _ = reference
    with LocalCluster(n_workers=0, threads_per_worker=1, dashboard_address=None) as cluster:
        proc = subprocess.Popen(
            [sys.executable, "-m", "cpod", "sweep", str(config.source), "--out",
             str(tmp_path / "o"), "--executor", "dask", "--address",
             cluster.scheduler_address, "--quiet"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            line = proc.stderr.readline()
            assert line == (
                f"cpod sweep: warning: --address {cluster.scheduler_address}: the scheduler "
                "has no workers yet; the sweep starts when some join\n"
            )
            cluster.scale(1)
            _, rest = proc.communicate(timeout=120)
        finally:
            proc.kill()
    assert proc.returncode == 0, rest
    assert (tmp_path / "o" / "strides.csv").read_bytes() == (out / "strides.csv").read_bytes()


def test_rerun_is_up_to_date_and_another_config_is_refused(reference, tmp_path):
    config_path = write(tmp_path, GRID)
    first = cli(config_path, "--out", tmp_path / "o", "--quiet")
    assert first.returncode == 0 and "computed now" in first.stdout
    before = (tmp_path / "o" / "strides.csv").read_bytes()
    again = cli(config_path, "--out", tmp_path / "o", "--quiet")
    assert again.returncode == 0 and "up to date" in again.stdout
    other = write(tmp_path, GRID.replace("num: 7", "num: 5"), "other.yaml")
    refused = cli(other, "--out", tmp_path / "o")
    assert refused.returncode == 2 and "different config" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
    assert (tmp_path / "o" / "strides.csv").read_bytes() == before
    forced = cli(other, "--out", tmp_path / "o", "--force", "--quiet")
    assert forced.returncode == 0
    assert len(pd.read_parquet(tmp_path / "o" / "strides.parquet")) == 5 * 9 * 11 * 2
    # the replaced results were set aside, then removed; nothing temporary is left
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "manifest.json",
        "strides.csv",
        "strides.parquet",
    ]


def test_summary_line_and_quiet(tmp_path):
    run = cli(write(tmp_path, GRID), "--out", tmp_path / "o", "--quiet", "--workers", "1")
    assert run.returncode == 0 and run.stderr == ""
    line = run.stdout.strip()
    assert (
        line.startswith("1386 strides (") and " in " in line and line.endswith(str(tmp_path / "o"))
    )


def _chunk_files(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("rows-*.npy")) if (out / "chunks").exists() else []


def _wait_for_chunks(out: Path, proc, at_least: int, timeout: float = 60.0):
    deadline = time.time() + timeout
    while len(_chunk_files(out)) < at_least:
        assert proc.poll() is None, proc.communicate()
        assert time.time() < deadline, "the sweep made no progress"
        time.sleep(0.05)


def test_results_of_another_build_are_recomputed_and_its_chunks_refused(
    reference, tmp_path, monkeypatch
):
    """Finished results from another build of the compiled code are computed again
    (a changed CSV writer alone included); partial ones are refused."""
    import shutil

    import cpod.sweep.runner as runner

    config, out, _ = reference
    shutil.copytree(out, tmp_path / "o")
    assert run_sweep(config, tmp_path / "o", quiet=True).up_to_date
    monkeypatch.setattr(runner, "writer_fingerprint", lambda: "another writer")
    again = run_sweep(config, tmp_path / "o", quiet=True)
    assert not again.up_to_date and again.computed == again.n_strides
    assert (tmp_path / "o" / "strides.csv").read_bytes() == (out / "strides.csv").read_bytes()
    monkeypatch.undo()

    plan = json.loads((out / "manifest.json").read_text())
    ours = {"config_hash": plan["config_hash"], "kernel": plan["kernel_fingerprint"]}
    # another compiled core, or chunks of rows laid out otherwise (older cpod)
    for i, other in enumerate(
        [{"kernel": "another build"}, {"row_layout": ["height", "speed"]}, {}]
    ):
        (tmp_path / f"p{i}" / "chunks").mkdir(parents=True)
        partial = {"row_layout": list(ROW_LAYOUT), **ours, **other}
        if not other:
            del partial["row_layout"]
        (tmp_path / f"p{i}" / "chunks" / "plan.json").write_text(json.dumps(partial))
        with pytest.raises(runner.SweepRefused, match="another build"):
            run_sweep(config, tmp_path / f"p{i}", quiet=True)


def test_results_cut_short_or_damaged_are_computed_again(reference, tmp_path):
    """The finished files are not flushed to disk by the sweep: one a power cut left
    short or damaged (its size or digest is not the manifest's), or whose manifest
    is lost, is not taken for finished results."""
    import shutil

    config, out, _ = reference
    manifest = json.loads((out / "manifest.json").read_text())
    for name in ("strides.csv", "strides.parquet"):
        assert manifest["outputs"][name]["bytes"] == (out / name).stat().st_size
    for name in ("strides.csv", "strides.parquet"):
        whole = (out / name).read_bytes()
        zeroed = whole[:100] + bytes(100) + whole[200:]  # the same size
        for i, damaged in enumerate((whole[: len(whole) // 2], zeroed)):
            folder = tmp_path / f"{name}-{i}"
            shutil.copytree(out, folder)
            (folder / name).write_bytes(damaged)
            again = run_sweep(config, folder, quiet=True)
            assert not again.up_to_date and again.computed == again.n_strides
            assert (folder / name).read_bytes() == whole
    text = (out / "manifest.json").read_bytes()
    for i, damaged in enumerate((b"", text[: len(text) // 2], bytes(len(text)))):
        folder = tmp_path / f"manifest-{i}"
        shutil.copytree(out, folder)
        (folder / "manifest.json").write_bytes(damaged)  # a manifest a power cut lost
        again = run_sweep(config, folder, quiet=True)
        assert not again.up_to_date and again.computed == again.n_strides
        for name in ("strides.csv", "strides.parquet"):
            assert (folder / name).read_bytes() == (out / name).read_bytes()


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("slow")
    config = load_config(write(tmp, SLOW))
    run_sweep(config, tmp / "out", workers=2, chunk_size=40, quiet=True)
    return tmp / "out"


def slow_sweep_command(tmp_path: Path, out: Path, executor: str) -> list[str]:
    """`cpod sweep` of the SLOW config into ``out``: two workers, 99 chunks (of 40
    strides, the last ones fewer)."""
    config = write(tmp_path, SLOW)
    return [sys.executable, "-m", "cpod", "sweep", str(config), "--out", str(out),
            "--workers", "2", "--chunk-size", "40", "--executor", executor,
            "--quiet"]  # fmt: skip


@pytest.mark.parametrize("executor", ["thread", "process"])
def test_resume_after_sigkill_gives_the_same_files(slow_reference, tmp_path, executor):
    out = tmp_path / "o"
    args = slow_sweep_command(tmp_path, out, executor)
    proc = subprocess.Popen(
        args, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    _wait_for_chunks(out, proc, at_least=5)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, at once
    proc.wait()
    kept = _chunk_files(out)
    assert 5 <= len(kept) < 99 and not (out / "strides.csv").exists()
    kept_rows = sum(int(b) - int(a) for a, b in (p.stem.split("-")[1:] for p in kept))
    resumed = subprocess.run(args, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    computed = int(resumed.stdout.split("; ")[1].split()[0])
    assert computed == 3750 - kept_rows  # only what was missing
    for name in ("strides.csv", "strides.parquet"):
        assert (out / name).read_bytes() == (slow_reference / name).read_bytes()
    # the killed run's temporary files (its half-written tables) are gone
    assert sorted(p.name for p in out.iterdir()) == [
        "manifest.json",
        "strides.csv",
        "strides.parquet",
    ]


@pytest.mark.parametrize("executor", ["thread", "process"])
def test_sigterm_stops_cleanly_and_a_rerun_finishes(slow_reference, tmp_path, executor):
    out = tmp_path / "o"
    args = slow_sweep_command(tmp_path, out, executor)
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_chunks(out, proc, at_least=3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert "interrupted" in err and "Traceback" not in err
    assert subprocess.run(args, capture_output=True).returncode == 0
    assert (out / "strides.csv").read_bytes() == (slow_reference / "strides.csv").read_bytes()


def test_a_sigterm_just_after_the_last_chunk_is_a_clean_stop_too(reference, tmp_path, monkeypatch):
    """The SIGTERM handler is put back once the progress bar is closed: a SIGTERM that
    comes in between (every chunk done, the tables not yet written) stops the sweep as
    one during it does (exit 143 from the command, not 130), and a rerun finishes."""
    from contextlib import contextmanager

    from cpod.sweep import runner

    config, ref_out, _ = reference
    real_progress = runner._progress

    @contextmanager
    def progress_then_sigterm(*args):
        with real_progress(*args) as bar:
            yield bar
        os.kill(os.getpid(), signal.SIGTERM)  # (the handler raises here, at once)

    monkeypatch.setattr(runner, "_progress", progress_then_sigterm)
    out = tmp_path / "o"
    with pytest.raises(runner.SweepInterrupted) as stopped:
        run_sweep(config, out, workers=1, chunk_size=1000, quiet=True)
    assert stopped.value.signum == signal.SIGTERM
    assert stopped.value.done == stopped.value.total == count_strides(config)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    monkeypatch.setattr(runner, "_progress", real_progress)
    run_sweep(config, out, workers=1, chunk_size=1000, quiet=True)
    assert (out / "strides.csv").read_bytes() == (ref_out / "strides.csv").read_bytes()


def test_an_interrupted_thread_pool_leaves_no_thread_writing(reference, tmp_path, monkeypatch):
    """A thread cannot be stopped: on a SIGTERM the chunks not started are cancelled
    and those running are waited for (they save their rows), so that no thread of
    the sweep writes in its folder once run_sweep is over.  A second signal while
    they finish (here a Ctrl-C) is only noted: the stop stays the first signal's.
    A rerun then finishes."""
    import threading

    from cpod.sweep import runner

    config, ref_out, _ = reference
    real_task, started = runner.sweep_chunk_in_thread, []

    def task(*args):
        started.append(args[0])
        if len(started) == 4:  # (signals are handled in the main thread)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.3)  # the main thread is now waiting for this chunk
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.2)
        return real_task(*args)

    monkeypatch.setattr(runner, "sweep_chunk_in_thread", task)
    out = tmp_path / "o"
    with pytest.raises(runner.SweepInterrupted) as stopped:
        run_sweep(config, out, workers=2, executor="thread", chunk_size=20, quiet=True)
    assert stopped.value.signum == signal.SIGTERM
    # (none of the pool's threads is left; dask's tests may have left their own)
    assert not [t for t in threading.enumerate() if t.name.startswith("cpod-strides")]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    saved = _chunk_files(out)
    assert (
        0
        < stopped.value.done
        == sum(int(b) - int(a) for a, b in (p.stem.split("-")[1:] for p in saved))
        < stopped.value.total
    )
    assert len(saved) == len(started) < count_strides(config) // 20
    monkeypatch.setattr(runner, "sweep_chunk_in_thread", real_task)
    run_sweep(config, out, workers=2, executor="thread", chunk_size=20, quiet=True)
    for name in ("strides.csv", "strides.parquet"):
        assert (out / name).read_bytes() == (ref_out / name).read_bytes()


def test_worker_threads_run_the_compiled_code_without_the_interpreter_lock():
    """The thread pool's premise: the stride kernel and the strides.csv writer are
    compiled to let go of the interpreter lock (while one thread is inside them, the
    others run), as is every function cpod compiles."""
    from cpod.model._jit import compiled
    from cpod.sim.kernel import run_strides
    from cpod.sweep.csv_rows import write_csv_rows

    for dispatcher in (run_strides, write_csv_rows, compiled(lambda x: x)):
        assert dispatcher.targetoptions["nogil"] is True


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


@pytest.fixture(scope="module")
def big_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("big")
    run_sweep(load_config(write(tmp, BIG)), tmp / "out", workers=2, quiet=True)
    return tmp / "out"


def big_sweep(tmp_path: Path, out: Path, **popen) -> subprocess.Popen:
    """`cpod sweep` of the BIG config on two worker processes."""
    config = write(tmp_path, BIG)
    return subprocess.Popen(
        [sys.executable, "-m", "cpod", "sweep", str(config), "--out", str(out), "--workers",
         "2", "--executor", "process", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen,
    )  # fmt: skip


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_a_killed_worker_is_replaced_and_its_chunk_retried(big_reference, tmp_path):
    out = tmp_path / "o"
    proc = big_sweep(tmp_path, out)
    _wait_for_chunks(out, proc, at_least=4)
    workers = _children(proc.pid)
    assert workers, "no worker processes found"
    os.kill(workers[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=120)  # it finishes, and it exits
    assert proc.returncode == 0, stderr
    table = pd.read_parquet(out / "strides.parquet")
    assert "error" not in set(table.status)  # the lost chunk was simulated again
    for name in ("strides.csv", "strides.parquet"):
        assert (out / name).read_bytes() == (big_reference / name).read_bytes()
    assert not any(_alive(pid) for pid in workers)


DIES_ONCE = """
import json, os, sys
from pathlib import Path
from cpod.sweep import executors, runner
from cpod.sweep.config import load_config
from cpod.sweep.worker import sweep_inherited_chunk

def dies_once(start, stop, options, with_csv, out_dir):  # a worker dies mid-sweep, once
    if start >= 370:
        try:  # (created by one worker only, even if two get here at once)
            os.close(os.open(Path(out_dir) / "died-once", os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            pass
        else:
            os._exit(1)
    return sweep_inherited_chunk(start, stop, options, with_csv, out_dir)

forked, real_open = [], executors.ExecutorHandle.open
def open_and_note(self):
    executor = real_open(self)
    forked.append(self.forked)
    return executor

executors.ExecutorHandle.open = open_and_note
runner.sweep_inherited_chunk = dies_once
out = Path(sys.argv[2])
runner.run_sweep(
    load_config(Path(sys.argv[1])), out, workers=2, executor="process", chunk_size=37, quiet=True
)
print(json.dumps({"forked": forked, "died": (out / "died-once").exists()}))
"""


def test_the_pool_replacing_a_dead_workers_is_forked_too(reference, tmp_path):
    """(In a fresh process: threads other tests left would make any pool spawn.)"""
    config, out, _ = reference
    script = write(tmp_path, DIES_ONCE, "dies_once.py")
    done = subprocess.run(
        [sys.executable, str(script), config.source, str(tmp_path / "o")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == {"forked": [True, True], "died": True}
    for name in ("strides.csv", "strides.parquet"):
        assert (tmp_path / "o" / name).read_bytes() == (out / name).read_bytes()


def test_sigterm_to_the_process_group_stops_everything(big_reference, tmp_path):
    # as systemd, docker stop, Slurm or `timeout` do it
    out = tmp_path / "o"
    proc = big_sweep(tmp_path, out, start_new_session=True)
    _wait_for_chunks(out, proc, at_least=4)
    workers = _children(proc.pid)
    os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert "interrupted" in err and "Traceback" not in err and "KeyboardInterrupt" not in err
    time.sleep(0.5)
    assert not any(_alive(pid) for pid in workers)


def test_workers_die_with_a_killed_parent(tmp_path):
    out = tmp_path / "o"
    proc = big_sweep(tmp_path, out)
    _wait_for_chunks(out, proc, at_least=2)
    workers = _children(proc.pid)
    assert workers
    proc.kill()
    proc.communicate()
    deadline = time.time() + 10
    while any(_alive(pid) for pid in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers)


def test_a_failing_stride_is_an_error_row_not_the_end_of_the_sweep(tmp_path):
    # No step can meet rtol = 1e-30: the solver gives up on every stride, and says so.
    config = load_config(
        write(
            tmp_path,
            """
        solver: {rtol: 1.0e-30, atol: 1.0e-30}
        points:
          - {height: 0.36, speed: 0.7, angle: 35}
          - {height: 0.30, speed: 1.0, angle: 10}
        """,
        )
    )
    run_sweep(config, tmp_path / "o", workers=1, quiet=True)
    table = pd.read_parquet(tmp_path / "o" / "strides.parquet")
    assert table.status.tolist() == ["error", "infeasible"]
    assert table.message.iloc[0].startswith("solver failed at t = ")


def test_worker_failures_become_error_rows(tmp_path, monkeypatch):
    """A chunk whose worker keeps failing is split until the failing stride is alone;
    that stride becomes an error row and the rest are simulated."""
    import cpod.sweep.runner as runner

    config = load_config(write(tmp_path, GRID))

    def flaky(real):
        def task(start, inputs, *rest):
            if start <= 100 < start + len(inputs):
                raise RuntimeError("this stride crashes its worker")
            return real(start, inputs, *rest)

        return task

    # (every kind of task: rows handed over by a thread, files written by a worker
    # process, or rows sent back; the threads' run here)
    for name in ("sweep_chunk", "sweep_chunk_to_files", "sweep_chunk_in_thread"):
        monkeypatch.setattr(runner, name, flaky(getattr(runner, name)))
    run_sweep(config, tmp_path / "o", workers=1, executor="thread", chunk_size=64, quiet=True)
    table = pd.read_parquet(tmp_path / "o" / "strides.parquet")
    assert table.status.iloc[100] == "error"
    assert "failed on this stride" in table.message.iloc[100]
    assert (table.status == "error").sum() == 1


def test_a_worker_that_cannot_write_stops_the_sweep_with_one_line(tmp_path, monkeypatch):
    """A full disk is not a stride's failure: no error rows, no retries; the sweep
    stops, and the command says why in one line (exit code 1)."""
    import errno

    import cpod.sweep.runner as runner
    from cpod.sweep.storage import ChunkStore

    def full(self, start, rows):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ChunkStore, "save", full)  # (in the worker threads)
    config = load_config(write(tmp_path, GRID))
    with pytest.raises(OSError, match="cannot write its chunk there: No space left"):
        run_sweep(config, tmp_path / "o", workers=1, executor="thread", quiet=True)
    assert not (tmp_path / "o" / "strides.csv").exists()

    from typer.testing import CliRunner

    from cpod.cli import app

    monkeypatch.setattr(
        runner, "run_sweep", lambda *a, **k: (_ for _ in ()).throw(OSError("disk gone"))
    )
    result = CliRunner().invoke(app, ["sweep", str(tmp_path / "config.yaml"), "--quiet"])
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == ["cpod sweep: error: disk gone"]


def test_force_removes_only_cpods_files(reference, tmp_path):
    import shutil

    config, out, _ = reference
    shutil.copytree(out, tmp_path / "o")
    (tmp_path / "o" / "table2.csv").write_text("a report of the old results")
    (tmp_path / "o" / "table2_notes.csv").write_text("a user's notes")
    run_sweep(config, tmp_path / "o", force=True, quiet=True)
    assert not (tmp_path / "o" / "table2.csv").exists()
    assert (tmp_path / "o" / "table2_notes.csv").read_text() == "a user's notes"


def test_git_commit_of_the_package_and_its_changes(tmp_path):
    """The manifest's commit is the checkout's, and any change under the package
    (not only in the sweep's folder) marks its sources modified."""
    from cpod.sweep.manifest import git_commit

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(tmp_path), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "sub" / "a.py").write_text("x = 1\n")
    git("init", "-q")
    assert git_commit(package) is None  # no commit yet
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    head = git("rev-parse", "HEAD")
    assert git_commit(package) == {"commit": head, "cpod_sources_modified": False}
    (package / "sub" / "a.py").write_text("x = 2\n")
    assert git_commit(package) == {"commit": head, "cpod_sources_modified": True}
    git("checkout", "-q", "--", ".")
    (tmp_path / "outside.txt").write_text("not the package\n")
    assert git_commit(package)["cpod_sources_modified"] is False
    (package / "new.py").write_text("")
    assert git_commit(package)["cpod_sources_modified"] is True
    (package / "new.py").unlink()
    git("config", "core.quotePath", "false")  # file names printed as they are:
    os.close(os.open(os.fsencode(package) + b"/\xff.py", os.O_CREAT | os.O_WRONLY))
    assert git_commit(package) == {"commit": head, "cpod_sources_modified": True}
    assert git_commit(tmp_path / "nowhere") is None
