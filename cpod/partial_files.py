"""The files being written when the command is stopped.

A stop outside a sweep's chunks (SIGINT, SIGTERM: cpod.command) ends the process at
once; a file being written then leaves its temporary file
(cpod.output_folder.write_atomic's ``.NAME.PID.RANDOM.tmp``) behind, the old file in
place.  Writes that may take a while (a figure, an animation, a report's files) are
made inside ``removed_if_stopped(path)``, and the stop removes their temporary files
first.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

_BEING_WRITTEN: list[Path] = []  # (a signal handler reads it: appended, removed, no more)
_RANDOM = re.compile(r"[0-9a-f]{32}\.tmp")  # (temporary_path's name ends so)


@contextmanager
def removed_if_stopped(path: Path) -> Iterator[None]:
    """While it lasts, a stop of the command removes this process's temporary files
    of ``path`` (remove_partial_files) before it ends the process."""
    path = Path(path)
    _BEING_WRITTEN.append(path)
    try:
        yield
    finally:
        _BEING_WRITTEN.remove(path)


def remove_partial_files() -> list[Path]:
    """Remove this process's temporary files of the paths being written (called by the
    command's stop, just before the process ends); returns those removed."""
    removed = []
    for path in list(_BEING_WRITTEN):
        prefix = f".{path.name}.{os.getpid()}."
        with suppress(OSError):  # (the folder gone, say: nothing there to remove)
            for temporary in path.parent.glob(f"{glob.escape(prefix)}*.tmp"):
                name = temporary.name[len(prefix) :]
                if _RANDOM.fullmatch(name) and not temporary.is_dir():
                    temporary.unlink(missing_ok=True)
                    removed.append(temporary)
    return removed
