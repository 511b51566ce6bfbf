"""manifest.json: what was run, by what, where and when, and what came out."""

from __future__ import annotations

import datetime as dt
import functools
import platform
import subprocess
import sys
from contextlib import suppress
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import NamedTuple

from cpod import __version__
from cpod.output_folder import TABLES
from cpod.sweep.config import SweepConfig
from cpod.sweep.tables import TABLES_VERSION

PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "pandas", "pyarrow", "dask", "distributed")
PACKAGES += ("matplotlib", "tqdm", "pyyaml", "typer")
CPOD_PACKAGE = Path(__file__).resolve().parents[1]


def kernel_fingerprint() -> str:
    """Fingerprint of the compiled physics' sources (the result rows depend on it)."""
    from cpod.models._jit import compiled_sources_fingerprint

    return compiled_sources_fingerprint()


def tables_fingerprint() -> str:
    """What the tables' bytes depend on besides the rows: TABLES_VERSION and pyarrow."""
    import pyarrow

    return f"tables {TABLES_VERSION}, pyarrow {pyarrow.__version__}"


def git_commit(package: Path = CPOD_PACKAGE) -> dict | None:
    """The git commit of cpod's sources (``package``), and whether they differ from it."""
    try:
        status = subprocess.run(
            # (--no-optional-locks: never take the index lock from under the user's git)
            ["git", "--no-optional-locks", "-C", str(package), "status", "--porcelain=v2",
             "--branch", "--", "."],
            capture_output=True,
            text=True,
            errors="surrogateescape",  # (a file name need not be UTF-8)
            timeout=10,
            check=True,
        ).stdout.splitlines()  # fmt: skip
    except (OSError, ValueError, subprocess.SubprocessError):
        return None
    heads = [line.split()[2] for line in status if line.startswith("# branch.oid ")]
    if not heads or heads[0] == "(initial)":  # a repository without a commit yet
        return None
    modified = any(line and not line.startswith("#") for line in status)
    return {"commit": heads[0], "cpod_sources_modified": modified}


@functools.cache
def package_versions() -> dict[str, str]:
    """The installed versions of PACKAGES, read once a process (reading the packages'
    metadata takes some 0.2 s, a sweep's 1 % and a small one's 4 %)."""
    packages = {}
    for name in PACKAGES:
        with suppress(PackageNotFoundError):
            packages[name] = version(name)
    return packages


def environment() -> dict:
    """What ran the sweep: cpod, git, Python, packages, host."""
    return {
        "cpod_version": __version__,
        "git": git_commit(),
        "python": sys.version.split()[0],
        "packages": dict(package_versions()),
        "host": platform.node(),
        "platform": platform.platform(),
    }


class LastRun(NamedTuple):
    """How the sweep's last run went: the executor's description, the chunk size, its
    wall time and the CPU time its strides took in the kernel, summed over the
    workers [s]."""

    executor: str
    chunk_size: int
    wall_time: float
    kernel_cpu: float = 0.0


def build_manifest(
    config: SweepConfig,
    plan: dict,
    counts: dict[str, int],
    outputs: dict[str, dict],
    run: LastRun,
    facts: dict | None = None,
) -> dict:
    """manifest.json's content (read_manifest checks it); ``facts``: environment()."""
    return {
        "name": config.name,
        "source": config.source,
        "config": config.resolved,
        "config_hash": config.hash,
        "n_strides": plan["n_strides"],
        "status_counts": counts,
        "outputs": {name: outputs[name] for name in TABLES},  # bytes, crc32
        "kernel_fingerprint": plan["kernel"],
        "tables_fingerprint": plan["tables"],
        **(facts if facts is not None else environment()),
        "executor": run.executor,
        "chunk_size": run.chunk_size,
        "started": plan.get("started"),
        "finished": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "wall_time_last_run_s": round(run.wall_time, 3),
        # (summed over the workers: against wall time x workers, the sweep's own cost)
        "kernel_cpu_last_run_s": round(run.kernel_cpu, 3),
    }
