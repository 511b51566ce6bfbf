"""The lossless C-Pod against commit 51bf35c, the last commit before the full C-Pod.

    python benchmarks/bench_baseline.py [--repeat 5] [--n-strides 394] [--passes 20]
        [--skip-sweep] [--sweep-angles 100] [--baseline 51bf35c] [--cpu N]

The baseline is checked out in a temporary git worktree (``git worktree add
--detach``), removed at the end, also after an error, Ctrl-C or SIGTERM.  Every
measurement runs in a subprocess of this venv's Python that imports cpod from its own
tree (PYTHONPATH=<tree>), pinned to one CPU (``os.sched_setaffinity``, by default the
last this process may use); the baseline and the working tree take turns, the first
of each pair alternating, so that a slow spell of the machine hits both.  Each tree's
numba cache is its own (cpod fingerprints its compiled sources; the baseline's cache
lives beside its sources, in the temporary worktree), and each tree is warmed up once
first, so no timed run compiles.

1. ``cpod.simulate_stride`` per call on a fixed set of --n-strides apex states of the
   Table 2 domain (seeded; apex above touchdown) that are ``ok`` for the lossless
   C-Pod in both trees: each subprocess calls it on every state once untimed, then
   --passes timed passes; its figure is its median pass.  Printed: strides/s, median
   and range over the --repeat subprocesses of each tree, and the ratio.
2. A one-worker sweep of 200,000 mostly feasible strides (a grid of apex height
   1.85-2 r0 in 40 points, speed 0-6 r0/s in 50, angle 28-45 deg in 100): ``cpod
   sweep CONFIG --out NEW --force --quiet --workers 1``, through ``cpod.cli.main`` in
   the subprocess, timed after a warm-up sweep of 20 strides in the same process
   (the two trees' command line and config format are the same for this).  Printed:
   wall time, median and range, and the ratio.  --skip-sweep leaves it out;
   --sweep-angles 5 makes it 10,000 strides, to try the script.
3. The working tree only: the damped (0.5 N s/m), torqued (0.02 N m) and SLIP
   (``SlipParams()``, the C-Pod's equivalent) strides' cost per call against the
   lossless C-Pod's, on the same apex states, the four taking turns within each
   subprocess.  The targets: damped and torqued at most 1.5x, SLIP at most 1x.  The
   cost per integration step is printed beside it (their strides end otherwise).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

BASELINE = "51bf35c"
ROOT = Path(__file__).resolve().parents[1]
R0 = 0.19  # Params().r0 in both trees [m]
SEED = 0
STOPS = (signal.SIGINT, signal.SIGTERM)
MODELS = ("lossless", "damped", "torqued", "slip")
DAMPING = 0.5  # [N s/m]
TORQUE = 0.02  # [N m]
TARGETS = {"damped": 1.5, "torqued": 1.5, "slip": 1.0}  # x the lossless C-Pod's cost
SWEEP_GRID = {
    "height": {"start": 1.85, "stop": 2.0, "num": 40, "scale": "r0"},
    "speed": {"start": 0.0, "stop": 6.0, "num": 50, "scale": "r0"},
    "angle": {"start": 28.0, "stop": 45.0, "num": 100},  # (--sweep-angles)
}
WARM_UP_GRID = {
    "height": [1.9],
    "speed": {"start": 0.0, "stop": 6.0, "num": 4},
    "angle": {"start": 28.0, "stop": 45.0, "num": 5},
}


# --- the subprocess: runs against whichever cpod PYTHONPATH names -------------------


def _child(job_path: Path) -> None:
    """Run the job in ``job_path`` (JSON) and write its result beside it."""
    job = json.loads(job_path.read_text())
    os.sched_setaffinity(0, {job["cpu"]})  # (before numba starts any thread)
    import cpod

    tree = Path(job["tree"]).resolve()
    if tree not in Path(cpod.__file__).resolve().parents:
        raise SystemExit(f"imported cpod from {cpod.__file__}, not from {tree}")
    tasks: dict[str, Callable[[dict], Any]] = {
        "statuses": _statuses,
        "strides": _strides,
        "sweep": _sweep,
        "warm_up": _warm_up,
    }
    result = tasks[job["task"]](job)
    Path(job["result"]).write_text(json.dumps(result))


def _params(model: str) -> Any:
    import cpod

    if model == "slip":
        return cpod.SlipParams()
    return {
        "lossless": lambda: cpod.Params(),
        "damped": lambda: cpod.Params(damping=DAMPING),
        "torqued": lambda: cpod.Params(hip_torque=TORQUE),
    }[model]()


def _statuses(job: dict) -> list[str]:
    from cpod import simulate_stride

    params = _params("lossless")
    return [simulate_stride(h, v, a, params).status for h, v, a in job["states"]]


def _strides(job: dict) -> dict[str, dict[str, Any]]:
    """For each model: its pass times [s], integration steps and share ok."""
    from cpod import simulate_stride

    states = job["states"]
    params = {model: _params(model) for model in job["models"]}
    found = {}
    for model, p in params.items():  # untimed: loads the kernel, touches every path
        results = [simulate_stride(h, v, a, p) for h, v, a in states]
        found[model] = {
            "times": [],
            "steps": sum(r.n_steps for r in results),
            "ok": sum(r.status == "ok" for r in results) / len(results),
        }
    for _ in range(job["passes"]):
        for model, p in params.items():  # (taking turns)
            t0 = time.perf_counter()
            for h, v, a in states:
                simulate_stride(h, v, a, p)
            found[model]["times"].append(time.perf_counter() - t0)
    return found


def _cpod_sweep(config: str, out: str) -> str:
    """``cpod sweep CONFIG --out OUT --force --quiet --workers 1`` in this process:
    the summary line it printed."""
    import io

    from cpod.cli import main

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        try:
            main(["sweep", config, "--out", out, "--force", "--quiet", "--workers", "1"])
        except SystemExit as stop:
            if stop.code not in (0, None):
                raise SystemExit(f"cpod sweep {config} exited {stop.code}") from None
    lines = printed.getvalue().strip().splitlines()
    return lines[-1] if lines else ""


def _sweep(job: dict) -> dict[str, Any]:
    out = Path(job["out"])
    _cpod_sweep(job["warm_up_config"], str(out / "warm-up"))
    t0 = time.perf_counter()
    summary = _cpod_sweep(job["config"], str(out / "sweep"))
    wall = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)
    return {"wall": wall, "summary": summary}


def _warm_up(job: dict) -> float:
    """Compile (or load) everything the timed runs use: seconds it took."""
    t0 = time.perf_counter()
    _strides({**job, "passes": 0})
    if job.get("config"):
        _cpod_sweep(job["warm_up_config"], str(Path(job["out"]) / "warm-up"))
        shutil.rmtree(job["out"], ignore_errors=True)
    return time.perf_counter() - t0


# --- the parent -----------------------------------------------------------------------


def table2_states(n: int, seed: int) -> list[tuple[float, float, float]]:
    """n apex states of the Table 2 domain (height r0..2r0, speed -10..10 r0/s, angle
    -45..45 deg) whose apex is above touchdown, as benchmarks/bench_stride.py draws."""
    import numpy as np

    rng = np.random.default_rng(seed)
    rows: list[tuple[float, float, float]] = []
    while len(rows) < n:
        h = float(rng.uniform(R0, 2 * R0))
        v = float(rng.uniform(-10 * R0, 10 * R0))
        a = float(rng.uniform(-45.0, 45.0))
        phi = math.radians(a)
        y_td = R0 * (1 + math.cos(phi)) if phi >= 0 else 2 * R0 * math.cos(phi)
        if h > y_td:
            rows.append((h, v, a))
    return rows


class Runner:
    """Runs jobs in subprocesses, each tree's cpod on PYTHONPATH, pinned to ``cpu``."""

    def __init__(self, tmp: Path, cpu: int) -> None:
        self.tmp = tmp
        self.cpu = cpu
        self.count = 0

    def __call__(self, tree: Path, task: str, **job: Any) -> Any:
        self.count += 1
        job_path = self.tmp / f"job-{self.count}.json"
        result = self.tmp / f"result-{self.count}.json"
        job.update(task=task, tree=str(tree), cpu=self.cpu, result=str(result))
        job_path.write_text(json.dumps(job))
        env = {**os.environ, "PYTHONPATH": str(tree)}
        if tree != ROOT:  # the baseline caches beside its sources, gone with them
            env.pop("NUMBA_CACHE_DIR", None)
        done = subprocess.run(
            [sys.executable, __file__, "--child", str(job_path)],
            env=env, capture_output=True, text=True, cwd=self.tmp,
        )  # fmt: skip
        if done.returncode != 0:
            sys.stderr.write(done.stdout + done.stderr)
            raise RuntimeError(f"{task} in {tree} exited {done.returncode}")
        return json.loads(result.read_text())


@contextlib.contextmanager
def baseline_tree(commit: str, tmp: Path) -> Iterator[Path]:
    """``commit`` checked out in a detached worktree under ``tmp``, removed after."""
    tree = tmp / "baseline"
    git = ["git", "-C", str(ROOT)]
    try:
        subprocess.run(
            [*git, "worktree", "add", "--quiet", "--detach", str(tree), commit],
            check=True, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        yield tree
    finally:
        handlers = [(sig, signal.signal(sig, signal.SIG_IGN)) for sig in STOPS]
        subprocess.run(
            [*git, "worktree", "remove", "--force", str(tree)],
            stdin=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False,
        )  # fmt: skip
        shutil.rmtree(tree, ignore_errors=True)
        subprocess.run([*git, "worktree", "prune"], check=False)
        for sig, handler in handlers:  # (a second Ctrl-C cannot cut the removal short)
            signal.signal(sig, handler)


def spread(values: list[float], show: Callable[[float], str]) -> str:
    """'median (min to max)'."""
    return f"{show(statistics.median(values))} ({show(min(values))} to {show(max(values))})"


def pick_states(run: Runner, trees: dict[str, Path], n: int) -> tuple[list, int, float]:
    """(n states ok in both trees, candidates drawn, share of them with one status)."""
    drawn = 4 * n + 100
    while True:
        states = table2_states(drawn, SEED)
        found = {name: run(tree, "statuses", states=states) for name, tree in trees.items()}
        ok = [s for s, *st in zip(states, *found.values(), strict=True) if set(st) == {"ok"}]
        if len(ok) >= n or drawn > 1000 * n:
            break
        drawn *= 2
    if len(ok) < n:
        raise SystemExit(f"only {len(ok)} of {drawn} apex states are ok in both trees")
    same = statistics.fmean(len(set(st)) == 1 for st in zip(*found.values(), strict=True))
    cut = states.index(ok[n - 1]) + 1  # the states drawn up to the n-th ok one
    return ok[:n], cut, same


def turns(repeat: int, names: tuple[str, str]) -> Iterator[str]:
    """Each name ``repeat`` times, taking turns, the first of each pair alternating."""
    for i in range(repeat):
        yield from names if i % 2 == 0 else names[::-1]


def compare_strides(run: Runner, trees: dict[str, Path], states: list, args) -> list[str]:
    rates: dict[str, list[float]] = {name: [] for name in trees}
    for name in turns(args.repeat, tuple(trees)):
        found = run(trees[name], "strides", states=states, models=["lossless"],
                    passes=args.passes)  # fmt: skip
        rates[name].append(len(states) / statistics.median(found["lossless"]["times"]))
    return _ratio_lines(rates, lambda v: f"{v:,.0f}", faster_is="higher", unit=" strides/s")


def compare_sweeps(run: Runner, trees: dict[str, Path], tmp: Path, args) -> list[str]:
    walls: dict[str, list[float]] = {name: [] for name in trees}
    summaries: dict[str, str] = {}
    for name in turns(args.repeat, tuple(trees)):
        configs = sweep_configs(tmp, args.sweep_angles)
        found = run(trees[name], "sweep", out=str(tmp / "out"), **configs)
        walls[name].append(found["wall"])
        summaries.setdefault(name, found["summary"])
    lines = _ratio_lines(walls, lambda v: f"{v:.2f}", faster_is="lower", unit=" s")
    return lines + [f"  {name}'s summary: {line}" for name, line in summaries.items()]


def _ratio_lines(
    values: dict[str, list[float]], show: Callable[[float], str], faster_is: str, unit: str = ""
) -> list[str]:
    (base, base_values), (current, current_values) = values.items()
    lines = [f"  {name:<9} {spread(v, show)}{unit}" for name, v in values.items()]
    pairs = [c / b for b, c in zip(base_values, current_values, strict=True)]
    ratio = statistics.median(current_values) / statistics.median(base_values)
    as_fast = ratio >= 1 if faster_is == "higher" else ratio <= 1
    what = "speed" if faster_is == "higher" else "time"
    lines.append(
        f"  {current} / {base}: {ratio:.3f}x the {what} (pairs {min(pairs):.3f} to "
        f"{max(pairs):.3f}) -> {'at least as fast as' if as_fast else 'SLOWER than'} {base}"
    )
    return lines


def compare_models(run: Runner, tree: Path, states: list, args) -> list[str]:
    per_call: dict[str, list[float]] = {model: [] for model in MODELS[1:]}
    per_step: dict[str, list[float]] = {model: [] for model in MODELS[1:]}
    ok: dict[str, float] = {}
    for _ in range(args.repeat):
        found = run(tree, "strides", states=states, models=list(MODELS), passes=args.passes)
        lossless = found["lossless"]
        t0 = statistics.median(lossless["times"])
        for model in MODELS[1:]:
            t = statistics.median(found[model]["times"])
            per_call[model].append(t / t0)
            per_step[model].append((t / found[model]["steps"]) / (t0 / lossless["steps"]))
            ok[model] = found[model]["ok"]
    names = {
        "damped": f"damped (c {DAMPING:g} N s/m)",
        "torqued": f"torqued (tau {TORQUE:g} N m)",
        "slip": "SLIP (equivalent)",
    }
    lines = []
    for model, name in names.items():
        within = statistics.median(per_call[model]) <= TARGETS[model]
        lines.append(
            f"  {name:<22} {spread(per_call[model], lambda v: f'{v:.2f}x')} per call, "
            f"{statistics.median(per_step[model]):.2f}x per step; {100 * ok[model]:.0f} % ok "
            f"-> {'within' if within else 'ABOVE'} the {TARGETS[model]:g}x target"
        )
    return lines


def sweep_configs(tmp: Path, angles: int) -> dict[str, str]:
    """The sweep's config and its warm-up's, written into ``tmp`` once."""
    import yaml

    sweep = {**SWEEP_GRID, "angle": {**SWEEP_GRID["angle"], "num": angles}}
    paths = {"config": tmp / "sweep.yaml", "warm_up_config": tmp / "warm-up.yaml"}
    for key, grid in (("config", sweep), ("warm_up_config", WARM_UP_GRID)):
        if not paths[key].exists():
            paths[key].write_text(yaml.safe_dump({"name": paths[key].stem, "grid": grid}))
    return {key: str(path) for key, path in paths.items()}


def describe(commit: str) -> str:
    """'<short hash> (<subject>)' of a commit; for the working tree, '+ changes' if any."""
    git = ["git", "-C", str(ROOT)]
    line = subprocess.run([*git, "log", "-1", "--format=%h", commit], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip
    if commit == "HEAD":
        changed = subprocess.run([*git, "status", "--porcelain", "--", "cpod"],
                                 capture_output=True, text=True, check=True).stdout  # fmt: skip
        line += " + uncommitted changes in cpod/" if changed.strip() else ""
    return line


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # (so that the worktree is removed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="subprocesses per tree")
    parser.add_argument("--n-strides", type=int, default=394, help="apex states, ok in both")
    parser.add_argument("--passes", type=int, default=20, help="timed passes per subprocess")
    parser.add_argument("--skip-sweep", action="store_true", help="no 200,000-stride sweep")
    parser.add_argument(
        "--sweep-angles", type=int, default=100, help="the sweep's angles: 40 x 50 x this"
    )
    parser.add_argument("--baseline", default=BASELINE, help="the commit to compare with")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)))
    parser.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        _child(args.child)
        return
    if min(args.repeat, args.n_strides, args.passes, args.sweep_angles) < 1:
        parser.error("--repeat, --n-strides, --passes and --sweep-angles must be >= 1")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_sweep import machine

    signal.signal(signal.SIGTERM, _terminate)
    print(f"machine: {machine()}")
    try:
        with (
            tempfile.TemporaryDirectory(prefix="cpod-bench-baseline-") as tmp,
            baseline_tree(args.baseline, Path(tmp)) as tree,
        ):
            measure(args, Path(tmp), {describe(args.baseline): tree, "current": ROOT})
    except KeyboardInterrupt:
        print("bench_baseline: interrupted; the temporary worktree is removed", file=sys.stderr)
        raise SystemExit(130) from None


def measure(args, tmp: Path, trees: dict[str, Path]) -> None:
    run = Runner(tmp, args.cpu)
    base = next(iter(trees))
    print(f"{base}: {trees[base]} (a temporary worktree); current: {ROOT} ({describe('HEAD')})")
    configs = sweep_configs(tmp, args.sweep_angles)
    warm = {} if args.skip_sweep else {"out": str(tmp / "out"), **configs}
    for name, tree in trees.items():
        models = ["lossless"] if tree != ROOT else list(MODELS)
        states = table2_states(50, SEED)
        took = run(tree, "warm_up", states=states, models=models, **warm)
        print(f"warm-up of {name}: {took:.1f} s (compiling or loading its kernel)")
    states, drawn, same = pick_states(run, trees, args.n_strides)
    print(
        f"one core (CPU {args.cpu}); {args.repeat} subprocesses per tree, taking turns "
        "(median, min to max)"
    )
    print(
        f"simulate_stride per call, lossless C-Pod, on {len(states)} apex states ok in "
        f"both trees (the first of {drawn:,} drawn from the Table 2 domain, seed {SEED}; "
        f"same status in both: {100 * same:.1f} %), median of {args.passes} passes each:"
    )
    for line in compare_strides(run, trees, states, args):
        print(line)
    if not args.skip_sweep:
        n = 40 * 50 * args.sweep_angles
        print(
            f"sweep of {n:,} strides (apex 1.85-2 r0 x speed 0-6 r0/s x angle 28-45 deg, "
            f"40 x 50 x {args.sweep_angles}), cpod sweep --workers 1 in the subprocess, "
            "after a warm-up:"
        )
        for line in compare_sweeps(run, trees, tmp, args):
            print(line)
    print(
        f"current tree, the same {len(states)} apex states, cost against the lossless "
        "C-Pod (the four taking turns in each subprocess):"
    )
    for line in compare_models(run, ROOT, states, args):
        print(line)


if __name__ == "__main__":
    main()
