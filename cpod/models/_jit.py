"""The one compilation policy for cpod's numeric core.

Every compiled function is cached on disk (``cache=True``) so that a second process
loads machine code instead of compiling, and is compiled lazily at its first call so
that ``import cpod`` stays quick.  fastmath stays off: the physics must be
bit-reproducible and IEEE-exact, not merely close.  ``error_model="numpy"``: a
division by zero gives inf or NaN, as IEEE arithmetic does, instead of raising
ZeroDivisionError from inside compiled code; the integrator turns non-finite values
into status ``error``, so that no input can make the kernel raise.

numba checks a cached function against its own source file only, not against the
files of the functions it calls and inlines (cpod.sim.kernel calls into a dozen
modules).  So before anything is compiled, numba's cache folder
(``numba.config.CACHE_DIR``) is set to one named after the fingerprint of all the
compiled sources: changed sources get a new, empty folder, and machine code built
from other sources is never found, let alone run.  The folder is
``<root>/<fingerprint[:16]>``, the root being NUMBA_CACHE_DIR if the user set it,
else ``cpod`` in the user's cache folder (XDG_CACHE_HOME or ~/.cache), else a private
folder in the temporary directory.  The setting is the process's: other numba code
run beside cpod caches there too.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numba
from numba import njit

_PACKAGE = Path(__file__).resolve().parents[1]
_COMPILED_PACKAGES = ("models", "sim")


def compiled_sources_fingerprint() -> str:
    """SHA-256 of every source file that holds compiled code, and numba's version."""
    digest = hashlib.sha256(numba.__version__.encode())
    for folder in _COMPILED_PACKAGES:
        for path in sorted((_PACKAGE / folder).glob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_roots(environ: Mapping[str, str] = os.environ) -> list[Path]:
    """Where cpod's numba caches go, if it can be written: NUMBA_CACHE_DIR if set,
    else ``cpod`` in the user's cache folder (XDG_CACHE_HOME or ~/.cache)."""
    if environ.get("NUMBA_CACHE_DIR"):
        return [Path(environ["NUMBA_CACHE_DIR"])]
    xdg = environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):  # the XDG spec: a relative value is to be ignored
        return [Path(xdg) / "cpod"]
    try:
        return [Path.home() / ".cache" / "cpod"]
    except RuntimeError:  # no home folder
        return []


def cache_dir(fingerprint: str, environ: Mapping[str, str] = os.environ) -> Path:
    """The folder for numba's caches of the sources with this fingerprint,
    ``<root>/<fingerprint[:16]>``: under cache_roots, or if that cannot be written
    under this user's private folder in the temporary directory, else a fresh
    temporary folder (nothing reused, nothing stale)."""
    name = fingerprint[:16]
    roots = cache_roots(environ)
    shared = Path(tempfile.gettempdir()) / f"cpod-{os.getuid()}"
    for root in [*roots, shared]:
        if (root != shared or _private_folder(root)) and _writable(root / name):
            return root / name
    try:
        return Path(tempfile.mkdtemp(prefix=f"cpod-numba-{name}-"))
    except OSError:  # nowhere to write: numba will not cache either
        return (roots or [shared])[0] / name


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists or could be made, and a file can be written in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def _private_folder(folder: Path) -> bool:
    """Whether ``folder`` (in the shared temporary directory) is, or is now made, a
    folder of this user's that no one else can write: else another user could plant
    machine code there for cpod to load."""
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        info = folder.lstat()
    except OSError:
        return False
    return (
        stat.S_ISDIR(info.st_mode)
        and info.st_uid == os.getuid()
        and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    )


# Set before any cpod function is decorated: numba picks a function's cache folder then.
CACHE_DIR = cache_dir(compiled_sources_fingerprint())
numba.config.CACHE_DIR = str(CACHE_DIR)

_POLICY = {"cache": True, "nogil": True, "error_model": "numpy"}


def compiled(function=None, *, inline: bool = False):
    """``function`` compiled by cpod's policy (this module's docstring).

    The kernel takes a model's compiled functions as arguments (cpod.models.protocol);
    numba keys such a call's cache entry on each function's uuid, random per process
    unless set, so it is set here from the function's name and the sources' fingerprint:
    then a new process finds the kernel it compiled before.

    ``@compiled(inline=True)`` inlines the function into its callers in numba's IR, for
    the small functions the integrator calls at every stage of every step: LLVM does
    not inline a call through a function passed as an argument, and the calls cost
    the lossless stride about a sixth of its time.  The arithmetic is unchanged."""
    if function is None:
        return lambda function: compiled(function, inline=inline)
    dispatcher = njit(**_POLICY, inline="always" if inline else "never")(function)
    name = f"{function.__module__}.{function.__qualname__}"
    dispatcher._set_uuid(f"cpod-{CACHE_DIR.name}-{name}")
    return dispatcher


def entry_point(dispatcher, args: tuple):
    """The machine code ``dispatcher`` runs for ``args``, as a function of arguments
    of exactly their types (numba's compiled overload for them, compiled or loaded
    from the cache by this call of the dispatcher).

    A call through it skips numba's per-call resolution of the arguments' types,
    which for the kernel's model argument (a tuple of 18 functions) and records is
    done in Python: some 40 us, a third of a stride's cost, in a loop of single
    strides.  The caller must pass values of the same types every call.  Where
    numba's dispatcher keeps its overloads otherwise, the dispatcher itself."""
    dispatcher(*args)
    try:
        signature = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[signature].entry_point
    except (AttributeError, KeyError):
        return dispatcher
