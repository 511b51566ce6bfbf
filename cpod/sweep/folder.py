"""An output folder and the files cpod keeps in it: atomic writes, checksums, the
manifest and report records, ownership and the one-sweep-at-a-time lock.

cpod writes into or deletes from a folder only what it can account for: the files a
valid ``manifest.json`` (a finished sweep), ``chunks/plan.json`` (a sweep in
progress) or ``report.json`` (a report) names, and its own temporary and lock files.
Anything else in the folder makes a sweep refuse, with or without ``--force``.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import uuid
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

PARQUET = "strides.parquet"
CSV = "strides.csv"
TABLES = (PARQUET, CSV)
MANIFEST = "manifest.json"
CHUNKS = "chunks"
PLAN = "plan.json"
REPORT_RECORD = "report.json"
LOCK = ".cpod.lock"
_TEMPORARY = re.compile(r"^\..+\.\d+\.[0-9a-f]{32}\.tmp$")
_CRC_TEXT = re.compile(r"^[0-9a-f]{8}$")
CHUNK_NAME = re.compile(r"^rows-(\d{12})-(\d{12})-([0-9a-f]{8})\.arrow$")
_PLAN_KEYS = {"config_hash": str, "kernel": str, "tables": str, "n_strides": int}
# What `cpod report` writes (with --by PARAM, the -by-PARAM variants)
REPORT_FILE = re.compile(
    r"^((table2|status_counts)(-by-[A-Za-z0-9]+)?\.csv|table2(-by-[A-Za-z0-9]+)?\.md"
    r"|fig3(-by-[A-Za-z0-9]+)?\.png|fig2\.png)$"
)


class FolderRefused(Exception):
    """The folder holds what cpod cannot account for, or is in use (one line)."""


# --- writing and checking files -------------------------------------------------------


def temporary_path(folder: Path, stem: str) -> Path:
    """A fresh hidden name ``.<stem>.<pid>.<random>.tmp`` in ``folder``."""
    return folder / f".{stem}.{os.getpid()}.{uuid.uuid4().hex}.tmp"


def is_temporary(name: str) -> bool:
    """Whether ``name`` is one of temporary_path's names (a killed run's leftover)."""
    return bool(_TEMPORARY.match(name))


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, write: Callable[[BinaryIO], object], durable: bool = False) -> None:
    """``write(file)`` to a temporary file beside ``path``, then rename it to ``path``:
    a reader sees the old file or the whole new one, whenever the process is killed.
    ``durable``: flushed to disk first too, so that a power cut cannot lose it."""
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


def write_json(path: Path, data: dict, durable: bool = False) -> None:
    """Strict JSON (no NaN or Infinity tokens), written atomically."""
    text = json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n"
    write_atomic(path, lambda handle: handle.write(text.encode()), durable)


def read_json(path: Path) -> Any:
    """The JSON value in ``path``; None if it is missing, unreadable or not JSON."""
    try:
        return json.loads(path.read_bytes())
    except (OSError, ValueError):
        return None


def file_crc32(path: Path) -> str:
    """zlib's CRC-32 of a file, as eight hex digits (the manifest's form)."""
    crc = 0
    with open(path, "rb") as handle:
        while block := handle.read(1 << 22):
            crc = zlib.crc32(block, crc)
    return f"{crc:08x}"


def file_record(path: Path) -> dict:
    """What the manifest records of a finished file: its size and CRC-32."""
    return {"bytes": path.stat().st_size, "crc32": file_crc32(path)}


def matches_record(path: Path, record: Any) -> bool:
    """Whether ``path`` has the size and CRC-32 of ``record`` (file_record)."""
    try:
        return path.stat().st_size == record["bytes"] and file_crc32(path) == record["crc32"]
    except (OSError, KeyError, TypeError):
        return False


def is_plain_file(path: Path) -> bool:
    """A regular file, not a link: cpod makes no folders or links under its names."""
    return path.is_file() and not path.is_symlink()


def is_plain_folder(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink()


def discard(paths: list[Path]) -> None:
    """Remove those of these paths that are plain files (cpod's never are anything
    else: a folder or link of the same name is not touched)."""
    for path in paths:
        if is_plain_file(path):
            path.unlink(missing_ok=True)


# --- the records that say what is cpod's ----------------------------------------------


def _is_record(value: Any) -> bool:
    return (
        isinstance(value, dict)
        and isinstance(value.get("bytes"), int)
        and not isinstance(value.get("bytes"), bool)
        and isinstance(value.get("crc32"), str)
        and bool(_CRC_TEXT.match(value["crc32"]))
    )


def read_manifest(folder: Path) -> dict | None:
    """``folder``'s manifest.json if it is a whole cpod manifest (its own schema: the
    config, its hash, the row count, per-status counts summing to it, and a record of
    each table), else None."""
    manifest = read_json(folder / MANIFEST)
    if not isinstance(manifest, dict):
        return None
    n = manifest.get("n_strides")
    counts = manifest.get("status_counts")
    outputs = manifest.get("outputs")
    ok = (
        isinstance(manifest.get("config_hash"), str)
        and isinstance(manifest.get("config"), dict)
        and isinstance(manifest.get("kernel_fingerprint"), str)
        and isinstance(n, int)
        and not isinstance(n, bool)
        and n >= 0
        and isinstance(counts, dict)
        and all(isinstance(k, str) and type(v) is int and v >= 0 for k, v in counts.items())
        and sum(counts.values()) == n
        and isinstance(outputs, dict)
        and all(_is_record(outputs.get(name)) for name in TABLES)
    )
    return manifest if ok else None


def read_report_record(folder: Path) -> list[str] | None:
    """The names of the files ``cpod report`` wrote into ``folder`` (report.json),
    or None if there is no valid record: one cpod report made, naming only files of
    the names a report writes."""
    record = read_json(folder / REPORT_RECORD)
    if not isinstance(record, dict) or record.get("made_by") != "cpod report":
        return None
    files = record.get("files")
    if not isinstance(files, list) or not all(
        isinstance(name, str) and REPORT_FILE.match(name) for name in files
    ):
        return None
    return files


def write_report_record(folder: Path, names: list[str]) -> None:
    """Record (adding to what is recorded) the files a report wrote into ``folder``."""
    known = set(read_report_record(folder) or ()) | set(names)
    write_json(folder / REPORT_RECORD, {"made_by": "cpod report", "files": sorted(known)})


# --- the one-sweep-at-a-time lock ------------------------------------------------------


class FolderLock:
    """An exclusive lock on ``folder/.cpod.lock`` (flock): the system drops it when
    the process ends however it ends, so a killed sweep never leaves it stale."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / LOCK
        self._fd: int | None = None

    def acquire(self, required: bool = True) -> None:
        """Take the lock, or refuse (FolderRefused) if another process holds it; one
        that cannot be made is refused too where ``required`` (else not taken: a
        folder cpod may only read)."""
        try:  # (O_NOFOLLOW: a link of that name is not followed out of the folder)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as error:
            if not required:
                return
            raise FolderRefused(f"{self.path}: cannot be the sweep's lock: {error}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise FolderRefused(
                f"{self.path.parent}: another cpod sweep is writing there; wait for it to end"
            ) from None
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # (the file stays: removing it would race the next lock)
            self._fd = None


# --- what in a folder is cpod's ---------------------------------------------------------


def read_plan(chunks: Path) -> dict | None:
    """``chunks/plan.json`` if it is a sweep's plan (its keys of the right types)."""
    plan = read_json(chunks / PLAN)
    if not isinstance(plan, dict):
        return None
    for key, kind in _PLAN_KEYS.items():
        if not isinstance(plan.get(key), kind) or isinstance(plan.get(key), bool):
            return None
    return plan


def foreign_chunk_files(folder: Path) -> list[Path]:
    """What a chunks folder (or one set aside) holds that is not cpod's: anything but
    plain files named as the plan, a chunk or a temporary file."""
    if not folder.is_dir():
        return []
    return sorted(path for path in folder.iterdir() if not _in_chunk_folder(path))


def _in_chunk_folder(path: Path) -> bool:
    name = path.name
    ours = name == PLAN or CHUNK_NAME.match(name) or is_temporary(name)
    return is_plain_file(path) and bool(ours)


def remove_chunk_folder(folder: Path) -> None:
    """Remove a chunks folder cpod set aside, if it holds only cpod's files."""
    if not foreign_chunk_files(folder):
        discard(list(folder.iterdir()))
        folder.rmdir()


def foreign_files(out_dir: Path) -> list[Path]:
    """What the folder holds that cpod cannot account for: anything but plain files
    of the names a valid record gives, and chunk folders holding only cpod's files."""
    if not out_dir.is_dir():
        return []
    chunks = out_dir / CHUNKS
    manifest = read_manifest(out_dir)
    plan = None if chunks.is_symlink() else read_plan(chunks)
    reports = read_report_record(out_dir)
    known = {LOCK, *(reports or ())}
    known |= {MANIFEST} if manifest is not None else set()
    known |= {REPORT_RECORD} if reports is not None else set()
    known |= set(TABLES) if manifest is not None or plan is not None else set()
    foreign = []
    for path in sorted(out_dir.iterdir()):
        if (path == chunks and plan is not None) or _set_aside_chunks(path):
            foreign += foreign_chunk_files(path)
        elif not (is_plain_file(path) and (path.name in known or is_temporary(path.name))):
            foreign.append(path)
    return foreign


def _set_aside_chunks(path: Path) -> bool:
    """A chunks folder cpod renamed aside (ChunkStore.start and remove)."""
    name = path.name
    return is_temporary(name) and name.startswith(f".{CHUNKS}.") and is_plain_folder(path)


def inside_chunks(folder: Path) -> bool:
    """Whether ``folder`` is, or is inside, a sweep's chunks folder."""
    return any(p.name == CHUNKS and (p / PLAN).is_file() for p in [folder, *folder.parents])


def check_folder(out_dir: Path) -> None:
    """Refuse (FolderRefused) a folder holding what cpod cannot account for."""
    if out_dir.exists() and not out_dir.is_dir():
        raise FolderRefused(f"{out_dir}: cannot write results there: not a folder")
    if inside_chunks(out_dir):  # (a sweep removes its chunks folder whole)
        raise FolderRefused(f"{out_dir}: is inside the chunks folder of a sweep")
    foreign = foreign_files(out_dir)
    if foreign:
        shown = ", ".join(str(path) for path in foreign[:5])
        more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        raise FolderRefused(
            f"{out_dir}: holds files cpod did not write ({shown}{more}); "
            "move them away or choose another --out"
        )


def remove_leftovers(out_dir: Path) -> None:
    """A killed run's temporary files and set-aside chunk folders."""
    for path in out_dir.iterdir():
        if _set_aside_chunks(path):
            remove_chunk_folder(path)
        elif is_temporary(path.name):
            discard([path])
