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
dropped before anything loads them: an edited or upgraded core can never run with
machine code built from an older one.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
from numba import njit

_PACKAGE = Path(__file__).resolve().parents[1]
_COMPILED_PACKAGES = ("model", "sim")
_COMPILED_MODULES = ("sweep/shortest_float.py", "sweep/csv_rows.py")  # strides.csv text
_STAMP = _PACKAGE / "__pycache__" / "numba-sources.sha256"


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


def drop_stale_caches() -> bool:
    """Delete cpod's numba cache files if they were built from other sources.
    Returns whether anything was dropped.  A read-only install is left alone."""
    fingerprint = compiled_sources_fingerprint()
    try:
        if _STAMP.read_text() == fingerprint:
            return False
    except OSError:
        pass
    try:
        for folder in {path.parent for path in _compiled_sources()}:
            for cached in (folder / "__pycache__").glob("*.nb[ic]"):
                cached.unlink(missing_ok=True)
        _STAMP.parent.mkdir(exist_ok=True)
        _STAMP.write_text(fingerprint)
    except OSError:
        return False
    return True


drop_stale_caches()

compiled = njit(cache=True, nogil=True, error_model="numpy")
