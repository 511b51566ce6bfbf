"""The finished tables, strides.parquet and strides.csv, written in row order from
chunks that finish in any order (OrderedTables, TableWriter), so that the files
depend only on the rows, never on chunk sizes, worker counts or the order chunks
finished in (see cpod.sweep.storage for the chunks themselves)."""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import pyarrow.parquet as pq

from cpod.sim.options import StrideOptions
from cpod.sweep.checksum import AppendedCrc, crc32_combine, crc32_text
from cpod.sweep.storage import CSV, PARQUET, ChunkStore, temporary_path
from cpod.sweep.table import (
    ENCODED_SCHEMA,
    N_ROW,
    STRING_COLUMNS,
    csv_header,
    row_labels,
    strides_csv,
    strides_table,
)


class CsvPiece(NamedTuple):
    """strides.csv lines a worker left in a file, and their CRC-32."""

    path: Path
    crc32: int


class CsvText(NamedTuple):
    """strides.csv lines a worker thread made, and their CRC-32 (computed in that
    thread, while the text is in its cache)."""

    data: bytes | memoryview
    crc32: int


# A chunk's strides.csv lines as they reach the parent (None: it encodes them itself)
CsvLines = bytes | CsvPiece | CsvText | None

BLOCK_ROWS = 16_384  # rows per Parquet row group
# Raise when the tables' bytes change outside compiled code (the schema, Parquet's
# settings, the row groups): finished results of another version are computed again.
TABLES_VERSION = 2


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
        self._parquet_tmp = temporary_path(out_dir, PARQUET)
        self._csv_tmp = temporary_path(out_dir, CSV)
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
        try:
            self._parquet_crc = AppendedCrc(self._parquet_tmp)
            # unbuffered: what is written goes straight to the file, and so can a copy
            # from a file (_append_csv_file) in between
            self._csv = open(self._csv_tmp, "wb", buffering=0)  # noqa: SIM115 (finish/abort)
        except BaseException:  # (abort() is not called on a writer that never was)
            self._parquet.close()
            if hasattr(self, "_parquet_crc"):
                self._parquet_crc.close()
            self._parquet_tmp.unlink(missing_ok=True)
            raise
        self._csv_crc = 0
        self._write_csv(csv_header())

    def _write_csv(self, data) -> None:
        self._csv_crc = zlib.crc32(data, self._csv_crc)
        _write_all(self._csv, data)

    def _append_csv_file(self, piece: CsvPiece) -> None:
        """Append the CSV lines a worker wrote to a file, copied by the kernel
        (copy_file_range) where it can, and remove the file.  Its text is not read
        here: its CRC-32 is the worker's."""
        with open(piece.path, "rb") as source:
            size = os.fstat(source.fileno()).st_size
            copied = _copy_file_range(source.fileno(), self._csv.fileno(), size)
            while copied < size:  # no (more) kernel copy here: write the rest
                block = os.pread(source.fileno(), min(size - copied, 1 << 22), copied)
                if not block:
                    raise OSError(f"{piece.path}: shorter than it was ({copied} of {size} bytes)")
                _write_all(self._csv, block)
                copied += len(block)
        self._csv_crc = crc32_combine(self._csv_crc, piece.crc32, size)
        piece.path.unlink()

    def feed(self, rows: np.ndarray, csv: CsvLines = None) -> None:
        """Append rows; ``csv``: their strides.csv lines, if a worker made them, as
        bytes, as text with its CRC-32, or in a file (which is then removed)."""
        if not len(rows):
            return
        if csv is None:
            self._write_csv(strides_csv(rows, self.options))
        elif isinstance(csv, CsvPiece):
            self._append_csv_file(csv)
        elif isinstance(csv, CsvText):
            _write_all(self._csv, csv.data)
            self._csv_crc = crc32_combine(self._csv_crc, csv.crc32, len(csv.data))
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
        self._parquet_crc.catch_up()  # (read as it grows, while the workers compute)

    def finish(self) -> tuple[dict[str, int], dict[str, dict]]:
        """Write what is left and put both files in place; returns the counts per
        status and, per file, its CRC-32 and size ("crc32": 8 hex digits, "bytes").

        The files are not flushed to disk here: that would make the disk write them
        while the workers compute (on this machine it cost about as much as all the
        rest of the output).  The system writes them back; the manifest records
        their sizes and CRC-32s, so that a file a power cut damaged is not taken
        for a finished sweep (see runner._check_existing)."""
        if self._held:
            self._write_row_group()
        if not self.counts:  # no rows at all: still a valid, empty table
            self._parquet.write_table(ENCODED_SCHEMA.empty_table())
        self._close()
        crcs = {PARQUET: self._parquet_crc.catch_up(), CSV: self._csv_crc}
        self._parquet_crc.close()
        outputs = {}
        for name, tmp in ((PARQUET, self._parquet_tmp), (CSV, self._csv_tmp)):
            outputs[name] = {"crc32": crc32_text(crcs[name]), "bytes": tmp.stat().st_size}
            os.replace(tmp, self.out_dir / name)
        return {k: self.counts[k] for k in sorted(self.counts)}, outputs

    def _close(self) -> None:
        self._parquet.close()
        self._csv.close()

    def abort(self) -> None:
        try:
            self._close()
        finally:
            self._parquet_crc.close()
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
        self._waiting: dict[int, tuple[np.ndarray, CsvLines]] = {}
        self._store = store
        self._on_disk = {start: stop for start, stop, _ in store.ranges()}
        self._out_dir, self._options = out_dir, options
        self.writer: TableWriter | None = None

    def open(self) -> None:
        if self.writer is None:
            self.writer = TableWriter(self._out_dir, self._options)
            self._advance()

    def add(self, start: int, rows: np.ndarray, csv: CsvLines = None) -> None:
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
