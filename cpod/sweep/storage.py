"""Chunked, crash-safe storage of a sweep's results.

While a sweep runs, every finished chunk of strides is one file
``chunks/rows-<start>-<stop>.npy`` (its inputs and the kernel's output rows), written
to a temporary name, flushed to disk and renamed: a file of that name is complete, so
a sweep killed at any moment keeps every chunk it finished. ``chunks/plan.json``
records which config (and which build of the compiled core) the chunks belong to.

At the end the chunks are streamed, in row order, into ``strides.parquet`` and
``strides.csv`` in fixed-size blocks, so the files depend only on the rows, never on
chunk sizes, worker counts or the order chunks finished in; then ``manifest.json``
is written and the chunks are removed.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from cpod.sim.options import StrideOptions
from cpod.sweep.table import N_ROW, RESULT_COLUMNS, strides_frame

CHUNKS = "chunks"
PLAN = "plan.json"
PARQUET = "strides.parquet"
CSV = "strides.csv"
MANIFEST = "manifest.json"
BLOCK_ROWS = 65_536  # rows per Parquet row group and per CSV write
_CHUNK_NAME = re.compile(r"^rows-(\d+)-(\d+)\.npy$")

_STRING_COLUMNS = ("status", "phases", "stride_class", "message")
SCHEMA = pa.schema(
    [
        pa.field(
            name,
            pa.string()
            if name in _STRING_COLUMNS
            else pa.bool_()
            if name == "toe_to_rolling"
            else pa.float64(),
        )
        for name in RESULT_COLUMNS
    ]
)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, write) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, flush it to disk and
    rename it to ``path``: readers see the old file or the complete new one."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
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
        write_atomic(path, lambda f: np.save(f, np.ascontiguousarray(rows)))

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

    def rows(self, n: int) -> Iterator[np.ndarray]:
        """All n rows in order, as the stored chunks hold them."""
        covered = 0
        for start, stop, path in self.ranges():
            if stop <= covered:
                continue
            if start > covered:
                raise RuntimeError(f"{self.dir}: rows {covered}..{start} are missing")
            block = np.load(path, mmap_mode="r")
            yield np.asarray(block[covered - start :])
            covered = stop
        if covered < n:
            raise RuntimeError(f"{self.dir}: rows {covered}..{n} are missing")

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


def _blocks(rows: Iterator[np.ndarray], size: int) -> Iterator[np.ndarray]:
    """Re-cut a stream of row arrays into blocks of exactly ``size`` rows (the last
    one shorter), so that what is written does not depend on how it was chunked."""
    pending: list[np.ndarray] = []
    held = 0
    for part in rows:
        while len(part):
            take = min(size - held, len(part))
            pending.append(part[:take])
            held += take
            part = part[take:]
            if held == size:
                yield np.concatenate(pending)
                pending, held = [], 0
    if held:
        yield np.concatenate(pending)


def write_tables(store: ChunkStore, n: int, out_dir: Path, options: StrideOptions) -> dict:
    """Stream the stored rows into strides.parquet and strides.csv (each written to a
    temporary name, renamed when complete).  Returns the counts per status."""
    counts: dict[str, int] = {}
    parquet_tmp = out_dir / f".{PARQUET}.{os.getpid()}.tmp"
    csv_tmp = out_dir / f".{CSV}.{os.getpid()}.tmp"
    try:
        with (
            pq.ParquetWriter(parquet_tmp, SCHEMA, compression="zstd") as parquet,
            open(csv_tmp, "wb") as csv_file,
            pa_csv.CSVWriter(
                csv_file, SCHEMA, write_options=pa_csv.WriteOptions(quoting_style="needed")
            ) as csv,
        ):
            for block in _blocks(store.rows(n), BLOCK_ROWS):
                frame = strides_frame(block, options)
                for status, count in frame["status"].value_counts(sort=False).items():
                    counts[str(status)] = counts.get(str(status), 0) + int(count)
                table = pa.Table.from_pandas(frame, schema=SCHEMA, preserve_index=False)
                table = table.replace_schema_metadata(None)
                parquet.write_table(table, row_group_size=BLOCK_ROWS)
                csv.write_table(table)
            if n == 0:
                empty = pa.Table.from_pylist([], schema=SCHEMA)
                parquet.write_table(empty)
                csv.write_table(empty)
        for tmp in (parquet_tmp, csv_tmp):
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
        os.replace(parquet_tmp, out_dir / PARQUET)
        os.replace(csv_tmp, out_dir / CSV)
        _fsync_dir(out_dir)
    finally:
        parquet_tmp.unlink(missing_ok=True)
        csv_tmp.unlink(missing_ok=True)
    return {k: counts[k] for k in sorted(counts)}
