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
modules).  So on import the compiled sources are fingerprinted, and when the
fingerprint differs from the one the caches were built from, cpod's cache files are
dropped before anything loads them, wherever numba keeps them (beside the sources,
under NUMBA_CACHE_DIR, or in the user-wide cache of a read-only install): an edited
or upgraded core can never run with machine code built from an older one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
from numba import njit

_PACKAGE = Path(__file__).resolve().parents[1]
_COMPILED_PACKAGES = ("model", "sim")
_COMPILED_MODULES = ("sweep/shortest_float.py", "sweep/csv_rows.py")  # strides.csv text
_STAMP_NAME = "cpod-sources.sha256"  # in each cache folder


def compiled_sources_fingerprint(writer: bool = True) -> str:
    """SHA-256 of every source file that holds compiled code (without ``writer``:
    only the physics, not the strides.csv writer), and numba's version."""
    digest = hashlib.sha256(numba.__version__.encode())
    for path in _compiled_sources(writer):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _compiled_sources(writer: bool = True) -> list[Path]:
    found = [p for folder in _COMPILED_PACKAGES for p in sorted((_PACKAGE / folder).glob("*.py"))]
    modules = [_PACKAGE / module for module in _COMPILED_MODULES] if writer else []
    return found + [path for path in modules if path.exists()]


def _user_wide_cache_root() -> Path:
    """Where numba caches when the install is read-only (its UserWideCacheLocator)."""
    from numba.misc.appdirs import AppDirs

    return Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def cache_folders() -> list[list[Path]]:
    """For each compiled source folder, the folders where numba may cache its
    functions, in the order numba tries them: under NUMBA_CACHE_DIR (if set), its
    __pycache__, and the user-wide cache (numba's choice for a read-only install).
    numba names the first and the last after the source folder's path, so they hold
    cpod's caches only."""
    from numba.core.caching import _CacheLocator

    folders = []
    for source in sorted({path.parent for path in _compiled_sources()}):
        sub = _CacheLocator.get_suitable_cache_subpath(str(source / "module.py"))
        places = [Path(numba.config.CACHE_DIR) / sub] if numba.config.CACHE_DIR else []
        places += [source / "__pycache__", _user_wide_cache_root() / sub]
        folders.append(places)
    return folders


def drop_stale_caches() -> bool:
    """Delete cpod's numba cache files, wherever numba keeps them, if they were built
    from other sources: each cache folder keeps the fingerprint of the sources its
    files came from.  Returns whether any cache file was deleted.

    The folder numba will use (the first it can write to) is made ready with the
    current fingerprint, so that the caches numba then writes there count as fresh;
    the others are only cleaned where they exist.  A folder that cannot be written is
    left alone: numba cannot cache there either."""
    fingerprint = compiled_sources_fingerprint()
    dropped = False
    for places in cache_folders():
        numba_uses_one = False  # a folder before this one is writable: numba takes it
        for folder in places:
            stamp = folder / _STAMP_NAME
            try:
                fresh = stamp.read_text() == fingerprint
            except OSError:
                fresh = False
            if fresh or (numba_uses_one and not folder.is_dir()):
                numba_uses_one = numba_uses_one or fresh
                continue
            try:
                stale = list(folder.glob("*.nb[ic]"))
                for cached in stale:
                    cached.unlink(missing_ok=True)
                folder.mkdir(parents=True, exist_ok=True)
                stamp.write_text(fingerprint)
            except OSError:
                continue
            dropped = dropped or bool(stale)
            numba_uses_one = True
    return dropped


drop_stale_caches()

compiled = njit(cache=True, nogil=True, error_model="numpy")
