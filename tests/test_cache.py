"""The compiled kernel is cached on disk: a second process loads it, never recompiles;
and a cache built from other sources is dropped, never run."""

import json
import os
import subprocess
import sys

from cpod import simulate_stride
from cpod.model import _jit

PROBE = """
import json
from cpod import simulate_stride
from cpod.sim.kernel import run_stride
simulate_stride(0.36, 0.7, 35.0)
stats = run_stride.stats
hits, misses = sum(stats.cache_hits.values()), sum(stats.cache_misses.values())
print(json.dumps({"hits": hits, "misses": misses}))
"""


def test_second_process_loads_the_kernel_from_the_cache():
    simulate_stride(0.36, 0.7, 35.0)  # compiled (or loaded) here first
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True)
    stats = json.loads(out.stdout.strip().splitlines()[-1])
    assert stats == {"hits": 1, "misses": 0}


def test_a_cache_under_numba_cache_dir_is_loaded_by_the_next_process(tmp_path):
    """With NUMBA_CACHE_DIR set (as for a read-only install), the first process
    compiles into it and the next one loads from it: nothing takes the fresh cache
    for a stale one."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [
        subprocess.run(
            [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True, env=env
        )
        for _ in range(2)
    ]
    stats = [json.loads(run.stdout.strip().splitlines()[-1]) for run in runs]
    assert stats == [{"hits": 0, "misses": 1}, {"hits": 1, "misses": 0}]


def test_caches_from_other_sources_are_dropped(tmp_path, monkeypatch):
    """Wherever numba keeps cpod's caches (beside the sources, under NUMBA_CACHE_DIR,
    in the user-wide cache), they are dropped once any compiled source changes."""
    package = tmp_path / "cpod"
    modules = {"model": "core", "sim": "core", "sweep": "shortest_float"}
    for folder, module in modules.items():
        (package / folder).mkdir(parents=True)
        (package / folder / f"{module}.py").write_text("x = 1\n")
    monkeypatch.setattr(_jit, "_PACKAGE", package)
    monkeypatch.setattr(_jit.numba.config, "CACHE_DIR", str(tmp_path / "numba-cache-dir"))
    monkeypatch.setattr(_jit, "_user_wide_cache_root", lambda: tmp_path / "user-cache")
    folders = [folder for places in _jit.cache_folders() for folder in places]
    assert len(folders) == 9  # three source folders, three places each

    def fill(text: bytes) -> None:
        for folder in folders:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "core.f-1.py311.nbi").write_bytes(text)
            (folder / "core.f-1.py311.1.nbc").write_bytes(text)

    def cached() -> list:
        return [f for folder in folders for f in folder.glob("*.nb?")]

    assert _jit.drop_stale_caches() is False  # nothing cached anywhere yet
    assert [f.exists() for f in folders] == [True, False, False] * 3  # numba uses CACHE_DIR
    fill(b"old")
    for folder in folders:
        (folder / "cpod-sources.sha256").unlink(missing_ok=True)
    assert _jit.drop_stale_caches() is True  # no fingerprint: whatever is there goes
    assert cached() == []
    fill(b"new")
    assert _jit.drop_stale_caches() is False  # same sources: kept
    assert len(cached()) == 18
    (package / "model" / "core.py").write_text("x = 2\n")  # a callee's file changes
    assert _jit.drop_stale_caches() is True
    assert cached() == []
    fill(b"new")
    (package / "sweep" / "shortest_float.py").write_text("x = 2\n")  # the CSV writer's
    assert _jit.drop_stale_caches() is True
    assert cached() == []
