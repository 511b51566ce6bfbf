"""A sweep's chunks: what every executor's workers run (a chunk's inputs in, a chunk file
out), and the ``chunks/`` folder keeping the finished ones until the tables are written.
A chunk file, ``chunks/rows-START-STOP-CRC.arrow``, is its results table as an Arrow IPC
file, written atomically; one damaged since fails its CRC-32, schema or row count when
read and is computed again.  ``chunks/plan.json`` says which config and build they are of."""

from __future__ import annotations

import os
import time
import zlib
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa

from cpod.models import model_module
from cpod.output_folder import (
    CHUNK_NAME,
    CHUNKS,
    PLAN,
    discard,
    is_temporary,
    read_plan,
    remove_chunk_folder,
    temporary_path,
    write_atomic,
    write_json,
)
from cpod.sim.batch import run_rows, stride_rows
from cpod.sim.options import StrideOptions
from cpod.sweep.tables import SCHEMAS, TableWriter, results_table

_CONFIG_KEY = "cpod_config_hash"  # in a chunk file's schema metadata


class ChunkDone(NamedTuple):
    """What a worker returns: rows start .. stop are saved in ``path``; their strides
    took ``kernel_cpu`` CPU seconds in the stride kernel (their own cost)."""

    start: int
    stop: int
    path: str
    kernel_cpu: float


class RunSpec(NamedTuple):
    """A sweep of runs: strides per run, the controller's compiled row (run_kernel)."""

    strides: int
    controller: tuple[float, ...]


_LOADED: set[str] = set()  # the integrators this process has called
# Strides per call of the compiled kernel (a fraction of a second): a stop is seen
# between calls, so that a chunk of long runs stops as promptly as one of strides.  A
# run is never cut (one call holds at least one whole run); each row's result is the
# kernel's whatever rows are called with it, so the tables do not depend on this.
STRIDES_PER_CALL = 2048


class ChunkStopped(Exception):
    """run_chunk gave its chunk up at a stop request: nothing of it is saved."""


def rows_per_call(options: StrideOptions, run: RunSpec | None = None) -> int:
    """How many rows one call of the kernel simulates: STRIDES_PER_CALL strides'
    worth (whole runs, at least one); the scipy integrator, one stride per call."""
    if options.integrator == "scipy":
        return 1
    return max(1, STRIDES_PER_CALL // (1 if run is None else run.strides))


def _simulate(
    inputs: np.ndarray,
    options: StrideOptions,
    run: RunSpec | None = None,
    stop: Callable[[], bool] | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The kernel's output rows (cpod.sim.codes) of strides ``inputs``; for runs, each
    run's first stride and the runs' summaries (cpod.sim.run_kernel).  The rows go to
    the kernel a few at a time (rows_per_call); ChunkStopped as soon as ``stop()``."""
    ics, params = inputs[:, :3], inputs[:, 3:]
    step = rows_per_call(options, run)
    parts = []
    for a in range(0, max(len(inputs), 1), step):  # (no rows: one call, of none)
        if stop is not None and stop():
            raise ChunkStopped(f"rows {a}..{len(inputs)} of the chunk were not run")
        parts.append(_call_kernel(ics[a : a + step], params[a : a + step], options, run))
    out = np.concatenate([part[0] for part in parts])
    return out, None if run is None else np.concatenate([part[1] for part in parts])


def _call_kernel(
    ics: np.ndarray, params: np.ndarray, options: StrideOptions, run: RunSpec | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """One call of the kernel on rows ``ics``, ``params``: _simulate's output of them."""
    if run is not None:
        return run_rows(ics, params, options, np.array(run.controller), run.strides)
    return stride_rows(ics, params, options), None


def load_kernel(options: StrideOptions, run: RunSpec | None = None) -> None:
    """Load (or compile) the integrator here on a stride of no consequence, not in a chunk."""
    key = f"{options.integrator}{'' if run is None else ' runs'}"
    if key not in _LOADED:
        params = model_module(options.model).Params()
        _simulate(np.array([[0.36, 0.7, 35.0, *params.record()]]), options, run)
        pa.array([0.0])  # (pyarrow imports pandas at its first array: once, here)
        _LOADED.add(key)


def run_chunk(
    start: int,
    inputs: np.ndarray,
    options: StrideOptions,
    folder: str,
    config_hash: str,
    run: RunSpec | None = None,
    stop: Callable[[], bool] | None = None,
) -> ChunkDone:
    """Simulate the strides (or runs) ``inputs`` (rows start .. of the sweep of config
    ``config_hash``) and save their results table in the chunk folder ``folder``.

    ``stop``, if given, is asked between calls of the kernel (rows_per_call); once
    it says True the chunk is given up (ChunkStopped), nothing of it saved."""
    load_kernel(options, run)
    cpu = time.thread_time()
    out, summary = _simulate(inputs, options, run, stop)
    cpu = time.thread_time() - cpu
    path = save_chunk(
        Path(folder), start, results_table(inputs, out, options, summary), config_hash
    )
    return ChunkDone(start, start + len(inputs), str(path), cpu)


def save_chunk(folder: Path, start: int, table: pa.Table, config_hash: str) -> Path:
    """Save ``table`` (rows start .. of config ``config_hash``) as a chunk file; its path."""
    sink = pa.BufferOutputStream()
    schema = table.schema.with_metadata({_CONFIG_KEY: config_hash})
    with pa.ipc.new_file(sink, schema) as writer:
        writer.write_table(table.replace_schema_metadata(schema.metadata))
    data = sink.getvalue()
    path = folder / f"rows-{start:012d}-{start + len(table):012d}-{zlib.crc32(data):08x}.arrow"
    # keeps: a sweep killed at any moment resumes from every chunk it finished
    write_atomic(path, lambda handle: handle.write(data))
    return path


def read_chunk(path: Path, config_hash: str) -> pa.Table | None:
    """The table in a chunk file if whole (the CRC-32 and rows its name says, a results
    schema) and made for config ``config_hash``; else None."""
    match = CHUNK_NAME.match(path.name)
    try:
        data = path.read_bytes()
    except OSError:
        return None
    if match is None or zlib.crc32(data) != int(match[3], 16):
        return None
    try:
        table = pa.ipc.open_file(pa.py_buffer(data)).read_all()
    except (pa.ArrowException, OSError, ValueError):
        return None
    made_for = (table.schema.metadata or {}).get(_CONFIG_KEY.encode())
    plain = table.schema.remove_metadata()
    whole = made_for == config_hash.encode() and len(table) == int(match[2]) - int(match[1])
    if not whole or not any(plain.equals(schema) for schema in SCHEMAS.values()):
        return None
    return table.replace_schema_metadata(None)


class ChunkStore:
    """The ``chunks/`` folder of one output folder."""

    def __init__(self, out_dir: Path) -> None:
        self.dir = out_dir / CHUNKS

    def plan(self) -> dict | None:
        return read_plan(self.dir)

    def start(self, plan: dict) -> None:
        """Begin a new sweep's chunks: cpod's old ones go; the folder appears with its
        plan in it, flushed to disk (keeps: no chunks folder without its plan)."""
        self.remove()
        staging = temporary_path(self.dir.parent, CHUNKS)
        staging.mkdir()
        write_json(staging / PLAN, plan, durable=True)
        staging.rename(self.dir)

    def stored(self, n: int, config_hash: str) -> dict[int, tuple[int, Path]]:
        """The whole chunks stored of rows 0 .. n (start -> (stop, path)), without
        overlaps; a file that fails read_chunk, or a temporary file, is removed."""
        found: dict[int, tuple[int, Path]] = {}
        covered = 0
        for path in sorted(self.dir.iterdir()) if self.dir.is_dir() else ():
            match = CHUNK_NAME.match(path.name)
            if is_temporary(path.name) or (match and read_chunk(path, config_hash) is None):
                discard([path])
            elif match and covered <= int(match[1]) and int(match[2]) <= n:
                found[int(match[1])] = (int(match[2]), path)
                covered = int(match[2])
        return found

    def saved(self, n: int) -> int:
        """How many of rows 0 .. n the chunk files' names cover (their contents not read:
        a count for a line, quick at any moment; stored() checks them)."""
        found: dict[int, tuple[int, Path]] = {}
        covered = 0
        with suppress(OSError):
            for name in sorted(os.listdir(self.dir)):
                match = CHUNK_NAME.match(name)
                if match and covered <= int(match[1]) and int(match[2]) <= n:
                    found[int(match[1])] = (int(match[2]), self.dir / name)
                    covered = int(match[2])
        return n - sum(stop - start for start, stop in gaps(found, n))

    def remove(self) -> None:
        """Remove the folder, renamed aside first: a killed run leaves no planless chunks."""
        if self.dir.is_dir() and not self.dir.is_symlink():
            aside = temporary_path(self.dir.parent, CHUNKS)
            self.dir.rename(aside)
            remove_chunk_folder(aside)


def gaps(stored: dict[int, tuple[int, Path]], n: int) -> list[tuple[int, int]]:
    """Row ranges [start, stop) of 0 .. n that no stored chunk covers."""
    found, covered = [], 0
    for start, (stop, _) in [*sorted(stored.items()), (n, (n, None))]:  # (n: the end)
        if start > covered:
            found.append((covered, min(start, n)))
        covered = max(covered, stop)
    return [(a, b) for a, b in found if b > a]


class InRowOrder:
    """Feeds the tables chunk by chunk in row order, whatever order chunks finish in
    (keeps: identical bytes across worker counts, chunk sizes and executors)."""

    def __init__(
        self, writer: TableWriter, ready: dict[int, tuple[int, Path]], config_hash: str
    ) -> None:
        self.writer, self.ready, self.next_row = writer, dict(ready), 0
        self.config_hash = config_hash

    def add(self, start: int, stop: int, path: Path) -> None:
        self.ready[start] = (stop, path)
        self.advance()

    def advance(self) -> None:
        """Write the chunks ready from the next row on."""
        while self.next_row in self.ready:
            stop, path = self.ready.pop(self.next_row)
            table = read_chunk(path, self.config_hash)  # (keeps: what is read back is verified)
            if table is None:
                raise OSError(f"{path}: damaged since it was written")
            self.writer.write(table)
            self.next_row = stop
