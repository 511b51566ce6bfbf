"""Chunked, crash-safe storage of a sweep's results.

While a sweep runs, every finished chunk of strides is one file
``chunks/rows-<start>-<stop>.npy`` (its inputs and the kernel's output rows), written
to a temporary name, flushed to disk and renamed: a file of that name is complete, so
a sweep killed at any moment keeps every chunk it finished. ``chunks/plan.json``
records which config (and which build of the compiled core) the chunks belong to.

Meanwhile the rows are streamed, in row order, into temporary ``strides.parquet`` and
``strides.csv`` (OrderedTables: a chunk that finishes early waits for the ones before
it; Parquet in row groups of a fixed size), so the files depend only on the rows,
never on chunk sizes, worker counts or the order chunks finished in.  When the last row is written
the files are renamed into place, ``manifest.json`` is written, and the chunks are
removed.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cpod.sim.options import StrideOptions
from cpod.sweep.table import (
    ENCODED_SCHEMA,
    N_ROW,
    STRING_COLUMNS,
    csv_header,
    row_labels,
    strides_csv,
    strides_table,
)

CHUNKS = "chunks"
PLAN = "plan.json"
PARQUET = "strides.parquet"
CSV = "strides.csv"
MANIFEST = "manifest.json"
BLOCK_ROWS = 16_384  # rows per Parquet row group and per CSV write
_CHUNK_NAME = re.compile(r"^rows-(\d+)-(\d+)\.npy$")


_fdatasync = getattr(os, "fdatasync", os.fsync)  # (macOS has no fdatasync)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, write, sync_dir: bool = True) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, flush it to disk and
    rename it to ``path``: readers see the old file or the complete new one.

    Without ``sync_dir`` the rename itself may be lost in a power cut (not in a
    crash of the process): the file is then missing, never partial."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    if sync_dir:
        _fsync_dir(path.parent)


def write_json(path: Path, data: dict) -> None:
    text = json.dumps(data, indent=2, sort_keys=True) + "\n"
    write_atomic(path, lambda f: f.write(text.encode()))


def read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class ChunkStore:
    """The ``chunks/`` folder of one sweep's output folder."""

    def __init__(self, out_dir: Path) -> None:
        self.dir = out_dir / CHUNKS

    @property
    def plan_path(self) -> Path:
        return self.dir / PLAN

    def plan(self) -> dict | None:
        return read_json(self.plan_path)

    def start(self, plan: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        write_json(self.plan_path, plan)

    def save(self, start: int, rows: np.ndarray) -> None:
        """Store the finished rows start .. start + len(rows) (atomically)."""
        assert rows.ndim == 2 and rows.shape[1] == N_ROW
        path = self.dir / f"rows-{start:012d}-{start + len(rows):012d}.npy"
        # A chunk lost to a power cut is recomputed: no directory sync per chunk.
        write_atomic(path, lambda f: np.save(f, np.ascontiguousarray(rows)), sync_dir=False)

    def ranges(self) -> list[tuple[int, int, Path]]:
        """The stored chunks (start, stop, path), sorted; unreadable ones are dropped."""
        found = []
        if not self.dir.is_dir():
            return found
        for path in self.dir.iterdir():
            match = _CHUNK_NAME.match(path.name)
            if match:
                found.append((int(match[1]), int(match[2]), path))
        return sorted(found)

    def missing(self, n: int) -> list[tuple[int, int]]:
        """Row ranges [start, stop) of 0..n that no stored chunk covers."""
        gaps, covered = [], 0
        for start, stop, _ in self.ranges():
            if start > covered:
                gaps.append((covered, min(start, n)))
            covered = max(covered, stop)
        if covered < n:
            gaps.append((covered, n))
        return [(a, b) for a, b in gaps if b > a]

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class TableWriter:
    """Writes rows, in order, to temporary strides.parquet and strides.csv.

    CSV lines go out as each piece of rows comes (cpod.sweep.csv_rows: the bytes of
    Arrow's CSV writer); Parquet gets row groups of exactly BLOCK_ROWS (the last one
    shorter), each built from its rows at once.  Either way the files depend on the
    rows alone, not on how they were cut into pieces."""

    def __init__(self, out_dir: Path, options: StrideOptions) -> None:
        self.out_dir, self.options = out_dir, options
        self.counts: dict[str, int] = {}
        self._pending: list[np.ndarray] = []
        self._held = 0
        tag = f"{os.getpid()}.{uuid.uuid4().hex}.tmp"
        self._parquet_tmp = out_dir / f".{PARQUET}.{tag}"
        self._csv_tmp = out_dir / f".{CSV}.{tag}"
        # The string columns arrive dictionary-encoded, as Parquet stores them; no
        # Arrow schema is stored, so they read back as plain strings.  Dictionary
        # encoding tried on float columns costs half the writing time for nothing.
        self._parquet = pq.ParquetWriter(
            self._parquet_tmp,
            ENCODED_SCHEMA,
            compression="snappy",
            use_dictionary=list(STRING_COLUMNS),
            store_schema=False,
        )
        self._csv = open(self._csv_tmp, "wb")  # noqa: SIM115 (closed in finish/abort)
        self._csv_digest = hashlib.sha256()
        self._write_csv(csv_header())

    def _write_csv(self, data) -> None:
        self._csv.write(data)
        self._csv_digest.update(data)

    def feed(self, rows: np.ndarray, csv: bytes | None = None) -> None:
        """Append rows; ``csv``: their strides.csv lines, if a worker made them."""
        if not len(rows):
            return
        self._write_csv(strides_csv(rows, self.options) if csv is None else csv)
        while len(rows):
            take = min(BLOCK_ROWS - self._held, len(rows))
            self._pending.append(rows[:take])
            self._held += take
            rows = rows[take:]
            if self._held == BLOCK_ROWS:
                self._write_row_group()

    def _write_row_group(self) -> None:
        block = np.concatenate(self._pending)
        self._pending, self._held = [], 0
        labels = row_labels(block, self.options)
        index, names = labels["status"]
        for name, count in zip(names, np.bincount(index, minlength=len(names)), strict=True):
            self.counts[name] = self.counts.get(name, 0) + int(count)
        table = strides_table(block, self.options, labels)
        self._parquet.write_table(table, row_group_size=len(block))
        # Flushed to disk as it goes (the parent has time while workers compute), so
        # that the final fsync has little left to wait for.
        self._csv.flush()
        _fdatasync(self._csv.fileno())

    def finish(self) -> tuple[dict[str, int], dict[str, str]]:
        """Write what is left and put both files in place; returns the counts per
        status and the files' SHA-256 digests."""
        if self._held:
            self._write_row_group()
        if not self.counts:  # no rows at all: still a valid, empty table
            self._parquet.write_table(pa.Table.from_pylist([], schema=ENCODED_SCHEMA))
        self._close()
        for tmp in (self._parquet_tmp, self._csv_tmp):
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
        digests = {PARQUET: _sha256(self._parquet_tmp), CSV: self._csv_digest.hexdigest()}
        os.replace(self._parquet_tmp, self.out_dir / PARQUET)
        os.replace(self._csv_tmp, self.out_dir / CSV)
        _fsync_dir(self.out_dir)
        return {k: self.counts[k] for k in sorted(self.counts)}, digests

    def _close(self) -> None:
        self._parquet.close()
        self._csv.close()

    def abort(self) -> None:
        try:
            self._close()
        finally:
            self._parquet_tmp.unlink(missing_ok=True)
            self._csv_tmp.unlink(missing_ok=True)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class OrderedTables:
    """Feeds a TableWriter in row order from chunks that finish in any order: chunks
    stored by an earlier run are read from disk, chunks of this run are held in
    memory until the rows before them are written (at most the chunks in flight)."""

    def __init__(self, store: ChunkStore, n: int, out_dir: Path, options: StrideOptions) -> None:
        self.n = n
        self.next_row = 0
        self._waiting: dict[int, np.ndarray] = {}
        self._on_disk = {start: path for start, _, path in store.ranges()}
        self.writer = TableWriter(out_dir, options)
        self._advance()

    def add(self, start: int, rows: np.ndarray, csv: bytes | None = None) -> None:
        self._waiting[start] = (rows, csv)
        self._advance()

    def _advance(self) -> None:
        while self.next_row < self.n:
            if self.next_row in self._waiting:
                rows, csv = self._waiting.pop(self.next_row)
            elif self.next_row in self._on_disk:
                rows, csv = np.load(self._on_disk.pop(self.next_row)), None
            else:
                return
            self.writer.feed(rows, csv)
            self.next_row += len(rows)

    def finish(self) -> tuple[dict[str, int], dict[str, str]]:
        if self.next_row != self.n:
            raise RuntimeError(f"rows {self.next_row}.. of {self.n} were never computed")
        return self.writer.finish()

    def abort(self) -> None:
        self.writer.abort()
