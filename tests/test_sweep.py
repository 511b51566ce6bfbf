"""cpod sweep end to end: the tables, determinism across executors, failures as rows."""

import json
import os
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from cpod import Params, simulate_stride
from cpod.sweep.config import load_config
from cpod.sweep.runner import run_sweep
from cpod.sweep.tables import RESULT_COLUMNS

GRID = """
name: demo
grid:
  height: {start: 1.0, stop: 2.0, num: 7, scale: r0}
  speed: {start: -10, stop: 10, num: 9, scale: r0}
  angle: {start: -45, stop: 45, num: 11}
  EI: [2.0, 2.7859]
"""
TABLES = ("strides.csv", "strides.parquet")


def write(folder: Path, text: str, name: str = "config.yaml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def same_tables(a: Path, b: Path) -> bool:
    return all((a / name).read_bytes() == (b / name).read_bytes() for name in TABLES)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The demo grid swept once: one worker, one chunk size."""
    tmp = tmp_path_factory.mktemp("ref")
    config = load_config(write(tmp, GRID))
    report = run_sweep(config, tmp / "out", workers=1, chunk_size=1000, quiet=True)
    return config, tmp / "out", report


def test_rows_are_the_strides_of_the_config_in_its_order(reference):
    config, out, report = reference
    table = pd.read_parquet(out / "strides.parquet")
    assert list(table.columns) == list(RESULT_COLUMNS)
    assert len(table) == report.n_strides == 7 * 9 * 11 * 2
    assert table.EI.tolist()[:4] == [2.0, 2.7859, 2.0, 2.7859]  # the last axis fastest
    assert table.height.iloc[0] == pytest.approx(0.19) and table.height.iloc[-1] == 0.38
    for i in [0, 400, 777, 1200, 1385]:
        row = table.iloc[i]
        res = simulate_stride(row.height, row.speed, row.angle, Params(EI=row.EI))
        assert (row.status, row.phases, row.message) == (res.status, res.phases, res.message)
        assert row.PE == res.PE or (np.isnan(row.PE) and np.isnan(res.PE))
    ok = table[table.status == "ok"]
    assert set(ok.stride_class) <= {"rolling_only", "toe_only", "both"} and len(ok) > 20
    assert (table[table.status != "ok"].stride_class == "").all()
    assert table.PE.isna().sum() == (table.status != "ok").sum()  # null, not a number


def test_the_csv_is_arrows_and_reads_back_as_the_parquet(reference):
    _, out, _ = reference
    parquet = pq.read_table(out / "strides.parquet")
    csv = pa_csv.read_csv(out / "strides.csv", convert_options=pa_csv.ConvertOptions(
        column_types=parquet.schema, strings_can_be_null=False))  # fmt: skip
    assert csv.equals(parquet)
    written = pa_csv.write_csv  # the whole table at once gives the same bytes
    import pyarrow as pa

    sink = pa.BufferOutputStream()
    written(parquet, sink)
    assert sink.getvalue().to_pybytes() == (out / "strides.csv").read_bytes()


def test_manifest_records_the_run(reference):
    config, out, report = reference
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config_hash"] == config.hash
    assert manifest["status_counts"] == report.status_counts
    assert sum(manifest["status_counts"].values()) == report.n_strides
    for name in TABLES:
        assert manifest["outputs"][name]["bytes"] == (out / name).stat().st_size
    assert {"numpy", "numba", "pyarrow"} <= set(manifest["packages"])
    assert manifest["executor"] == "thread pool, 1 thread"
    assert not (out / "chunks").exists()
    assert 0 < manifest["kernel_cpu_last_run_s"] <= manifest["wall_time_last_run_s"]


@pytest.mark.parametrize(
    ("executor", "workers", "chunk_size"),
    [("thread", 2, 37), ("thread", 3, 5000), ("process", 2, 211)],
)
def test_same_bytes_whatever_the_executor_workers_and_chunks(
    reference, tmp_path, executor, workers, chunk_size
):
    config, out, _ = reference
    report = run_sweep(
        config, tmp_path / "o", workers=workers, executor=executor, chunk_size=chunk_size,
        quiet=True,
    )  # fmt: skip
    assert report.computed == report.n_strides
    assert same_tables(tmp_path / "o", out)


def test_no_more_workers_than_chunks(reference, tmp_path):
    config = load_config(write(tmp_path, "points: [{height: 0.36, speed: 0.7, angle: 35}]"))
    run_sweep(config, tmp_path / "o", workers=8, executor="process", quiet=True)
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["executor"] == "process pool, 1 worker"


def test_an_address_without_dask_is_refused_before_anything_runs(reference, tmp_path):
    config, _, _ = reference
    with pytest.raises(ValueError, match="needs executor='dask'"):
        run_sweep(config, tmp_path / "o", address="tcp://127.0.0.1:8786", quiet=True)
    assert not (tmp_path / "o").exists()


def test_a_rerun_is_up_to_date_and_another_build_computes_again(reference, tmp_path, monkeypatch):
    import shutil

    import cpod.sweep.runner as runner

    config, out, _ = reference
    shutil.copytree(out, tmp_path / "o")
    assert run_sweep(config, tmp_path / "o", quiet=True).up_to_date
    monkeypatch.setattr(runner, "tables_fingerprint", lambda: "another pyarrow")
    again = run_sweep(config, tmp_path / "o", quiet=True)
    assert not again.up_to_date and again.computed == again.n_strides
    assert same_tables(tmp_path / "o", out)


def test_a_solver_failure_is_an_error_row(tmp_path):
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
    run_sweep(config, tmp_path / "o", quiet=True)
    table = pd.read_parquet(tmp_path / "o" / "strides.parquet")
    assert table.status.tolist() == ["error", "infeasible"]
    assert table.message.iloc[0].startswith("solver failed at t = ")


def crashes_on_row_100(start, inputs, *rest):
    """A worker function that fails on every chunk holding row 100."""
    from cpod.sweep.chunks import run_chunk

    if start <= 100 < start + len(inputs):
        raise RuntimeError("this stride crashes its worker")
    return run_chunk(start, inputs, *rest)


def test_a_stride_that_always_fails_its_worker_is_an_error_row(reference, tmp_path, monkeypatch):
    import cpod.sweep.runner as runner

    config, out, _ = reference
    monkeypatch.setattr(runner, "run_chunk", crashes_on_row_100)
    run_sweep(config, tmp_path / "o", workers=2, chunk_size=64, quiet=True)
    table = pd.read_parquet(tmp_path / "o" / "strides.parquet")
    assert table.index[table.status == "error"].tolist() == [100]
    assert "failed on this stride" in table.message.iloc[100]
    expected = pd.read_parquet(out / "strides.parquet").drop(index=100)
    assert table.drop(index=100).equals(expected)


def dies_once(start, inputs, *rest):
    """A worker function whose process dies at its first chunk past row 370, once."""
    from cpod.sweep.chunks import run_chunk

    if start >= 370:
        try:  # (one worker only, even if two get here at once)
            os.close(os.open(os.environ["CPOD_TEST_DIED"], os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            pass
        else:
            os._exit(1)
    return run_chunk(start, inputs, *rest)


def test_a_dead_worker_process_is_replaced_and_its_chunk_retried(reference, tmp_path, monkeypatch):
    import cpod.sweep.runner as runner

    config, out, _ = reference
    monkeypatch.setenv("CPOD_TEST_DIED", str(tmp_path / "died"))
    monkeypatch.setattr(runner, "run_chunk", dies_once)
    run_sweep(config, tmp_path / "o", workers=2, executor="process", chunk_size=37, quiet=True)
    assert (tmp_path / "died").exists()
    assert same_tables(tmp_path / "o", out)


def test_a_disk_that_fails_stops_the_sweep(reference, tmp_path, monkeypatch):
    """A full disk is not a stride's failure: no error rows, no retries."""
    import errno

    import cpod.sweep.chunks as chunks

    def full(path, write, durable=False):
        raise OSError(errno.ENOSPC, "No space left on device")

    config, _, _ = reference
    monkeypatch.setattr(chunks, "write_atomic", full)
    with pytest.raises(OSError, match="No space left"):
        run_sweep(config, tmp_path / "o", workers=2, quiet=True)
    assert not (tmp_path / "o" / "strides.csv").exists()


def test_dask_gives_the_same_bytes(reference, tmp_path):
    """(Last: the cluster leaves threads behind, after which process pools spawn.)"""
    config, out, _ = reference
    run_sweep(config, tmp_path / "o", workers=2, executor="dask", chunk_size=300, quiet=True)
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["executor"] == "dask LocalCluster, 2 workers"
    assert same_tables(tmp_path / "o", out)
