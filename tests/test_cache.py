"""The compiled kernel is cached on disk: a second process loads it, never recompiles;
and a cache built from other sources is dropped, never run."""

import json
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


def test_caches_from_other_sources_are_dropped(tmp_path, monkeypatch):
    modules = {"model": "core", "sim": "core", "sweep": "shortest_float"}
    for folder, module in modules.items():
        (tmp_path / folder / "__pycache__").mkdir(parents=True)
        (tmp_path / folder / f"{module}.py").write_text("x = 1\n")
        (tmp_path / folder / "__pycache__" / f"{module}.f-1.py311.nbi").write_bytes(b"old")
        (tmp_path / folder / "__pycache__" / f"{module}.f-1.py311.1.nbc").write_bytes(b"old")
    monkeypatch.setattr(_jit, "_PACKAGE", tmp_path)
    monkeypatch.setattr(_jit, "_STAMP", tmp_path / "__pycache__" / "numba-sources.sha256")
    assert _jit.drop_stale_caches() is True  # no stamp yet: whatever is there is dropped
    assert not list(tmp_path.glob("*/__pycache__/*.nb?"))
    (tmp_path / "sim" / "__pycache__" / "core.f-1.py311.nbi").write_bytes(b"new")
    assert _jit.drop_stale_caches() is False  # same sources: kept
    assert list(tmp_path.glob("*/__pycache__/*.nbi"))
    (tmp_path / "model" / "core.py").write_text("x = 2\n")  # a callee's file changes
    assert _jit.drop_stale_caches() is True
    assert not list(tmp_path.glob("*/__pycache__/*.nb?"))
    (tmp_path / "sweep" / "__pycache__" / "shortest_float.f-1.py311.nbi").write_bytes(b"new")
    (tmp_path / "sweep" / "shortest_float.py").write_text("x = 2\n")  # the CSV writer's
    assert _jit.drop_stale_caches() is True
    assert not list(tmp_path.glob("*/__pycache__/*.nb?"))
