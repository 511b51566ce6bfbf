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


def cache_folders() -> list[Path]:
    """Every folder where numba may keep caches of cpod's compiled functions: each
    source folder's __pycache__, its folder under NUMBA_CACHE_DIR (if set), and in
    the user-wide cache, numba's choice for a read-only install.  (numba names the
    latter two after the source folder's path, so they hold cpod's caches only.)"""
    from numba.core.caching import _CacheLocator

    roots = [Path(numba.config.CACHE_DIR)] if numba.config.CACHE_DIR else []
    roots.append(_user_wide_cache_root())
    folders = []
    for source in sorted({path.parent for path in _compiled_sources()}):
        folders.append(source / "__pycache__")
        sub = _CacheLocator.get_suitable_cache_subpath(str(source / "module.py"))
        folders.extend(root / sub for root in roots)
    return folders


def drop_stale_caches() -> bool:
    """Delete cpod's numba cache files, wherever numba keeps them, if they were built
    from other sources: each cache folder keeps the fingerprint of the sources its
    files came from.  Returns whether a folder was cleaned.  A folder that cannot be
    written is left alone (numba cannot cache there either)."""
    fingerprint = compiled_sources_fingerprint()
    dropped = False
    for folder in cache_folders():
        stamp = folder / _STAMP_NAME
        try:
            if stamp.read_text() == fingerprint:
                continue
        except OSError:
            pass
        if not folder.is_dir() and folder.name != "__pycache__":
            continue  # numba has not cached there: nothing to drop
        try:
            for cached in folder.glob("*.nb[ic]"):
                cached.unlink(missing_ok=True)
            folder.mkdir(exist_ok=True)
            stamp.write_text(fingerprint)
        except OSError:
            continue
        dropped = True
    return dropped


drop_stale_caches()

compiled = njit(cache=True, nogil=True, error_model="numpy")
