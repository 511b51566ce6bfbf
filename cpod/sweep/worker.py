"""What a sweep worker runs: one chunk of strides through the compiled kernel's batch
loop (no per-stride Python objects), as one array of rows, with its strides.csv
lines: where the workers take every core, they encode the CSV text in parallel, so
that the parent, which only writes it, does not become the bottleneck.

A worker thread saves the rows in the chunk folder and hands both over in memory
(ChunkRows); a worker process on the parent's machine writes both to files in the
chunk folder and returns their names (ChunkFiles); a remote (dask) worker returns
them.  A worker process forked from the parent already has the sweep's inputs: it
is sent only which rows to run (sweep_inherited_chunk)."""

from __future__ import annotations

import time
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import numpy as np

from cpod.sim import codes
from cpod.sim.options import StrideOptions
from cpod.sweep.storage import ChunkStore, unfinished_path
from cpod.sweep.table import stored_rows, strides_csv
from cpod.sweep.table_files import CsvPiece, CsvText


class ChunkNotSaved(Exception):
    """A worker could not write its chunk's files (the disk, not the stride)."""


class ChunkFiles(NamedTuple):
    """A chunk's rows start .. stop as a worker left them: saved in the chunk folder
    (ChunkStore.save), and its CSV lines in an unfinished file with their CRC-32
    (computed here, while the text is at hand, so the parent need not read it), or
    None."""

    start: int
    stop: int
    csv: CsvPiece | None
    kernel_cpu: float  # (see SimulatedChunk)


class ChunkRows(NamedTuple):
    """A chunk's rows start .. start + len(rows) as a worker thread left them: saved
    in the chunk folder, and handed over with their CSV lines (or None)."""

    start: int
    rows: np.ndarray
    csv: CsvText | None
    kernel_cpu: float  # (see SimulatedChunk)


class SimulatedChunk(NamedTuple):
    """A chunk's stored rows (table.stored_rows), from row ``start`` of the sweep, and
    the CPU seconds its strides took in the stride kernel: this thread's time in the
    kernel's call alone, the strides' own cost, which the sweep's overhead is
    measured against (manifest.json, benchmarks/bench_sweep.py)."""

    start: int
    rows: np.ndarray
    kernel_cpu: float


def simulate_chunk(
    start: int, inputs: np.ndarray, opts: np.ndarray, integrator: str
) -> SimulatedChunk:
    """Simulate rows ``inputs`` (height, speed, angle, mass, r0, EI, g) of a sweep that
    begin at row ``start``."""
    n = len(inputs)
    # (fresh, writeable copies go to the compiled code: a read-only view would be
    # another type to it, and another compilation)
    out = np.empty((n, codes.N_OUT))
    ics = np.ascontiguousarray(inputs[:, :3])
    params = np.ascontiguousarray(inputs[:, 3:7])
    if n and integrator not in _LOADED:
        # Once per process, untimed: the compiled code loads (or compiles) at its
        # first call, which is not the strides' cost.  (A worker forked from the
        # parent inherits what the parent loaded.)
        _simulate(ics[:1], params[:1], opts, integrator, np.empty((1, codes.N_OUT)))
        _LOADED.add(integrator)
    cpu = time.thread_time()
    _simulate(ics, params, opts, integrator, out)
    cpu = time.thread_time() - cpu
    return SimulatedChunk(start, stored_rows(inputs, out), cpu)


_LOADED: set[str] = set()  # the integrators this process has called (simulate_chunk)


def _simulate(
    ics: np.ndarray, params: np.ndarray, opts: np.ndarray, integrator: str, out: np.ndarray
) -> None:
    """The kernel's outputs of these strides into ``out``."""
    if integrator == "scipy":
        from cpod.sim.scipy_path import run_stride_scipy

        for i in range(len(ics)):
            h, v, a = ics[i]
            run_stride_scipy(h, v, a, 0.0, np.array(params[i]), opts, out[i])
    else:
        from cpod.sim.kernel import run_strides

        run_strides(ics, params, opts, out)


def sweep_chunk(
    start: int, inputs: np.ndarray, options: StrideOptions, with_csv: bool = True
) -> tuple[int, np.ndarray, bytes | None, float]:
    """A sweep's task: simulate_chunk's (start, rows), (``with_csv``) the chunk's
    strides.csv lines, else None, and its kernel_cpu."""
    start, rows, cpu = simulate_chunk(start, inputs, options.as_array(), options.integrator)
    return start, rows, bytes(strides_csv(rows, options)) if with_csv else None, cpu


def sweep_chunk_to_files(
    start: int, inputs: np.ndarray, options: StrideOptions, with_csv: bool, out_dir: str
) -> ChunkFiles:
    """sweep_chunk for a worker process that shares the parent's disk: it saves the
    rows in the chunk folder of ``out_dir`` itself, and writes the CSV lines to a file
    there (for the parent to copy into strides.csv), so that nothing big is pickled
    or sent through a pipe."""
    _, rows, cpu = simulate_chunk(start, inputs, options.as_array(), options.integrator)
    csv = None
    with _saving_in(out_dir) as store:
        store.save(start, rows)
        if with_csv:
            text = strides_csv(rows, options)
            path = unfinished_path(store.dir, "csv", start, start + len(rows))
            csv = CsvPiece(path, zlib.crc32(text))
            with open(path, "wb") as handle:
                handle.write(text)
    return ChunkFiles(start, start + len(rows), csv, cpu)


def sweep_chunk_in_thread(
    start: int, inputs: np.ndarray, options: StrideOptions, with_csv: bool, out_dir: str
) -> ChunkRows:
    """sweep_chunk for a worker thread of the parent: it saves the rows in the chunk
    folder of ``out_dir`` and hands them over, with their CSV lines and CRC-32, in
    memory.  (The kernel and the CSV writer run without the interpreter lock.)"""
    _, rows, cpu = simulate_chunk(start, inputs, options.as_array(), options.integrator)
    with _saving_in(out_dir) as store:
        store.save(start, rows)
    csv = None
    if with_csv:
        text = strides_csv(rows, options)
        csv = CsvText(text, zlib.crc32(text))
    return ChunkRows(start, rows, csv, cpu)


@contextmanager
def _saving_in(out_dir: str) -> Iterator[ChunkStore]:
    """The chunk store of ``out_dir``; a file it cannot write is ChunkNotSaved."""
    store = ChunkStore(Path(out_dir))
    try:
        yield store
    except OSError as error:
        reason = error.strerror or str(error)
        message = f"{store.dir}: a worker cannot write its chunk there: {reason}"
        raise ChunkNotSaved(message) from None


# The sweep's inputs, as workers forked from the parent inherit them (inherited_inputs):
# their chunks are then named by their rows, and no inputs go through a pipe.
_INHERITED_INPUTS: list[np.ndarray] = []


@contextmanager
def inherited_inputs(inputs: np.ndarray) -> Iterator[None]:
    """In the parent, while it forks workers: they inherit ``inputs`` (without a
    copy: the pages are shared until written) for sweep_inherited_chunk."""
    _INHERITED_INPUTS.append(inputs)
    try:
        yield
    finally:
        _INHERITED_INPUTS.pop()


def sweep_inherited_chunk(
    start: int, stop: int, options: StrideOptions, with_csv: bool, out_dir: str
) -> ChunkFiles:
    """sweep_chunk_to_files for rows start .. stop of the inputs that this worker
    inherited from its parent (forked inside inherited_inputs)."""
    if not _INHERITED_INPUTS:
        raise RuntimeError("this worker was not forked from a sweep holding its inputs")
    inputs = _INHERITED_INPUTS[-1]
    return sweep_chunk_to_files(start, inputs[start:stop], options, with_csv, out_dir)


def failed_rows(inputs: np.ndarray) -> np.ndarray:
    """Rows for strides whose worker failed every time: status error, with a message."""
    out = np.full((len(inputs), codes.N_OUT), np.nan)
    out[:, codes.STATUS] = codes.ERROR
    out[:, codes.PHASES] = 0.0
    out[:, codes.ERR_CODE] = codes.ERR_WORKER_DIED
    out[:, codes.ERR_TIME] = 0.0
    return stored_rows(inputs, out)


def worker_setup() -> None:
    """Pool initializer.  Ctrl-C is the parent's to handle (it stops the pool); SIGTERM
    ends a worker at once (it may have inherited the parent's handler, which turns it
    into an interrupt); and a worker dies with its parent, so that a parent killed
    with SIGKILL leaves no worker behind blocked on a pipe nobody reads."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    parent = os.getppid()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG (Linux)
    except (OSError, AttributeError):  # pragma: no cover (not Linux)
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
