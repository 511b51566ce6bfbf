"""Chunked, crash-safe storage of a sweep's results.

While a sweep runs, every finished chunk of strides is one file
``chunks/rows-<start>-<stop>.npy`` (its stored rows: inputs and the table's kernel
outputs), written to a temporary name (by the worker itself, where it shares this
disk) and renamed: a file of that name is complete, so a sweep killed at any moment
keeps every chunk it finished. ``chunks/plan.json`` (flushed to disk before any
chunk) records which config (and which build of cpod) the chunks belong to.

Meanwhile the rows are streamed, in row order, into temporary ``strides.parquet`` and
``strides.csv`` (OrderedTables: a chunk that finishes early waits for the ones before
it; Parquet in row groups of a fixed size), so the files depend only on the rows,
never on chunk sizes, worker counts or the order chunks finished in.  When the last
row is written the files are renamed into place, ``manifest.json`` (with their sizes
and digests) is written, and the chunks are removed.

Only the plan and the manifest are flushed to disk: the rest is left to the system
to write back, so that the disk is not kept busy beside the workers.  Whatever a
power cut cuts short or damages is found (a chunk by its size, header and CRC-32, a
finished table by the size and digest in the manifest) and computed again.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import mmap
import os
import re
import shutil
import uuid
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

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
BLOCK_ROWS = 16_384  # rows per Parquet row group
# Raise when the tables' bytes change outside compiled code (the schema, Parquet's
# settings, the row groups): finished results of another version are computed again.
TABLES_VERSION = 2
REPLACED = ".replaced-"  # the prefix of results that --force set aside
_CHUNK_NAME = re.compile(r"^rows-(\d+)-(\d+)\.npy$")


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _temporary(folder: Path | str, stem: str) -> Path:
    """A new hidden name ``.<stem>.<pid>.<random>.tmp`` in ``folder``: never a
    result's name, and what remove_unfinished removes if it is left behind."""
    return Path(folder) / f".{stem}.{os.getpid()}.{uuid.uuid4().hex}.tmp"


def write_atomic(path: Path, write: Callable[[BinaryIO], object], durable: bool = True) -> None:
    """Call ``write(file)`` on a temporary file beside ``path`` and rename it to
    ``path``: readers see the old file or the complete new one, whenever the process
    is killed.  ``durable``: the file and the rename are also flushed to disk first,
    so that a power cut cannot lose them either."""
    tmp = _temporary(path.parent, path.name)
    try:
        with open(tmp, "wb") as handle:
            write(handle)
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    if durable:
        _fsync_dir(path.parent)


def unfinished_path(folder: Path | str, kind: str, start: int, stop: int) -> Path:
    """A new temporary name in ``folder`` for a worker's ``kind`` (here "csv") of
    rows start .. stop: never taken for a finished chunk, removed if left behind."""
    return _temporary(folder, f"{kind}-{start:012d}-{stop:012d}")


def remove_unfinished(folder: Path, prefix: str = ".") -> None:
    """Temporary files and folders (whose names begin with ``prefix``) left in
    ``folder`` by a sweep that was killed."""
    if folder.is_dir():
        discard(list(folder.glob(f"{prefix}*.tmp")))


def set_aside(paths: list[Path]) -> list[Path]:
    """Rename those of ``paths`` that exist to temporary names beside them (at once,
    whatever their size: removing them can wait, see discard); returns the new names."""
    moved = []
    for path in paths:
        if path.exists():
            aside = _temporary(path.parent, f"{REPLACED[1:]}{path.name}")
            os.replace(path, aside)
            moved.append(aside)
    return moved


def discard(paths: list[Path]) -> None:
    """Remove these files and folders (those that are left)."""
    for path in paths:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


@functools.cache
def _npy_header(n: int) -> bytes:
    """The .npy header of n stored rows (C-ordered float64), as np.save writes it."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (n, N_ROW)}
    )
    return header.getvalue()


def write_rows(handle: BinaryIO, rows: np.ndarray) -> None:
    """Stored rows as an .npy file (np.load reads it), and after the array the CRC-32
    of its data (8 bytes), by which read_rows can tell a damaged chunk."""
    rows = np.ascontiguousarray(rows, dtype="<f8")
    handle.write(_npy_header(len(rows)))
    handle.write(rows.data)
    handle.write(zlib.crc32(rows.data).to_bytes(8, "little"))


def _rows_file_size(n: int) -> int:
    return len(_npy_header(n)) + n * N_ROW * 8 + 8


def read_rows(path: Path, n: int, verify: bool = False) -> np.ndarray | None:
    """The n stored rows in the file ``path``, mapped, not read: copy-on-write, so a
    plain writeable array (as the compiled CSV writer takes); None if it is not
    exactly such a file (a chunk whose data a power cut lost is empty or short), or
    (``verify``) its data do not have their CRC-32."""
    header = _npy_header(n)
    size = _rows_file_size(n)
    try:
        with open(path, "rb") as handle:
            if os.fstat(handle.fileno()).st_size != size or handle.read(len(header)) != header:
                return None
            view = mmap.mmap(handle.fileno(), size, access=mmap.ACCESS_COPY)
    except (OSError, ValueError):
        return None
    rows = np.frombuffer(view, np.float64, n * N_ROW, len(header)).reshape(n, N_ROW)
    if verify and zlib.crc32(rows.data) != int.from_bytes(view[size - 8 :], "little"):
        return None
    return rows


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
        self._checked: set[tuple] = set()  # chunk files found whole: (path, size, mtime)

    @property
    def plan_path(self) -> Path:
        return self.dir / PLAN

    def plan(self) -> dict | None:
        return read_json(self.plan_path)

    def start(self, plan: dict) -> None:
        """Begin the chunks of a new sweep: cpod's files left in the folder (of a
        sweep whose plan is gone) are removed; anything else there is refused."""
        if self.dir.is_dir():
            for path in self.dir.iterdir():
                ours = _CHUNK_NAME.match(path.name) or path.name == PLAN
                if not ours and not (path.name.startswith(".") and path.name.endswith(".tmp")):
                    raise ValueError(f"{path} is not a file of cpod's; move it away")
            discard(list(self.dir.iterdir()))
        self.dir.mkdir(parents=True, exist_ok=True)
        write_json(self.plan_path, plan)

    def path(self, start: int, stop: int) -> Path:
        return self.dir / f"rows-{start:012d}-{stop:012d}.npy"

    def save(self, start: int, rows: np.ndarray) -> Path:
        """Store the finished rows start .. start + len(rows) (atomically).

        Not flushed to disk one by one (that costs as much CPU as writing a chunk's
        CSV text): a sweep killed at any moment keeps every chunk, as the system
        does; after a power cut, a chunk the disk had not got whole is found short
        or damaged (``ranges`` drops it) and computed again."""
        assert rows.ndim == 2 and rows.shape[1] == N_ROW
        path = self.path(start, start + len(rows))
        write_atomic(path, lambda handle: write_rows(handle, rows), durable=False)
        return path

    def load(self, start: int, stop: int) -> np.ndarray:
        """The stored rows start .. stop (a chunk this sweep saved, or found whole)."""
        rows = read_rows(self.path(start, stop), stop - start)
        if rows is None:
            raise RuntimeError(f"{self.path(start, stop)}: not the chunk this sweep saved")
        return rows

    def ranges(self) -> list[tuple[int, int, Path]]:
        """The stored chunks (start, stop, path), sorted.  A file that is not a whole
        chunk (its size, header and CRC-32 are checked, once) is removed."""
        found = []
        if not self.dir.is_dir():
            return found
        for path in self.dir.iterdir():
            match = _CHUNK_NAME.match(path.name)
            if match:
                start, stop = int(match[1]), int(match[2])
                try:
                    seen = path.stat()
                except OSError:
                    continue
                key = (path, seen.st_size, seen.st_mtime_ns)
                whole = key in self._checked or (
                    stop > start and read_rows(path, stop - start, verify=True) is not None
                )
                if whole:
                    self._checked.add(key)
                    found.append((start, stop, path))
                else:
                    path.unlink(missing_ok=True)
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
        """Remove the folder: at once (renamed aside first, so that a run killed
        meanwhile leaves no chunks without their plan), then its files."""
        discard(set_aside([self.dir]))


class TableWriter:
    """Writes rows, in order, to temporary strides.parquet and strides.csv.

    CSV lines go out as each piece of rows comes (cpod.sweep.csv_rows: the bytes of
    Arrow's CSV writer); Parquet gets row groups of exactly BLOCK_ROWS (the last one
    shorter), each built from its rows at once.  Either way the files depend on the
    rows alone, not on how they were cut into pieces."""

    def __init__(self, out_dir: Path, options: StrideOptions) -> None:
        self.out_dir, self.options = out_dir, options
        self.counts: dict[str, int] = {}
        # The next row group's rows, in a buffer used again for each: column-major,
        # so that each column goes to Arrow as it is, without another copy.
        self._block = np.empty((BLOCK_ROWS, N_ROW), order="F")
        self._held = 0
        self._parquet_tmp = _temporary(out_dir, PARQUET)
        self._csv_tmp = _temporary(out_dir, CSV)
        # The string columns arrive dictionary-encoded, as Parquet stores them; no
        # Arrow schema is stored, so they read back as plain strings.  Dictionary
        # encoding tried on float columns costs half the writing time for nothing;
        # min/max statistics of the string columns, a third of theirs (and a reader
        # can skip row groups by the numbers, not by those few labels).
        self._parquet = pq.ParquetWriter(
            self._parquet_tmp,
            ENCODED_SCHEMA,
            compression="snappy",
            use_dictionary=list(STRING_COLUMNS),
            write_statistics=[n for n in ENCODED_SCHEMA.names if n not in STRING_COLUMNS],
            store_schema=False,
        )
        self._parquet_digest = _AppendedDigest(self._parquet_tmp)
        # unbuffered: what is written goes straight to the file, and so can a copy
        # from a file (_append_csv_file) in between
        self._csv = open(self._csv_tmp, "wb", buffering=0)  # noqa: SIM115 (see finish/abort)
        self._csv_digest = hashlib.sha256()
        self._write_csv(csv_header())

    def _write_csv(self, data) -> None:
        self._csv_digest.update(data)
        _write_all(self._csv, data)

    def _append_csv_file(self, piece: Path) -> None:
        """Append the CSV lines a worker wrote to ``piece``, copied by the kernel
        (copy_file_range) where it can, and remove the piece."""
        with open(piece, "rb") as source:
            size = os.fstat(source.fileno()).st_size
            if size:
                with mmap.mmap(source.fileno(), 0, access=mmap.ACCESS_READ) as view:
                    self._csv_digest.update(view)
                    copied = _copy_file_range(source.fileno(), self._csv.fileno(), size)
                    if copied < size:  # no (more) kernel copy here: write the rest
                        _write_all(self._csv, memoryview(view)[copied:])
        piece.unlink()

    def feed(self, rows: np.ndarray, csv: bytes | Path | None = None) -> None:
        """Append rows; ``csv``: their strides.csv lines, if a worker made them, as
        bytes or a file (which is then removed)."""
        if not len(rows):
            return
        if csv is None:
            self._write_csv(strides_csv(rows, self.options))
        elif isinstance(csv, Path):
            self._append_csv_file(csv)
        else:
            self._write_csv(csv)
        while len(rows):
            take = min(BLOCK_ROWS - self._held, len(rows))
            self._block[self._held : self._held + take] = rows[:take]
            self._held += take
            rows = rows[take:]
            if self._held == BLOCK_ROWS:
                self._write_row_group()

    def _write_row_group(self) -> None:
        block, self._held = self._block[: self._held], 0
        labels = row_labels(block, self.options)
        index, names = labels["status"]
        for name, count in zip(names, np.bincount(index, minlength=len(names)), strict=True):
            self.counts[name] = self.counts.get(name, 0) + int(count)
        table = strides_table(block, self.options, labels)
        self._parquet.write_table(table, row_group_size=len(block))
        self._parquet_digest.catch_up()  # (hashed as it grows, while workers compute)

    def finish(self) -> tuple[dict[str, int], dict[str, dict]]:
        """Write what is left and put both files in place; returns the counts per
        status and, per file, its SHA-256 digest and size ("sha256", "bytes").

        The files are not flushed to disk here: that would make the disk write them
        while the workers compute (on this machine it cost about as much as all the
        rest of the output).  The system writes them back; the manifest records
        their sizes and digests, so that a file a power cut damaged is not taken
        for a finished sweep (see runner._check_existing)."""
        if self._held:
            self._write_row_group()
        if not self.counts:  # no rows at all: still a valid, empty table
            self._parquet.write_table(pa.Table.from_pylist([], schema=ENCODED_SCHEMA))
        self._close()
        digests = {PARQUET: self._parquet_digest.catch_up(), CSV: self._csv_digest.hexdigest()}
        self._parquet_digest.close()
        outputs = {}
        for name, tmp in ((PARQUET, self._parquet_tmp), (CSV, self._csv_tmp)):
            outputs[name] = {"sha256": digests[name], "bytes": tmp.stat().st_size}
            os.replace(tmp, self.out_dir / name)
        return {k: self.counts[k] for k in sorted(self.counts)}, outputs

    def _close(self) -> None:
        self._parquet.close()
        self._csv.close()

    def abort(self) -> None:
        try:
            self._close()
        finally:
            self._parquet_digest.close()
            self._parquet_tmp.unlink(missing_ok=True)
            self._csv_tmp.unlink(missing_ok=True)


def _write_all(file: BinaryIO, data) -> None:
    """Write all of ``data`` to an unbuffered file (whose write may take part)."""
    view = memoryview(data).cast("B")
    while len(view):
        view = view[file.write(view) :]


def _copy_file_range(source: int, target: int, size: int) -> int:
    """Copy ``size`` bytes from ``source``'s start to ``target``'s position inside
    the kernel, as far as it can; returns how many were copied (the caller writes
    the rest)."""
    copied = 0
    try:
        while copied < size:
            n = os.copy_file_range(source, target, size - copied, copied)
            if n == 0:
                break
            copied += n
    except (AttributeError, OSError):  # none on this system or file system, or no more
        pass
    return copied


def file_sha256(path: Path) -> str:
    """The SHA-256 digest of a file, as the manifest records it."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class _AppendedDigest:
    """SHA-256 of a file that another writer only appends to (Parquet's): catch_up()
    hashes what was appended since and returns the digest so far."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_RDONLY)
        self._done = 0
        self._digest = hashlib.sha256()

    def catch_up(self) -> str:
        size = os.fstat(self._fd).st_size
        if size > self._done:
            with (
                mmap.mmap(self._fd, size, access=mmap.ACCESS_READ) as view,
                memoryview(view) as whole,
                whole[self._done :] as appended,
            ):
                self._digest.update(appended)
            self._done = size
        return self._digest.hexdigest()

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class OrderedTables:
    """Feeds a TableWriter in row order from chunks that finish in any order: chunks
    stored by an earlier run are read from disk, chunks of this run are held
    (mapped from their files, or in memory as dask sent them) until the rows before
    them are written (at most the chunks in flight).

    The chunks stored before are those found now; the writer starts (and takes
    those) at open(), or at the first add(): once the workers are busy."""

    def __init__(self, store: ChunkStore, n: int, out_dir: Path, options: StrideOptions) -> None:
        self.n = n
        self.next_row = 0
        self._waiting: dict[int, tuple[np.ndarray, bytes | Path | None]] = {}
        self._store = store
        self._on_disk = {start: stop for start, stop, _ in store.ranges()}
        self._out_dir, self._options = out_dir, options
        self.writer: TableWriter | None = None

    def open(self) -> None:
        if self.writer is None:
            self.writer = TableWriter(self._out_dir, self._options)
            self._advance()

    def add(self, start: int, rows: np.ndarray, csv: bytes | Path | None = None) -> None:
        self._waiting[start] = (rows, csv)
        if self.writer is None:
            self.open()
        else:
            self._advance()

    def _advance(self) -> None:
        while self.next_row < self.n:
            if self.next_row in self._waiting:
                rows, csv = self._waiting.pop(self.next_row)
            elif self.next_row in self._on_disk:
                rows = self._store.load(self.next_row, self._on_disk.pop(self.next_row))
                csv = None
            else:
                return
            self.writer.feed(rows, csv)
            self.next_row += len(rows)

    def finish(self) -> tuple[dict[str, int], dict[str, dict]]:
        self.open()
        if self.next_row != self.n:
            raise RuntimeError(f"rows {self.next_row}.. of {self.n} were never computed")
        return self.writer.finish()

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()
