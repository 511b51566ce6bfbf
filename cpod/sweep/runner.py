"""run_sweep: a config's strides, in chunks, on an executor, into results files.

It checks what the output folder already holds (results of this config, partial
results to resume, or another config's, which are refused), runs the missing chunks
(cpod.sweep.schedule) while the tables are written in row order
(cpod.sweep.table_files), then writes the manifest.
"""

from __future__ import annotations

import datetime as dt
import math
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cpod.sim.options import StrideOptions
from cpod.sweep.checksum import crc32_text, file_crc32
from cpod.sweep.config import SweepConfig
from cpod.sweep.executors import EXECUTORS, ExecutorHandle, default_executor
from cpod.sweep.manifest import (
    build_manifest,
    environment,
    kernel_fingerprint,
    writer_fingerprint,
)
from cpod.sweep.points import count_strides, expand_inputs
from cpod.sweep.schedule import StopRequested, run_chunks
from cpod.sweep.storage import (
    CHUNKS,
    CSV,
    MANIFEST,
    PARQUET,
    REPLACED,
    ChunkStore,
    discard,
    read_json,
    remove_unfinished,
    set_aside,
    write_json,
)
from cpod.sweep.table import ROW_LAYOUT
from cpod.sweep.table_files import OrderedTables
from cpod.sweep.worker import (
    ChunkFiles,
    ChunkRows,
    failed_rows,
    inherited_inputs,
    sweep_chunk,
    sweep_chunk_in_thread,
    sweep_chunk_to_files,
    sweep_inherited_chunk,
)

DEFAULT_CHUNK_SIZE = 8000  # see docs/sweep.md: fewer, larger chunks cost less
REPORT_FILES = (  # what `cpod report` writes (with --by, the -by-PARAM variants)
    *("table2.csv", "table2.md", "status_counts.csv", "fig2.png", "fig3.png"),
    *("table2-by-*.csv", "table2-by-*.md", "status_counts-by-*.csv", "fig3-by-*.png"),
)
WARM_UP_INPUTS = np.array([[0.36, 0.7, 35.0, 1.5, 0.19, 2.7859, 9.81]])


class SweepRefused(Exception):
    """Existing results belong to another config (or build): left untouched."""


class SweepSetupError(Exception):
    """The output folder or the executor cannot be set up (one line for the user)."""


class SweepInterrupted(Exception):
    """Stopped by a signal; every finished chunk is on disk."""

    def __init__(self, done: int, total: int, out_dir: Path, signum: int) -> None:
        super().__init__(
            f"interrupted: {done} of {total} strides are saved in {out_dir}; "
            "run the same command again to finish"
        )
        self.done, self.total, self.signum = done, total, signum


class _StopSignals:
    """SIGINT (Ctrl-C) and SIGTERM (a scheduler's stop) while the chunks run: noted
    here, not raised, and the chunk loop stops at its next turn (schedule.run_chunks'
    ``stop_requested``).  An exception raised by a handler could land anywhere in
    the main thread, inside concurrent.futures' own locking (which then hangs) or in
    the join of a worker thread (which a second signal then breaks, leaving the
    thread writing after the sweep is over); noted, a second signal while the
    running chunks finish changes nothing.  The first signal's number is kept."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum

    def requested(self) -> bool:
        return self.signum is not None


@dataclass(frozen=True)
class SweepReport:
    out_dir: Path
    n_strides: int
    computed: int
    status_counts: dict[str, int]
    wall_time: float
    up_to_date: bool
    # CPU seconds the strides computed now took in the stride kernel, summed over
    # the workers (worker.SimulatedChunk): their own cost, without the sweep's
    kernel_cpu: float = 0.0

    def summary(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.status_counts.items())
        if self.up_to_date:
            return f"{self.out_dir}: up to date, {self.n_strides} strides ({counts})"
        return (
            f"{self.n_strides} strides ({counts}) in {self.wall_time:.1f} s; "
            f"{self.computed} computed now -> {self.out_dir}"
        )


def _reason(error: BaseException) -> str:
    return getattr(error, "strerror", None) or str(error) or type(error).__name__


def stride_options(config: SweepConfig) -> StrideOptions:
    m, s = config.model, config.solver
    return StrideOptions(
        m["toe_to_rolling"], m["fall_height"], m["t_max"], s["rtol"], s["atol"], s["integrator"]
    )


def _plan(config: SweepConfig, n: int) -> dict:
    return {
        "config_hash": config.hash,
        "kernel": kernel_fingerprint(),
        "row_layout": list(ROW_LAYOUT),
        "n_strides": n,
        "started": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }


def _check_existing(
    out_dir: Path, store: ChunkStore, plan: dict, force: bool
) -> tuple[str, list[Path]]:
    """('new', 'resume' or 'complete' (done, by this build of cpod), what ``force``
    set aside, to be discarded); raises SweepRefused for another config's results."""
    manifest = read_json(out_dir / MANIFEST)
    previous = store.plan()
    if force:
        # The old results are renamed out of the way now, and removed while the
        # workers compute (hundreds of MB can take a while to free).
        replaced = set_aside([out_dir / name for name in (MANIFEST, PARQUET, CSV, CHUNKS)])
        for pattern in REPORT_FILES:  # reports of the results being replaced
            for stale in out_dir.glob(pattern) if out_dir.is_dir() else ():
                stale.unlink(missing_ok=True)
        return "new", replaced
    for found, what in ((previous, "partial results"), (manifest, "results")):
        if found is not None and found.get("config_hash") != plan["config_hash"]:
            raise SweepRefused(
                f"{out_dir}: holds {what} of a different config; they are left untouched "
                "(use --force to replace them)"
            )
    if previous is not None:
        if (
            previous.get("kernel") != plan["kernel"]
            or previous.get("row_layout") != plan["row_layout"]
        ):
            raise SweepRefused(
                f"{out_dir}: partial results were computed by another build of cpod "
                "(its compiled core or its stored rows differ); use --force to recompute them"
            )
        return "resume", []
    if (
        manifest is not None
        and _outputs_as_recorded(out_dir, manifest)
        and manifest.get("kernel_fingerprint") == plan["kernel"]
        and manifest.get("writer_fingerprint") == writer_fingerprint()
    ):
        return "complete", []
    return "new", []  # nothing yet, or finished by another build: compute again


def _outputs_as_recorded(out_dir: Path, manifest: dict) -> bool:
    """Whether strides.parquet and strides.csv are there with the sizes and CRC-32s
    the manifest records (not flushed to disk by the sweep, a file a power
    cut damaged is not a finished result)."""
    recorded = manifest.get("outputs")
    try:
        for name in (PARQUET, CSV):
            path, expected = out_dir / name, recorded[name]
            if path.stat().st_size != expected["bytes"]:
                return False
            if crc32_text(file_crc32(path)) != expected["crc32"]:
                return False
    except (OSError, KeyError, TypeError):
        return False
    return True


@contextmanager
def _stop_signals_noted() -> Iterator[_StopSignals]:
    """While it lasts, SIGINT and SIGTERM are noted in what it yields (_StopSignals),
    then the handlers before are put back."""
    noted = _StopSignals()
    previous = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, noted)
    except ValueError:  # not the main thread: signals are not this thread's to handle
        pass
    try:
        yield noted
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _progress(total: int, initial: int, quiet: bool):
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the process pool may fork
    return tqdm(
        total=total,
        initial=initial,
        unit="stride",
        unit_scale=True,
        smoothing=0.1,
        dynamic_ncols=True,
        file=sys.stderr,
        disable=True if quiet else (None if sys.stderr.isatty() else True),
    )


def run_sweep(
    config: SweepConfig,
    out_dir: Path | None = None,
    *,
    workers: int = 1,
    executor: str | None = None,
    address: str | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    force: bool = False,
    quiet: bool = False,
) -> SweepReport:
    """Run (or resume) the sweep of ``config`` into ``out_dir`` (results/<name>), with
    ``workers`` worker threads or processes (``executor`` thread, process or dask;
    by default executors.default_executor; on a dask scheduler at ``address``: at
    least as many as it has threads) and chunks of at most ``chunk_size`` strides.

    It returns once the results are complete; a process pool's idle workers may
    still be exiting then (cpod.sweep.executors.wait_for_closing_pools waits for
    them: call it before forking this process yourself)."""
    if executor is not None and executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if chunk_size < 1 or workers < 1:
        raise ValueError(f"chunk_size and workers must be >= 1, got {chunk_size}, {workers}")
    started = time.perf_counter()
    out_dir = Path(out_dir) if out_dir is not None else Path("results") / config.name
    n = count_strides(config)
    store = ChunkStore(out_dir)
    plan = _plan(config, n)
    remove_unfinished(out_dir, REPLACED)  # what a killed run had set aside
    state, replaced = _check_existing(out_dir, store, plan, force)
    if state == "complete":
        manifest = read_json(out_dir / MANIFEST) or {}
        return SweepReport(out_dir, n, 0, manifest.get("status_counts", {}), 0.0, True)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        if state == "new":
            store.start(plan)
        remove_unfinished(store.dir)  # a killed run's temporary files
        for name in (PARQUET, CSV):
            remove_unfinished(out_dir, f".{name}.")
    except (OSError, ValueError) as error:
        raise SweepSetupError(f"{out_dir}: cannot write results there: {_reason(error)}") from None
    plan = store.plan() or plan
    options = stride_options(config)
    inputs = expand_inputs(config)
    executor = executor or default_executor(options.integrator)
    handle = ExecutorHandle(executor, workers, address)
    gaps = store.missing(n)
    computed = 0
    tables = OrderedTables(store, n, out_dir, options)

    facts: dict = {}
    kernel_cpu: list[float] = []  # per chunk kept (see worker.SimulatedChunk)
    # Workers on this machine save their chunks themselves (ChunkRows, ChunkFiles);
    # dask's may be elsewhere: they send them back.
    on_this_disk = executor in ("thread", "process")

    def task(start: int, stop: int, with_csv: bool) -> tuple:
        if not on_this_disk:
            return (sweep_chunk, start, inputs[start:stop], options, with_csv)
        if handle.forked:  # (the workers have the inputs: see inherited_inputs)
            return (sweep_inherited_chunk, start, stop, options, with_csv, str(out_dir))
        run = sweep_chunk_in_thread if executor == "thread" else sweep_chunk_to_files
        return (run, start, inputs[start:stop], options, with_csv, str(out_dir))

    def keep(result: ChunkRows | ChunkFiles | tuple) -> int:
        if isinstance(result, ChunkFiles):  # a worker process saved the rows, in files
            start, csv, cpu = result.start, result.csv, result.kernel_cpu
            rows = store.load(result.start, result.stop)
        else:  # (start, rows, csv, kernel CPU s), from a thread or sent back
            start, rows, csv, cpu = result
            if not isinstance(result, ChunkRows):  # (a thread saved them itself)
                store.save(start, rows)  # on disk first: the table may still be lost
        tables.add(start, rows, csv)
        kernel_cpu.append(cpu)
        return len(rows)

    def keep_failed(start: int, stop: int) -> None:
        keep((start, failed_rows(inputs[start:stop]), None, 0.0))

    def while_waiting() -> None:  # (the workers compute meanwhile)
        tables.open()  # (a resumed sweep's stored chunks go to the files now)
        facts.update(environment())
        discard(replaced)

    closed = handle.close
    try:
        try:
            if gaps:
                # Load (or compile) the kernel and the CSV writer here first, on a
                # stride of no consequence: worker threads share them, forked
                # workers inherit them, others find them in the cache.
                sweep_chunk(0, WARM_UP_INPUTS, replace(options, integrator="fast"))
                if options.integrator != "fast":  # (and its imports, before threads start)
                    sweep_chunk(0, WARM_UP_INPUTS, options)
                done_before = n - sum(b - a for a, b in gaps)
                with _stop_signals_noted() as signals:
                    try:
                        with inherited_inputs(inputs), _progress(n, done_before, quiet) as bar:
                            computed = run_chunks(
                                handle, gaps, chunk_size, task, keep, keep_failed, bar,
                                while_waiting, signals.requested,
                            )  # fmt: skip
                    except StopRequested:
                        pass
                    except BaseException:  # (KeyboardInterrupt where signals are not ours)
                        handle.close(wait=False)
                        raise
                    if signals.requested():  # (also one just after the last chunk)
                        # (a worker thread's running chunk is waited for, and saved;
                        # signals meanwhile are noted only)
                        handle.close(wait=False)
                        saved = n - sum(b - a for a, b in store.missing(n))
                        raise SweepInterrupted(saved, n, out_dir, int(signals.signum))
            counts, outputs = tables.finish()
            kernel_seconds = math.fsum(kernel_cpu)
        except BaseException:
            tables.abort()
            raise
        write_json(
            out_dir / MANIFEST,
            build_manifest(
                config,
                plan,
                counts,
                outputs,
                executor=handle.describe(),
                chunk_size=chunk_size,
                wall_time=time.perf_counter() - started,
                kernel_cpu=kernel_seconds,
                facts=facts or None,
            ),
            # (not flushed to disk, like the tables it describes: should a power cut
            # lose it, the next run computes the sweep again, see _check_existing)
            durable=False,
        )
        store.remove()
        # Only now: closing the pool while the files are finished would hold up this
        # thread (the pool's threads take the interpreter lock).  The workers, idle
        # since their last chunk, may still be exiting when this returns.
        closed = handle.close_soon()
    finally:
        closed()
        discard(replaced)
    wall = time.perf_counter() - started
    return SweepReport(out_dir, n, computed, counts, wall, False, kernel_seconds)
