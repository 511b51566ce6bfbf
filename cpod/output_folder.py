"""An output folder and cpod's files in it: atomic writes, checksums, records, the lock,
and which command a folder belongs to.

cpod writes or deletes only what a valid manifest.json, chunks/plan.json or report.json
names, and its own temporary and lock files: anything else makes a sweep refuse.

A folder is one command's output: ``cpod sweep``'s (its manifest or its chunks' plan),
or that of the command its report.json names (``cpod report`` or ``cpod gaits``).  A
command writes only into a folder that is its own or no command's (folder_owners,
check_owner), but for the one rule of the design: a sweep's folder holds the reports
made from its results too (``cpod report`` writes there by default; ``cpod sweep
--force`` removes them with the results they describe).  So ``cpod gaits`` never
writes into a sweep's or a report's folder, nor ``cpod report`` into another sweep's,
nor ``cpod sweep`` into a folder of reports or gaits."""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import uuid
import zlib
from collections.abc import Callable
from contextlib import suppress
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

PARQUET = "strides.parquet"
CSV = "strides.csv"
TABLES = (PARQUET, CSV)
MANIFEST = "manifest.json"
CHUNKS = "chunks"
PLAN = "plan.json"
REPORT_RECORD = "report.json"
LOCK = ".cpod.lock"
SWEEP, REPORT, GAITS = "cpod sweep", "cpod report", "cpod gaits"  # (the commands that write)
_TEMPORARY = re.compile(r"^\..+\.\d+\.[0-9a-f]{32}\.tmp$")
_CRC_TEXT = re.compile(r"^[0-9a-f]{8}$")
CHUNK_NAME = re.compile(r"^rows-(\d{12})-(\d{12})-([0-9a-f]{8})\.arrow$")
_PLAN_KEYS = {"config_hash": str, "kernel": str, "tables": str, "n_strides": int}
_MANIFEST_KEYS = {"config_hash": str, "config": dict, "kernel_fingerprint": str}
_MANIFEST_KEYS |= {"n_strides": int, "status_counts": dict, "outputs": dict}
_RECORD_KEYS = {"bytes": int, "crc32": str}  # (file_record)
# What `cpod report` writes (with --by PARAM, the -by-PARAM variants)
REPORT_FILE = re.compile(
    r"^((table2|status_counts|ledger)(-by-[A-Za-z0-9_]+)?\.csv|table2(-by-[A-Za-z0-9_]+)?\.md"
    r"|fig3(-by-[A-Za-z0-9_]+)?\.png|fig2\.png|survival\.png)$"
)
GAITS_FILE = re.compile(r"^gaits\.(csv|png)$")
# The files each command that keeps a report.json writes, by name
RECORDED_FILES = {REPORT: REPORT_FILE, GAITS: GAITS_FILE}


class FolderRefused(Exception):
    """The folder holds what cpod cannot account for, or is in use (one line)."""


def temporary_path(folder: Path, stem: str) -> Path:
    """A fresh hidden name ``.<stem>.<pid>.<random>.tmp`` in ``folder``."""
    return folder / f".{stem}.{os.getpid()}.{uuid.uuid4().hex}.tmp"


def is_temporary(name: str) -> bool:
    """Whether ``name`` is one of temporary_path's names (a killed run's leftover)."""
    return bool(_TEMPORARY.match(name))


def write_atomic(path: Path, write: Callable[[BinaryIO], object], durable: bool = False) -> None:
    """``write(file)`` to a temporary file, renamed to ``path``: a reader sees the old
    file or the whole new one.  ``durable``: flushed to disk first (a power cut)."""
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
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def json_ready(value: Any) -> Any:
    """``value`` with every infinite float written as the text "inf" or "-inf" (a
    friction coefficient with no limit), which cpod's number checks read back."""
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value


def write_json(path: Path, data: dict, durable: bool = False) -> None:
    """Strict JSON (no NaN or Infinity tokens; infinities as text, json_ready),
    written atomically."""
    text = json.dumps(json_ready(data), indent=2, sort_keys=True, allow_nan=False) + "\n"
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


def discard(paths: list[Path]) -> None:
    """Remove those of ``paths`` that are plain files (a folder or link is not touched)."""
    for path in paths:
        if is_plain_file(path):
            path.unlink(missing_ok=True)


def read_manifest(folder: Path) -> dict | None:
    """``folder``'s manifest.json if it is a whole cpod manifest, else None."""
    manifest = _typed(read_json(folder / MANIFEST), _MANIFEST_KEYS)
    if manifest is None:
        return None
    counts = manifest["status_counts"]
    records = [_typed(manifest["outputs"].get(name), _RECORD_KEYS) for name in TABLES]
    ok = (
        manifest["n_strides"] >= 0
        and all(isinstance(k, str) and type(v) is int and v >= 0 for k, v in counts.items())
        and sum(counts.values()) == manifest["n_strides"]
        and all(record is not None and _CRC_TEXT.match(record["crc32"]) for record in records)
    )
    return manifest if ok else None


def _typed(value: Any, keys: dict[str, type]) -> dict | None:
    """``value`` if it is a dict with these keys, of these types (JSON's: no bool for int)."""
    ok = isinstance(value, dict) and all(type(value.get(k)) is t for k, t in keys.items())
    return value if ok else None


class ReportRecord(NamedTuple):
    """A valid report.json: the command that wrote it, the files it names, and whether
    it is a report of the results in its own folder (``"of": "."``)."""

    made_by: str
    files: list[str]
    of_itself: bool


def read_record(folder: Path) -> ReportRecord | None:
    """``folder``'s report.json, if that is a valid record: made by ``cpod report`` or
    ``cpod gaits``, naming only files of that command's.  (A record of earlier
    versions, made_by ``cpod report`` for gaits.csv and gaits.png, is read as ``cpod
    gaits``'s.)"""
    record = read_json(folder / REPORT_RECORD)
    files = record.get("files") if isinstance(record, dict) else None
    if not isinstance(files, list) or not all(isinstance(name, str) for name in files):
        return None
    made_by = record.get("made_by")
    if made_by == REPORT and files and all(GAITS_FILE.match(name) for name in files):
        made_by = GAITS
    pattern = RECORDED_FILES.get(made_by)
    ok = pattern is not None and all(pattern.match(name) for name in files)
    of_itself = made_by == REPORT and record.get("of") == "."
    return ReportRecord(made_by, files, of_itself) if ok else None


def read_report_record(folder: Path) -> list[str] | None:
    """The files ``cpod report`` wrote into ``folder`` per a valid report.json, or None."""
    record = read_record(folder)
    return record[1] if record is not None and record[0] == REPORT else None


def write_record(folder: Path, command: str, names: list[str], of_itself: bool = False) -> None:
    """Record in report.json (adding to what ``command`` recorded there) the files
    ``command`` (cpod report or cpod gaits) wrote into ``folder``; ``of_itself``: a
    report of the results in ``folder`` (``"of": "."``), if all it recorded are."""
    record = read_record(folder)
    earlier = record is not None and record[0] == command
    known = set(record[1] if earlier else ()) | set(names)
    content: dict[str, Any] = {"made_by": command, "files": sorted(known)}
    if of_itself and (not earlier or record.of_itself):  # type: ignore[union-attr]
        content["of"] = "."
    write_json(folder / REPORT_RECORD, content)


def write_report_record(folder: Path, names: list[str], of_itself: bool = False) -> None:
    """Record (adding to what is recorded) the files a report wrote into ``folder``."""
    write_record(folder, REPORT, names, of_itself)


def report_of_itself(folder: Path) -> bool:
    """Whether ``folder``'s report.json is a valid record of ``cpod report`` made from
    the results in ``folder`` itself (a sweep's folder, whose manifest and tables are
    not committed with the report, say)."""
    record = read_record(folder)
    return record is not None and record.of_itself


def folder_owners(folder: Path) -> set[str]:
    """The commands whose output ``folder`` holds: ``cpod sweep`` for its results (a
    valid manifest.json or chunks/plan.json), and the command report.json names."""
    chunks = folder / CHUNKS
    swept = read_manifest(folder) is not None or (
        not chunks.is_symlink() and read_plan(chunks) is not None
    )
    record = read_record(folder)
    return ({SWEEP} if swept else set()) | ({record[0]} if record is not None else set())


def check_owner(folder: Path, command: str, results: Path | None = None) -> None:
    """Refuse (FolderRefused) a folder that holds the output of a command other than
    ``command``; but a sweep's folder holds the reports of its own results: ``cpod
    sweep`` writes there beside them, and ``cpod report`` if ``results`` (the folder
    it reports on) is that folder."""
    owners = folder_owners(folder)
    allowed = {command}
    own_results = command == REPORT and results is not None and same_folder(folder, results)
    if SWEEP in owners and (command == SWEEP or own_results):
        allowed |= {SWEEP, REPORT}
    if command == SWEEP and REPORT in owners and report_of_itself(folder):
        allowed |= {REPORT}  # (the report of results swept here before)
    if others := [owner for owner in (SWEEP, REPORT, GAITS) if owner in owners - allowed]:
        raise FolderRefused(
            f"{folder}: holds the output of {others[0]}, which {command} does not "
            "write into; choose another --out"
        )


def same_folder(a: Path, b: Path) -> bool:
    """Whether two paths name one folder (links resolved)."""
    return os.path.realpath(a) == os.path.realpath(b)


def check_recorded(
    folder: Path, command: str, names: list[str], results: Path | None = None
) -> list[str]:
    """The files ``command`` recorded in ``folder``'s report.json; refuses
    (FolderRefused) if the folder is another command's (check_owner), or if writing
    ``names`` there would replace a file that ``command`` did not record or that is
    not a plain file."""
    check_owner(folder, command, results)
    record_path = folder / REPORT_RECORD
    record = read_record(folder)
    if record is None and (record_path.exists() or record_path.is_symlink()):
        raise FolderRefused(f"{record_path}: not a cpod report record; move it away or use --out")
    recorded = record[1] if record is not None else []
    for name in names:
        path = folder / name
        if not (path.exists() or path.is_symlink()):
            continue
        if name not in recorded:
            raise FolderRefused(
                f"{path}: not written by {command} (not in {REPORT_RECORD}); "
                "move it away or use --out"
            )
        if not is_plain_file(path):  # (cpod writes no folders or links)
            raise FolderRefused(f"{path}: not a plain file, where {command} writes one")
    return recorded


def make_folder(folder: Path, what: str) -> None:
    """Make ``folder`` (and its parents) if missing; FolderRefused, one line (``cannot
    write <what> there``), if it is not a folder or cannot be made."""
    if folder.exists() and not folder.is_dir():
        raise FolderRefused(f"{folder}: cannot write {what} there: not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        why = error.strerror or error
        raise FolderRefused(f"{folder}: cannot write {what} there: {why}") from None


class FolderLock:
    """An exclusive flock on ``folder/.cpod.lock``, dropped however the process ends;
    the lock file names the ``command`` holding it, for the line of one refused."""

    def __init__(self, folder: Path, command: str = SWEEP) -> None:
        self.path = folder / LOCK
        self.command = command
        self._fd: int | None = None

    def acquire(self, required: bool = True) -> None:
        """Take the lock, or refuse: held elsewhere, or cannot be made and ``required``."""
        try:  # (O_NOFOLLOW: a link of that name is not followed out of the folder)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as error:
            if not required:
                return
            why = error.strerror or error
            raise FolderRefused(f"{self.path}: cannot be {self.command}'s lock: {why}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _lock_holder(fd)
            os.close(fd)
            raise FolderRefused(
                f"{self.path.parent}: another {holder} is writing there; wait for it to end"
            ) from None
        with suppress(OSError):  # (who holds it: a line for the next one, no more)
            os.ftruncate(fd, 0)
            os.pwrite(fd, self.command.encode(), 0)
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # (the file stays: removing it would race the next lock)
            self._fd = None


def _lock_holder(fd: int) -> str:
    """The command a lock file names (FolderLock), or ``cpod command``."""
    try:
        named = os.pread(fd, 32, 0).decode()
    except (OSError, UnicodeDecodeError):
        named = ""
    return named if named in (SWEEP, REPORT, GAITS) else "cpod command"


def read_plan(chunks: Path) -> dict | None:
    """``chunks/plan.json`` if it is a sweep's plan (its keys of the right types)."""
    return _typed(read_json(chunks / PLAN), _PLAN_KEYS)


def foreign_chunk_files(folder: Path) -> list[Path]:
    """What a chunks folder (or one set aside) holds that is not cpod's."""
    if not folder.is_dir():
        return []

    def ours(name: str) -> bool:
        return name == PLAN or bool(CHUNK_NAME.match(name)) or is_temporary(name)

    return sorted(p for p in folder.iterdir() if not (is_plain_file(p) and ours(p.name)))


def remove_chunk_folder(folder: Path) -> None:
    """Remove a chunks folder cpod set aside, if it holds only cpod's files."""
    if not foreign_chunk_files(folder):
        discard(list(folder.iterdir()))
        folder.rmdir()


def foreign_files(out_dir: Path) -> list[Path]:
    """What ``out_dir`` holds that cpod cannot account for: no valid record names it."""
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
    set_aside = is_temporary(path.name) and path.name.startswith(f".{CHUNKS}.")
    return set_aside and path.is_dir() and not path.is_symlink()


def inside_chunks(folder: Path) -> bool:
    """Whether ``folder`` is, or is inside, a sweep's chunks folder."""
    return any(p.name == CHUNKS and (p / PLAN).is_file() for p in [folder, *folder.parents])


def check_folder(out_dir: Path) -> None:
    """Refuse (FolderRefused) a sweep's folder that holds what cpod cannot account
    for, or another command's output (check_owner)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise FolderRefused(f"{out_dir}: cannot write results there: not a folder")
    if inside_chunks(out_dir):  # (a sweep removes its chunks folder whole)
        raise FolderRefused(f"{out_dir}: is inside the chunks folder of a sweep")
    if out_dir.is_dir():
        check_owner(out_dir, SWEEP)
    if foreign := foreign_files(out_dir):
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
