"""The compiled kernel is cached on disk in a folder named after the fingerprint of
the compiled sources: a second process loads it, never recompiles; changed sources
get another folder, so machine code built from other sources is never found."""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numba

from cpod import simulate_stride
from cpod.models import _jit

PROBE = """
import json
from cpod import SlipParams, simulate_stride
from cpod.sim.kernel import run_stride
simulate_stride(0.36, 0.7, 35.0)
simulate_stride(0.36, 0.7, 20.0, params=SlipParams())
stats = run_stride.stats
hits, misses = sum(stats.cache_hits.values()), sum(stats.cache_misses.values())
print(json.dumps({"hits": hits, "misses": misses, "path": stats.cache_path}))
"""
# A small compiled function of its own, for a cache folder that starts empty.
SMALL = """
import json, sys
sys.path.insert(0, sys.argv[1])
import numba
from small_module import add_one
add_one(1.0)
stats = add_one.stats
hits, misses = sum(stats.cache_hits.values()), sum(stats.cache_misses.values())
print(json.dumps({"hits": hits, "misses": misses, "dir": numba.config.CACHE_DIR}))
"""


def probe(code: str, *args: str, env: dict | None = None) -> dict:
    run = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_this_process_caches_in_the_folder_of_its_sources_fingerprint():
    fingerprint = _jit.compiled_sources_fingerprint()
    assert str(_jit.CACHE_DIR) == numba.config.CACHE_DIR
    assert _jit.CACHE_DIR.name == fingerprint[:16]
    assert _jit.cache_dir(fingerprint) == _jit.CACHE_DIR


def test_second_process_loads_each_models_kernel_from_the_cache():
    # The kernel takes the model's functions as an argument: one entry per model.
    from cpod import SlipParams
    from cpod.sim.kernel import run_stride

    simulate_stride(0.36, 0.7, 35.0)  # compiled (or loaded) here first
    simulate_stride(0.36, 0.7, 20.0, params=SlipParams())
    cache_path = Path(run_stride.stats.cache_path)
    assert cache_path.parent == _jit.CACHE_DIR
    assert list(cache_path.glob("kernel.run_stride-*.nbi"))
    assert probe(PROBE) == {"hits": 2, "misses": 0, "path": str(cache_path)}


def test_two_processes_share_a_cache_under_numba_cache_dir(tmp_path):
    """With NUMBA_CACHE_DIR set (as for a read-only install), the first process
    compiles into <NUMBA_CACHE_DIR>/<fingerprint[:16]> and the next one loads it."""
    (tmp_path / "small_module.py").write_text(
        "from cpod.models._jit import compiled\n\n\n@compiled\ndef add_one(x):\n    return x + 1\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    first = probe(SMALL, str(tmp_path), env=env)
    folder = tmp_path / "cache" / _jit.compiled_sources_fingerprint()[:16]
    assert first == {"hits": 0, "misses": 1, "dir": str(folder)}
    assert [p.name for p in folder.glob("*/small_module.add_one-*.nb?")]
    assert probe(SMALL, str(tmp_path), env=env) == {"hits": 1, "misses": 0, "dir": str(folder)}


def test_changed_sources_get_another_cache_folder(tmp_path, monkeypatch):
    package = tmp_path / "cpod"
    for module in ("model/core.py", "sim/core.py", "sweep/runner.py"):
        (package / module).parent.mkdir(parents=True, exist_ok=True)
        (package / module).write_text("x = 1\n")
    monkeypatch.setattr(_jit, "_PACKAGE", package)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "root")}

    def folder() -> Path:
        return _jit.cache_dir(_jit.compiled_sources_fingerprint(), env)

    first = folder()
    assert first == tmp_path / "root" / _jit.compiled_sources_fingerprint()[:16]
    assert first.is_dir() and folder() == first  # same sources, same folder
    (package / "sim" / "core.py").write_text("x = 2\n")  # a callee's file changes
    second = folder()
    assert second != first and second.parent == first.parent
    (package / "sim" / "new.py").write_text("")  # a compiled module is added
    assert folder() not in (first, second)
    physics = _jit.compiled_sources_fingerprint()
    (package / "sweep" / "runner.py").write_text("x = 2\n")  # nothing compiled there
    assert _jit.compiled_sources_fingerprint() == physics


def test_where_the_cache_folder_is(tmp_path, monkeypatch):
    fingerprint = "0123456789abcdef" + "0" * 48
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    cases = {
        (("NUMBA_CACHE_DIR", str(tmp_path / "numba")),): tmp_path / "numba",
        (("XDG_CACHE_HOME", str(tmp_path / "xdg")),): tmp_path / "xdg" / "cpod",
        (("XDG_CACHE_HOME", "relative"),): tmp_path / "home" / ".cache" / "cpod",
        (): tmp_path / "home" / ".cache" / "cpod",
    }
    for env, root in cases.items():
        assert _jit.cache_dir(fingerprint, dict(env)) == root / "0123456789abcdef"
    (tmp_path / "a-file").write_text("")
    unwritable = {"NUMBA_CACHE_DIR": str(tmp_path / "a-file")}
    private = tmp_path / "tmp" / f"cpod-{os.getuid()}"
    assert _jit.cache_dir(fingerprint, unwritable) == private / "0123456789abcdef"
    assert private.stat().st_mode & 0o777 == 0o700
    private.chmod(0o777)  # another user could write there: not used
    fresh = _jit.cache_dir(fingerprint, unwritable)
    assert fresh.parent == tmp_path / "tmp" and fresh.name.startswith("cpod-numba-0123456789")
