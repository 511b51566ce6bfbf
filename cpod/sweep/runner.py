"""run_sweep: a config's strides, in chunks, on an executor, into the results tables.
The folder is checked and locked (cpod.output_folder), the strides not yet saved run (executors,
schedule) into chunk files (chunks), in row order into the tables, then manifest.json."""

from __future__ import annotations

import datetime as dt
import math
import os
import sys
import time
from collections import deque
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager, suppress
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import NamedTuple

from cpod.output_folder import (
    MANIFEST,
    REPORT_RECORD,
    TABLES,
    FolderLock,
    check_folder,
    discard,
    make_folder,
    matches_record,
    read_manifest,
    read_report_record,
    remove_leftovers,
    write_json,
)
from cpod.partial_files import removed_if_stopped
from cpod.sim.options import StrideOptions
from cpod.sweep.chunks import (
    ChunkDone,
    ChunkStore,
    InRowOrder,
    RunSpec,
    gaps,
    load_kernel,
    run_chunk,
    save_chunk,
)
from cpod.sweep.config import SweepConfig, stride_options
from cpod.sweep.executors import EXECUTORS, Pool, default_executor
from cpod.sweep.initial_conditions import chunk_inputs, count_strides
from cpod.sweep.manifest import (
    LastRun,
    build_manifest,
    environment,
    kernel_fingerprint,
    tables_fingerprint,
)
from cpod.sweep.schedule import (  # (SweepWorkersFailing: raised through run_sweep)
    StopRequested,
    StopSignals,
    SweepWorkersFailing,
    chunks_of,
    run_chunks,
    stop_signals_noted,
)
from cpod.sweep.tables import SCHEMAS, TableWriter, failed_table

__all__ = ["SweepInterrupted", "SweepRefused", "SweepSetupError", "SweepWorkersFailing"]
__all__ += ["DEFAULT_CHUNK_SIZE", "SweepReport", "run_sweep"]

DEFAULT_CHUNK_SIZE = 8000  # see docs/performance.md: fewer, larger chunks cost less


class SweepRefused(Exception):
    """Existing results belong to another config: left untouched (one line)."""


class SweepSetupError(Exception):
    """The output folder cannot be set up (one line for the user)."""


class SweepInterrupted(Exception):
    """Stopped by a signal; every finished chunk is on disk."""

    def __init__(self, done: int, total: int, out_dir: Path, signum: int) -> None:
        super().__init__(
            f"interrupted: {done} of {total} strides are saved in {out_dir}; "
            "run the same command again to finish"
        )
        self.done, self.total, self.signum = done, total, signum


@dataclass(frozen=True)
class SweepReport:
    """What run_sweep did."""

    out_dir: Path
    n_strides: int  # strides in the config
    computed: int  # by this run (the rest were saved by an earlier one)
    status_counts: dict[str, int]  # strides per status
    wall_time: float  # seconds this run took
    up_to_date: bool  # the results were already complete (nothing was run)
    kernel_cpu: float = 0.0  # CPU s the strides computed now took in the kernel, all workers
    runs: bool = False  # each row a run of strides (status_counts: of their first strides)

    def summary(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.status_counts.items())
        rows = f"{self.n_strides} runs (first strides: {counts})" if self.runs else (
            f"{self.n_strides} strides ({counts})")  # fmt: skip
        if self.up_to_date:
            return f"{self.out_dir}: up to date, {rows}"
        return f"{rows} in {self.wall_time:.1f} s; {self.computed} computed now -> {self.out_dir}"


def _existing_state(out_dir: Path, store: ChunkStore, plan: dict, force: bool) -> str:
    """'complete' (done, by this build), 'resume' or 'new' (cpod's results there, of
    this config by another build, or of another one with ``force``, are removed)."""
    manifest, previous = read_manifest(out_dir), store.plan()
    if not force:  # keeps: a changed config is refused unless --force
        for found, what in ((previous, "partial results"), (manifest, "results")):
            if found is not None and found["config_hash"] != plan["config_hash"]:
                raise SweepRefused(
                    f"{out_dir}: holds {what} of a different config; they are left "
                    "untouched (use --force to replace them)"
                )
        if previous is not None:
            if all(previous[key] == plan[key] for key in ("kernel", "tables")):
                return "resume"
        elif (
            manifest is not None
            and manifest.get("kernel_fingerprint") == plan["kernel"]
            and manifest.get("tables_fingerprint") == plan["tables"]
            and all(matches_record(out_dir / name, manifest["outputs"][name]) for name in TABLES)
        ):
            return "complete"
    # (reports before their record, and both before the results they describe; tables
    # before the manifest: at no moment is anything unaccounted for, nor a report's
    # folder left without the results that made it a sweep's)
    replaced = [out_dir / name for name in (*TABLES, MANIFEST)]
    if force:  # (the reports described the results replaced)
        reports = read_report_record(out_dir) or []
        replaced = [out_dir / name for name in (*reports, REPORT_RECORD)] + replaced
    discard(replaced)
    return "new"


def _progress(total: int, initial: int, quiet: bool):
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the process pool may fork
    disable = True if quiet else (None if sys.stderr.isatty() else True)
    style = {"unit": "stride", "unit_scale": True, "dynamic_ncols": True, "file": sys.stderr}
    return tqdm(total=total, initial=initial, disable=disable, **style)


@contextmanager
def _locked(out_dir: Path, shown: Path, n: int) -> Iterator[StopSignals]:
    """The folder locked, and SIGINT and SIGTERM noted: the sweep stops at its next
    turn, and cleaning up is never cut short (keeps: nothing finished is lost) unless
    a second signal comes meanwhile."""
    with stop_signals_noted() as signals:
        # (a second signal: the command ends at once, with what is saved by then)
        store = ChunkStore(out_dir)
        signals.last_words = lambda: str(SweepInterrupted(store.saved(n), n, shown, 0))
        lock = FolderLock(out_dir)
        lock.acquire()  # keeps: one sweep per folder at a time
        try:
            yield signals
        finally:
            lock.release()
        if signals.requested():  # (one that came after the last chunk: all is saved)
            raise SweepInterrupted(n, n, shown, int(signals.signum))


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
    """Run, or resume, the sweep of a config into its results folder.

    Parameters
    ----------
    config : SweepConfig
        The validated config (cpod.sweep.config.load_config).
    out_dir : Path, optional
        The output folder; by default ``results/<config name>``.
    workers : int
        Worker threads or processes (at most one per chunk); with ``address``, at
        least as many as the dask scheduler has threads.
    executor : {"thread", "process", "dask"}, optional
        By default threads, or processes for the scipy integrator.
    address : str, optional
        A dask scheduler, ``tcp://HOST:PORT`` (its workers must see ``out_dir``);
        only with ``executor="dask"``, which without it starts a LocalCluster.
    chunk_size : int
        Most strides per chunk of work.
    force : bool
        Replace cpod's results of another config in ``out_dir``.
    quiet : bool
        No progress bar.

    Returns
    -------
    SweepReport
        Counts per status, strides computed now, wall and kernel CPU time [s].

    Raises
    ------
    FolderRefused
        ``out_dir`` holds files cpod did not write or another command's output
        (cpod.output_folder.check_owner), cannot be made, or another cpod command is
        writing it.
    SweepRefused
        ``out_dir`` holds results of another config (and not ``force``).
    SweepInterrupted
        SIGINT or SIGTERM while the chunks ran; the finished chunks are saved.
    """
    how = _How(workers, executor, address, chunk_size, quiet)
    how.check()
    started = time.perf_counter()
    shown = Path(out_dir) if out_dir is not None else Path("results") / config.name
    # Where the system will put it (``new/..`` included), checked before anything is made.
    out_dir = Path(os.path.realpath(shown))
    n = count_strides(config)
    check_folder(out_dir)  # (before writing anything there, the lock included)
    make_folder(out_dir, "results")
    with _locked(out_dir, shown, n) as signals:
        check_folder(out_dir)  # (again: the folder may have changed before the lock)
        sweep = _Sweep.of(config, out_dir, shown, n)
        plan = sweep.plan(force)
        if plan is None:  # (complete)
            counts = read_manifest(out_dir)["status_counts"]  # type: ignore[index]
            return SweepReport(shown, n, 0, counts, 0.0, True, runs="run" in config.resolved)
        return _finish(sweep, plan, how, signals, started)


class _How(NamedTuple):
    """How run_sweep runs its chunks (its arguments of that name)."""

    workers: int
    executor: str | None
    address: str | None
    chunk_size: int
    quiet: bool

    def check(self) -> None:
        """ValueError for arguments run_sweep cannot take."""
        executor, address = self.executor, self.address
        if executor is not None and executor not in EXECUTORS:
            raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
        if address is not None and executor != "dask":
            raise ValueError(f"address {address!r} needs executor='dask', got {executor!r}")
        if self.chunk_size < 1 or self.workers < 1:
            raise ValueError(
                f"chunk_size and workers must be >= 1, got {self.chunk_size}, {self.workers}"
            )


def _finish(
    sweep: _Sweep, plan: dict, how: _How, signals: StopSignals, started: float
) -> SweepReport:
    """Compute the rows not stored yet, write the tables and the manifest (run_sweep's
    steps once the folder is locked and its plan made)."""
    n, config = sweep.n, sweep.config
    stored = sweep.store.stored(n, config.hash)
    work = chunks_of(gaps(stored, n), how.chunk_size, how.workers)
    computed = sum(stop - start for start, stop, _ in work)
    kind = how.executor or default_executor(sweep.options.integrator)
    pool = Pool(kind, min(how.workers, max(1, len(work))), how.address)  # (no idle workers)
    with ExitStack() as stack:  # (a second signal ends the command: no temporary tables)
        for name in TABLES:
            stack.enter_context(removed_if_stopped(sweep.out_dir / name))
        writer = TableWriter(sweep.out_dir, SCHEMAS[config.kind, int(sweep.run is not None)])
        tables = InRowOrder(writer, stored, config.hash)
        try:
            if work:
                _compute(sweep, work, pool, tables, signals, how.quiet)
            tables.advance()  # (a resumed sweep's stored chunks, if nothing else came)
            if tables.next_row != n:
                raise RuntimeError(f"rows {tables.next_row}.. of {n} were never computed")
            paths, outputs, counts = writer.finish()
        except BaseException:
            pool.close(kill=True)
            writer.abort()
            raise
        for name in TABLES:
            paths[name].replace(sweep.out_dir / name)
    wall = time.perf_counter() - started
    sweep.write_manifest(plan, counts, outputs, pool.describe(), how.chunk_size, wall)
    wall, cpu = time.perf_counter() - started, math.fsum(sweep.kernel_cpu)
    return SweepReport(sweep.shown, n, computed, counts, wall, False, cpu, sweep.run is not None)


@dataclass
class _Sweep:
    """One sweep under way in its locked folder: what run_sweep's steps share."""

    config: SweepConfig
    out_dir: Path
    shown: Path  # (the folder as the user named it)
    n: int  # strides (or runs)
    store: ChunkStore
    options: StrideOptions
    run: RunSpec | None  # (a sweep of runs: their strides and controller)
    kernel_cpu: list[float] = field(default_factory=list)  # (per chunk computed now)
    facts: dict = field(default_factory=dict)  # manifest.environment()

    @classmethod
    def of(cls, config: SweepConfig, out_dir: Path, shown: Path, n: int) -> _Sweep:
        from cpod.gait.run_config import run_settings  # (a sweep of runs' settings)

        settings = run_settings(config.resolved.get("run"))
        run = None if settings is None else RunSpec(*settings)
        return cls(config, out_dir, shown, n, ChunkStore(out_dir), stride_options(config), run)

    def plan(self, force: bool) -> dict | None:
        """The chunks' plan (a new one, or the stored one resumed); None if the results
        are complete (_existing_state)."""
        builds = {"kernel": kernel_fingerprint(), "tables": tables_fingerprint()}
        now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        plan = {"config_hash": self.config.hash, **builds, "n_strides": self.n, "started": now}
        remove_leftovers(self.out_dir)
        state = _existing_state(self.out_dir, self.store, plan, force)
        if state == "complete":
            return None
        if state == "new":
            self.store.start(plan)
        return self.store.plan() or plan

    def task(self, start: int, stop: int, stop_flag) -> tuple:
        """What a worker runs for rows start .. stop: run_chunk and its arguments."""
        inputs = chunk_inputs(self.config, start, stop)
        config, folder = self.config, str(self.store.dir)
        return run_chunk, start, inputs, self.options, folder, config.hash, self.run, stop_flag

    def failed_chunk(self, start: int, stop: int) -> Path:
        """The chunk of rows start .. stop that always failed, saved as error rows."""
        inputs = chunk_inputs(self.config, start, stop)
        table = failed_table(inputs, self.options, self.run is not None)
        return save_chunk(self.store.dir, start, table, self.config.hash)

    def saved(self) -> int:
        """The rows the stored chunks hold."""
        missing = gaps(self.store.stored(self.n, self.config.hash), self.n)
        return self.n - sum(stop - start for start, stop in missing)

    def write_manifest(
        self, plan: dict, counts: dict, outputs: dict, executor: str, chunk_size: int, wall: float
    ) -> None:
        """manifest.json, flushed to disk (a manifest a power cut lost would leave the
        tables unaccounted for); then the chunks go."""
        run = LastRun(executor, chunk_size, wall, math.fsum(self.kernel_cpu))
        manifest = build_manifest(self.config, plan, counts, outputs, run, self.facts or None)
        write_json(self.out_dir / MANIFEST, manifest, durable=True)
        self.store.remove()


def _compute(
    sweep: _Sweep, work: deque, pool: Pool, tables: InRowOrder, signals: StopSignals, quiet: bool
) -> None:
    """Run the chunks of ``work`` on ``pool`` into ``tables``, a progress bar on the
    way; SweepInterrupted at a stop request, once the workers are done."""
    load_kernel(sweep.options, sweep.run)  # (threads share it, forked workers inherit it)
    computed = sum(stop - start for start, stop, _ in work)
    with _progress(sweep.n, sweep.n - computed, quiet) as bar:

        def keep(done: ChunkDone) -> None:
            if not sweep.facts:  # (asked while the workers compute)
                sweep.facts.update(environment())
            tables.add(done.start, done.stop, Path(done.path))
            sweep.kernel_cpu.append(done.kernel_cpu)
            bar.update(done.stop - done.start)

        def give_up(start: int, stop: int) -> None:
            tables.add(start, stop, sweep.failed_chunk(start, stop))
            bar.update(stop - start)

        stop_flag = pool.stop_flag(signals.requested)  # (seen between kernel calls)
        task = partial(sweep.task, stop_flag=stop_flag)
        try:
            with suppress(StopRequested):
                run_chunks(pool, work, task, keep, give_up, signals.requested)
        finally:
            # (threads and dask's workers give their chunks up at their next call of
            # the kernel; processes are killed)
            pool.close(kill=signals.requested())
    if signals.requested():
        raise SweepInterrupted(sweep.saved(), sweep.n, sweep.shown, int(signals.signum))
