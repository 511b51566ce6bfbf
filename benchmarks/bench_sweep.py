"""What the sweep machinery costs, and what a big sweep needs.

    python benchmarks/bench_sweep.py [--n 100000] [--big 1000000] [--workers 2] [--repeat 5]
        [--chunk-size 8000]

1. Overhead: run_sweep, in this process, on --n random strides that are all simulated
   (apex 2.0-2.6 r0, speed +-10 r0/s, angle +-45 deg), with --workers worker threads
   (the default executor) and worker processes, taking turns --repeat times after one
   warm-up run of each (imports, the kernel's loading), each run into a new folder.
   Measured within each run (the in-run accounting): the workers' time, wall time x
   workers, against the CPU time the run's strides took in the kernel, measured in the
   workers around the kernel's call (SweepReport.kernel_cpu).  A machine that runs
   slower for a while slows both alike, so this scatters far less than comparing
   runs.  Everything else the workers' cores spend counts as overhead: the results
   tables, the chunk files, the parent's bookkeeping, idle cores at the start and the
   end.  Printed as it is (the target: at most 15 %), less the hypervisor's steal
   time (/proc/stat), which no CPU time counts, and less also the CPU time other
   processes took meanwhile (/proc/stat: on a shared machine; exact when every core
   is a worker's); and, for comparison, the CPU time of this process and its workers
   against the kernel's (blind to idle cores).
2. `cpod sweep` on a grid of --big strides (Table 2's domain), as a subprocess: wall
   time and the peak memory of its process tree (the sum of the processes' PSS,
   sampled every 20 ms from /proc).  The target: under 1 GB.
3. configs/table2.yaml end to end (`cpod sweep ... --force --quiet`).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from importlib.metadata import version
from pathlib import Path

import yaml

from cpod.sweep.runner import DEFAULT_CHUNK_SIZE

ROOT = Path(__file__).resolve().parents[1]
EXECUTORS = ("thread", "process")
TARGET_OVERHEAD = 0.15
TARGET_MEMORY = 1e9  # bytes: 1 GB
PACKAGES = ("numpy", "numba", "scipy", "pyarrow")


def machine() -> str:
    cpu = re.search(r"^model name\s*:\s*(.*)$", Path("/proc/cpuinfo").read_text(), re.M)
    packages = ", ".join(f"{name} {version(name)}" for name in PACKAGES)
    return (
        f"{dt.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}; {platform.machine()}, "
        f"{len(os.sched_getaffinity(0))} cores, {cpu[1] if cpu else '?'}; Python "
        f"{platform.python_version()}, {packages}"
    )


def sample_config(path: Path, n: int) -> Path:
    """n random strides, all of them simulated (none rejected at once)."""
    ranges = {
        "height": {"start": 2.0, "stop": 2.6, "scale": "r0"},
        "speed": {"start": -10, "stop": 10, "scale": "r0"},
        "angle": [-45, 45],
    }
    sample = {"method": "random", "n": n, "seed": 0, "ranges": ranges}
    path.write_text(yaml.safe_dump({"name": path.stem, "sample": sample}))
    return path


def grid_config(path: Path, n: int) -> Path:
    """A grid of about n strides over Table 2's domain, side round(n^(1/3))."""
    side = round(n ** (1 / 3))
    grid = {
        "height": {"start": 1.0, "stop": 2.0, "num": side, "scale": "r0"},
        "speed": {"start": -10, "stop": 10, "num": side, "scale": "r0"},
        "angle": {"start": -45, "stop": 45, "num": side},
    }
    path.write_text(yaml.safe_dump({"name": path.stem, "grid": grid}))
    return path


def core_times() -> tuple[list[float], float]:
    """(per core, seconds the hypervisor ran something else on it; seconds all cores
    were busy) since boot, from /proc/stat (10 ms resolution); zeros if unreadable."""
    try:
        with open("/proc/stat") as stat:
            lines = [
                [int(f) for f in line.split()[1:]] for line in stat if re.match(r"cpu\d", line)
            ]
    except (OSError, ValueError):
        return [0.0] * (os.cpu_count() or 1), 0.0
    tick = os.sysconf("SC_CLK_TCK")
    busy = sum(f[0] + f[1] + f[2] + f[5] + f[6] for f in lines)  # user nice system irq softirq
    return [f[7] / tick for f in lines], busy / tick


def own_cpu() -> float:
    """CPU seconds of this process and of its children that have exited."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def sweep_run(
    config_path: Path, out: Path, workers: int, executor: str, chunk_size: int = DEFAULT_CHUNK_SIZE
) -> dict:
    """One run_sweep into the new folder ``out`` (removed afterwards, untimed)."""
    from cpod.sweep.config import load_config
    from cpod.sweep.runner import run_sweep

    config = load_config(config_path)  # (fresh: the sample is drawn inside the run)
    shutil.rmtree(out, ignore_errors=True)
    (steal0, busy0), cpu0 = core_times(), own_cpu()
    t0 = time.perf_counter()
    report = run_sweep(
        config, out, workers=workers, executor=executor, chunk_size=chunk_size, quiet=True
    )
    wall = time.perf_counter() - t0
    (steal1, busy1), cpu = core_times(), own_cpu() - cpu0  # (the pool's workers are reaped)
    # (a core with nothing to run accrues next to no steal time: the busiest
    # ``workers`` cores' is the workers')
    steal = sum(
        sorted((b - a for a, b in zip(steal0, steal1, strict=True)), reverse=True)[:workers]
    )
    shutil.rmtree(out)
    kernel, others = report.kernel_cpu, max(0.0, busy1 - busy0 - cpu)
    return {
        "wall": wall,
        "overhead": wall * workers / kernel - 1,
        "less_steal": (wall * workers - steal) / kernel - 1,
        "less_others": (wall * workers - steal - others) / kernel - 1,
        "cpu_overhead": cpu / kernel - 1,
        "kernel_cpu": kernel,
        "steal": steal,
        "others": others,
    }


def spread(values: list[float], percent: bool = True) -> str:
    """'median (min to max)'."""
    show = (lambda v: f"{100 * v:+.1f} %") if percent else (lambda v: f"{v:.2f} s")
    return f"{show(statistics.median(values))} ({show(min(values))} to {show(max(values))})"


def overhead(n: int, workers: int, repeat: int, chunk_size: int, tmp: Path) -> None:
    config = sample_config(tmp / "sample.yaml", n)
    for executor in EXECUTORS:  # warm-up: imports, the kernel's loading
        sweep_run(config, tmp / "out", workers, executor, chunk_size)
    runs: dict[str, list[dict]] = {executor: [] for executor in EXECUTORS}
    for _ in range(repeat):  # (taking turns: a slow spell hits both executors)
        for executor in EXECUTORS:
            runs[executor].append(sweep_run(config, tmp / "out", workers, executor, chunk_size))
    print(
        f"{n:,} random strides, all simulated; run_sweep in this process, {workers} "
        f"workers, chunks of {chunk_size:,}, {repeat} runs each after a "
        "warm-up (median, min to max):"
    )
    cores = len(os.sched_getaffinity(0))
    for executor, found in runs.items():
        values = {key: [run[key] for run in found] for key in found[0]}
        # (runs with the machine to itself: other processes took < 1 % of its cores)
        quiet = [run["overhead"] for run in found if run["others"] < 0.01 * run["wall"] * cores]
        print(
            f"  {executor}: wall {spread(values['wall'], False)}, "
            f"{n / statistics.median(values['wall']):,.0f} strides/s; kernel CPU "
            f"{spread(values['kernel_cpu'], False)}\n"
            f"    overhead, wall x {workers} / kernel CPU - 1: {spread(values['overhead'])}"
            f"{verdict(values['overhead'])}\n"
            f"      less steal time ({spread(values['steal'], False)}): "
            f"{spread(values['less_steal'])}\n"
            f"      less also other processes' CPU ({spread(values['others'], False)}): "
            f"{spread(values['less_others'])}{verdict(values['less_others'])}\n"
            f"      in the {len(quiet)} of {len(found)} runs with the machine to itself: "
            f"{spread(quiet) + verdict(quiet) if quiet else '-'}\n"
            f"    CPU of this process and its workers / kernel CPU - 1: "
            f"{spread(values['cpu_overhead'])}"
        )


def verdict(overheads: list[float]) -> str:
    within = statistics.median(overheads) <= TARGET_OVERHEAD
    return f" -> {'within' if within else 'ABOVE'} the 15 % target"


def pss_kib(pid: int) -> int:
    with contextlib.suppress(OSError, ValueError):
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1])
    return 0


def process_tree(pid: int) -> list[int]:
    found, stack = [], [pid]
    while stack:
        p = stack.pop()
        found.append(p)
        with contextlib.suppress(OSError, ValueError):
            stack.extend(int(c) for c in Path(f"/proc/{p}/task/{p}/children").read_text().split())
    return found


def run_measured(args: list[str]) -> tuple[float, float, str]:
    """Run a command: (wall s, peak PSS of its process tree in MiB, its stdout)."""
    peak = 0
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def sample() -> None:
        nonlocal peak
        while proc.poll() is None:
            peak = max(peak, sum(pss_kib(p) for p in process_tree(proc.pid)))
            time.sleep(0.02)

    sampler = threading.Thread(target=sample)
    sampler.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{err}")
    return wall, peak / 1024, out.strip()


def cpod_sweep(config: Path, out: Path, workers: int) -> list[str]:
    """The `cpod sweep` command line (a fresh interpreter: imports count)."""
    return [sys.executable, "-m", "cpod", "sweep", str(config), "--out", str(out),
            "--workers", str(workers), "--force", "--quiet"]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="strides of the overhead runs")
    parser.add_argument("--big", type=int, default=1_000_000, help="strides of the big grid")
    parser.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    parser.add_argument("--repeat", type=int, default=5, help="runs per executor")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE)
    args = parser.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.n > 0 and args.repeat > 0:
            overhead(args.n, args.workers, args.repeat, args.chunk_size, tmp)
        if args.big > 0:
            grid = grid_config(tmp / "big.yaml", args.big)
            wall, mib, summary = run_measured(cpod_sweep(grid, tmp / "big", args.workers))
            print(
                f"cpod sweep, {int(summary.split()[0]):,} strides (Table 2 grid), {args.workers} "
                f"workers: {wall:.1f} s; peak memory (PSS of the process tree) {mib:.0f} MiB; "
                f"< 1 GB: {'yes' if mib * 2**20 < TARGET_MEMORY else 'NO'}"
            )
            shutil.rmtree(tmp / "big")
        config = ROOT / "configs" / "table2.yaml"
        wall, _, summary = run_measured(cpod_sweep(config, tmp / "t2", args.workers))
        print(
            f"cpod sweep configs/table2.yaml, {args.workers} workers: {wall:.1f} s end to "
            f"end ({summary.split(' -> ')[0]})"
        )


if __name__ == "__main__":
    main()
