"""manifest.json: what was run, by what, where and when, and what came out."""

from __future__ import annotations

import datetime as dt
import hashlib
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from cpod import __version__
from cpod.sweep.config import SweepConfig
from cpod.sweep.storage import CSV, PARQUET

PACKAGES = (
    "numpy",
    "numba",
    "llvmlite",
    "scipy",
    "pandas",
    "pyarrow",
    "dask",
    "distributed",
    "matplotlib",
    "tqdm",
    "pyyaml",
    "typer",
)


def kernel_fingerprint() -> str:
    """Fingerprint of the compiled core's sources (results depend on it)."""
    from cpod.model._jit import compiled_sources_fingerprint

    return compiled_sources_fingerprint()


def git_commit() -> dict | None:
    """The commit of the cpod source tree, if it is a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "cpod_sources_modified": bool(dirty.strip())}


def _versions() -> dict[str, str]:
    found = {}
    for name in PACKAGES:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            continue
    return found


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def build_manifest(
    config: SweepConfig,
    plan: dict,
    counts: dict[str, int],
    out_dir: Path,
    *,
    executor: str,
    chunk_size: int,
    wall_time: float,
) -> dict:
    return {
        "name": config.name,
        "source": config.source,
        "config": config.resolved,
        "config_hash": config.hash,
        "n_strides": plan["n_strides"],
        "status_counts": counts,
        "outputs": {name: {"sha256": _sha256(out_dir / name)} for name in (PARQUET, CSV)},
        "cpod_version": __version__,
        "kernel_fingerprint": plan["kernel"],
        "git": git_commit(),
        "python": sys.version.split()[0],
        "packages": _versions(),
        "host": platform.node(),
        "platform": platform.platform(),
        "executor": executor,
        "chunk_size": chunk_size,
        "started": plan.get("started"),
        "finished": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "wall_time_last_run_s": round(wall_time, 3),
    }
