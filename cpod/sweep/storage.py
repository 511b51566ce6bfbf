"""Chunked, crash-safe storage of a sweep's results.

While a sweep runs, every finished chunk of strides is one file
``chunks/rows-<start>-<stop>.npy`` (its stored rows: inputs and the table's kernel
outputs), written to a temporary name (by the worker itself, where it shares this
disk) and renamed: a file of that name is complete, so a sweep killed at any moment
keeps every chunk it finished. ``chunks/plan.json`` (flushed to disk before any
chunk) records which config (and which build of cpod) the chunks belong to.

Meanwhile the rows are streamed, in row order, into temporary ``strides.parquet`` and
``strides.csv`` (cpod.sweep.table_files).  When the last row is written the files are
renamed into place, ``manifest.json`` (with their sizes and digests) is written, and
the chunks are removed.

Only the plan is flushed to disk: the rest is left to the system to write back, so
that the disk is not kept busy beside the workers.  Whatever a power cut cuts short
or damages is found (a chunk by its size, header and CRC-32, a finished table by the
size and CRC-32 in the manifest, a manifest by not being one) and computed again.
"""

from __future__ import annotations

import functools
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

from cpod.sweep.table import (
    N_ROW,
)

CHUNKS = "chunks"
PLAN = "plan.json"
PARQUET = "strides.parquet"
CSV = "strides.csv"
MANIFEST = "manifest.json"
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


def temporary_path(folder: Path | str, stem: str) -> Path:
    """A new hidden name ``.<stem>.<pid>.<random>.tmp`` in ``folder``: never a
    result's name, and what remove_unfinished removes if it is left behind."""
    return Path(folder) / f".{stem}.{os.getpid()}.{uuid.uuid4().hex}.tmp"


def write_atomic(path: Path, write: Callable[[BinaryIO], object], durable: bool = True) -> None:
    """Call ``write(file)`` on a temporary file beside ``path`` and rename it to
    ``path``: readers see the old file or the complete new one, whenever the process
    is killed.  ``durable``: the file and the rename are also flushed to disk first,
    so that a power cut cannot lose them either."""
    tmp = temporary_path(path.parent, path.name)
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
    return temporary_path(folder, f"{kind}-{start:012d}-{stop:012d}")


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
            aside = temporary_path(path.parent, f"{REPLACED[1:]}{path.name}")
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


def write_json(path: Path, data: dict, durable: bool = True) -> None:
    text = json.dumps(data, indent=2, sort_keys=True) + "\n"
    write_atomic(path, lambda f: f.write(text.encode()), durable)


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
