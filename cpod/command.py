"""The ``cpod`` command's process: its signals, its last line, its warnings and the
environment variables it depends on.

Imported first by cpod.cli, before anything slow: from then on SIGINT or SIGTERM
stops the command with one line (inside a sweep's chunks, run_sweep notes them
instead and saves what is running).
"""

from __future__ import annotations

import atexit
import os
import re
import signal
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path

COMMANDS = ("stride", "run", "sweep", "report", "gaits")


def command_of(args: list[str]) -> str:
    """``cpod CMD`` for the command the arguments name (``cpod`` for none), for the
    lines printed."""
    name = next((a for a in args if not a.startswith("-")), None)
    return f"cpod {name}" if name in COMMANDS else "cpod"


def _stop_now(signum: int, frame: object) -> None:
    """SIGINT or SIGTERM outside a sweep's chunks (run_sweep notes them there, and
    saves what is running): nothing cpod writes is ever half-done in place (files are
    written to a temporary name and renamed), so the command stops at once, with its
    line.  Raising instead could land inside an import or a library's cleanup."""
    sweep = sys.modules.get("cpod.sweep.schedule")
    if sweep is not None and sweep.STOPPED_BY:  # (the sweep took the first: it says so)
        return
    if _in_stop(frame):  # (a second signal, run inside the first's handler: it ends)
        return
    _end("interrupted", signum)


def _in_stop(frame) -> bool:
    """Whether ``frame`` (the code a signal interrupted) runs inside this module's own
    stop: CPython runs a signal's handler at the next bytecode, also inside the handler
    of one that came before it (seen on a loaded machine: SIGINT, then SIGTERM 10 ms
    later, ended with SIGTERM's code), which then ends with its own code."""
    ending = (_stop_now.__code__, _end.__code__)
    while frame is not None:
        if frame.f_code in ending:
            return True
        frame = frame.f_back
    return False


def end_now(line: str, signum: int) -> None:
    """End the cpod command at once: ``line`` after its name, exit code 128 + ``signum``
    (a second signal while a sweep stops, say).  Does nothing outside its process."""
    if _COMMAND_PROCESS:
        _end(line.replace("\r", "\\r").replace("\n", "\\n"), signum)


def _end(line: str, signum: int) -> None:
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, signal.SIG_IGN)
    partial = sys.modules.get("cpod.partial_files")
    if partial is not None:  # (a file being written: its temporary file goes too)
        partial.remove_partial_files()
    with suppress(OSError):
        os.write(2, f"{command_of(sys.argv[1:])}: {line}\n".encode())
    os._exit(128 + signum)


_LATE: list[int] = []  # a signal after the command's work, before the process ends


def _note_late(signum: int, frame: object) -> None:
    _LATE.append(signum)


def work_done(ignore: bool = False) -> None:
    """The command has done its work: a signal from now on is noted (``ignore``: its
    line was said, ignored) and reported at the very end of the process (_at_exit),
    since the interpreter's exit puts the default action back for any handler but
    SIG_IGN, which would end the process without a word."""
    if _COMMAND_PROCESS:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN if ignore else _note_late)


def _at_exit() -> None:
    work_done(ignore=True)
    if _LATE:
        with suppress(OSError):
            os.write(2, f"{command_of(sys.argv[1:])}: interrupted\n".encode())
        os._exit(128 + _LATE[0])


MAX_QUOTED = 60  # characters of a quoted value echoed in a line, quotes included
MAX_WORD = 200  # of anything else without a space (a path is seldom longer)
_QUOTED = re.compile(r"""(?<![\w'"])('(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")(?!\w)""")
_WORD = re.compile(rf"\S{{{MAX_WORD + 1},}}")


def readable(line: str) -> str:
    """``line`` as one readable line: its line breaks escaped (a file name may hold
    them), each quoted value (as repr writes them) of more than MAX_QUOTED
    characters cut to its start, ``...`` and its closing quote, and each other run
    of more than MAX_WORD characters without a space cut in the middle.  The same
    cut for every command's line, whatever echoed the value (cpod's checks,
    numba's, typer's).

    Parameters
    ----------
    line : str
        A line to print.

    Returns
    -------
    str
        The line to print.
    """
    one_line = line.replace("\r", "\\r").replace("\n", "\\n")

    def quoted(found: re.Match) -> str:
        text = found[0]
        return text if len(text) <= MAX_QUOTED else text[: MAX_QUOTED - 4] + "..." + text[-1]

    def word(found: re.Match) -> str:
        text = found[0]
        return f"{text[: MAX_WORD * 2 // 3]}...{text[-(MAX_WORD // 3) :]}"

    return _WORD.sub(word, _QUOTED.sub(quoted, one_line))


def say(line: str) -> None:
    """The last line the command prints on stderr (made readable: ``readable``)."""
    work_done(ignore=True)
    with suppress(OSError, ValueError):  # (a closed or broken stream: the code still says it)
        sys.stdout.flush()
    with suppress(OSError, ValueError):
        print(readable(line), file=sys.stderr, flush=True)


def _worker_process() -> bool:
    """A process multiprocessing started (a dask or pool worker re-importing the
    console script): it has imported multiprocessing by now, the command has not."""
    return "multiprocessing" in sys.modules


# The cpod command itself (its console script, or python -m cpod): not a program that
# imports cpod.cli and keeps its own signal handling, nor a worker process it started.
_CPOD = os.path.basename((getattr(sys, "argv", None) or [""])[0]) == "cpod" or (
    getattr(getattr(sys.modules.get("__main__"), "__spec__", None), "name", "") == "cpod.__main__"
)
_COMMAND_PROCESS = _CPOD and not _worker_process()
if _CPOD and _worker_process():  # Ctrl-C reaches the whole group: the command handles it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
if _COMMAND_PROCESS:
    for _signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_signum, _stop_now)
    atexit.register(_at_exit)  # (first registered: it runs last)
    if not sys.warnoptions:  # (the user's -W or PYTHONWARNINGS win)
        warnings.simplefilter("ignore")
        os.environ["PYTHONWARNINGS"] = "ignore"  # and in worker processes
    # cpod draws into files with Agg whatever the backend: an interactive one the user
    # set is not cpod's, and a misspelt one would stop matplotlib's import.
    os.environ["MPLBACKEND"] = "agg"


_WHOLE_NUMBER = re.compile(r"^\s*\+?[0-9]{1,18}\s*$")
_NUMBA_UNREAD = re.compile(
    r"^Environment variable '(NUMBA_\w+)' is defined but its associated value '(.*?)' "
    r"could not be parsed",
    re.DOTALL,
)


def environment_problem(environ: Mapping[str, str]) -> str | None:
    """What is wrong with the environment variables cpod reads before numba starts,
    as ``environment variable NAME: problem``, or None.  An empty value is unset.

    NUMBA_NUM_THREADS must be a whole number >= 1 (numba's import fails on 0 or
    less); NUMBA_CACHE_DIR, if set, must be a folder cpod can make and write in (it
    would otherwise cache elsewhere without a word: cpod.model._jit).

    Parameters
    ----------
    environ : Mapping[str, str]
        The environment, e.g. ``os.environ``.

    Returns
    -------
    str or None
        The first problem, one line, or None if there is none.
    """
    threads = environ.get("NUMBA_NUM_THREADS", "")
    if threads and not (_WHOLE_NUMBER.match(threads) and int(threads) >= 1):
        return (
            f"environment variable NUMBA_NUM_THREADS: must be a whole number >= 1, got {threads!r}"
        )
    cache = environ.get("NUMBA_CACHE_DIR", "")
    if cache:
        try:
            if os.path.exists(cache) and not os.path.isdir(cache):
                raise NotADirectoryError(0, "not a folder")
            Path(cache).mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=cache):
                pass
        except (OSError, ValueError) as error:
            why = getattr(error, "strerror", None) or error
            return (
                "environment variable NUMBA_CACHE_DIR: must be a folder cpod can write "
                f"numba's cache in, got {cache!r}: {why}"
            )
    return None


def numba_environment_problem() -> str | None:
    """Imports numba (if no one has yet), and says which NUMBA_* environment variable
    its configuration could not read (numba would warn and use its default), as
    ``environment variable NAME: problem``; None if none (an empty value is unset),
    or if numba was imported before (its environment read then)."""
    if "numba" in sys.modules:
        return None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        import numba  # noqa: F401
    for warning in caught:
        unread = _NUMBA_UNREAD.match(str(warning.message))
        if unread and unread[2]:  # (an empty value is unset: numba's default)
            name, value = unread.groups()
            return f"environment variable {name}: not a value numba can read, got {value!r}"
    return None


@contextmanager
def quiet_libraries() -> Iterator[None]:
    """While main() runs: no library warnings, nor log records no handler takes
    (matplotlib's), on stderr."""
    import logging

    root, handler = logging.getLogger(), logging.NullHandler()
    root.addHandler(handler)
    try:
        with warnings.catch_warnings():
            if not _COMMAND_PROCESS:
                warnings.simplefilter("ignore")
            yield
    finally:
        root.removeHandler(handler)
