"""What the sweep machinery costs, and what a big sweep needs.

    python benchmarks/bench_sweep.py [--n 100000] [--big 1000000] [--workers 2]
    python benchmarks/bench_sweep.py --chunk-sizes 2000,8000,12000,20000 --repeat 6

1. The scipy path's strides per second on feasible Table 2 strides, for comparison.
2. For n random strides (a sample config), in two domains (one where every stride is
   simulated, and the Table 2 domain itself): the bare kernel on exactly the config's
   strides (cpod.sim.kernel.run_strides, kernel loaded), on one core and split over
   W processes at once; run_sweep on them in this process with 1 and W workers,
   threads (the default) and processes (chunks, executor, chunk files, result
   tables, manifest: the machinery), each run into a new folder, against
   the bare kernel on as many cores; wall and CPU seconds; then the `cpod sweep`
   command end to end.  The sweep's runs alternate with the bare kernel's, --repeat
   times: best against best, and each sweep against the mean of the bare runs just
   before and after it ("paired": a slow spell of the shared machine cancels), whose
   median (with a bootstrap 95 % interval) and quartiles are printed.  And within
   each sweep run, the in-run accounting: the workers' time (wall time x workers)
   against the CPU time its strides took in the kernel, measured in the workers
   around the kernel's call (the manifest's kernel_cpu_last_run_s): a machine that
   runs slower for a while slows both alike, so this scatters far less than any
   comparison between runs.  (benchmarks/sweep_parts.py splits it by output.)
3. `cpod sweep` on a grid of --big strides: wall time and the peak memory of the
   whole process tree (the sum of the processes' proportional set sizes, sampled
   every 20 ms from /proc), and the largest single process.
4. configs/table2.yaml end to end.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import multiprocessing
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
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from cpod.params import Params
from cpod.sim import codes
from cpod.sim.kernel import run_strides
from cpod.sim.options import StrideOptions, params_array
from cpod.sim.scipy_path import run_stride_scipy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_stride import feasible_table2_ics  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def pss_kib(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def tree(pid: int) -> list[int]:
    found, stack = [], [pid]
    while stack:
        p = stack.pop()
        found.append(p)
        with contextlib.suppress(OSError):
            stack.extend(int(c) for c in Path(f"/proc/{p}/task/{p}/children").read_text().split())
    return found


def run_measured(args: list[str]) -> tuple[float, float, float, str]:
    """Run a command; return (wall s, peak tree PSS MiB, peak single PSS MiB, stdout)."""
    peak = [0, 0]
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def sample() -> None:
        while proc.poll() is None:
            sizes = [pss_kib(p) for p in tree(proc.pid)]
            peak[0] = max(peak[0], sum(sizes))
            peak[1] = max(peak[1], max(sizes, default=0))
            time.sleep(0.02)

    sampler = threading.Thread(target=sample)
    sampler.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - start
    sampler.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{err}")
    return wall, peak[0] / 1024, peak[1] / 1024, out.strip()


def sweep(config: Path, out: Path, workers: int) -> list[str]:
    return [
        sys.executable,
        "-m",
        "cpod",
        "sweep",
        str(config),
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--quiet",
        "--force",
    ]


def _config_inputs(config_path: Path):
    from cpod.sweep.config import load_config
    from cpod.sweep.points import expand_inputs
    from cpod.sweep.runner import stride_options

    config = load_config(config_path)
    inputs = expand_inputs(config)
    return config, inputs, stride_options(config).as_array()


def _bare_kernel(inputs: np.ndarray, opts: np.ndarray) -> None:
    ics = np.ascontiguousarray(inputs[:, :3])
    params = np.ascontiguousarray(inputs[:, 3:])
    run_strides(ics, params, opts, np.empty((len(inputs), codes.N_OUT)))


def _bare_worker(inputs, opts, ready, go, done) -> None:
    ready.put(0)
    go.wait()
    c0 = time.process_time()
    _bare_kernel(inputs, opts)
    done.put((time.perf_counter(), time.process_time() - c0))


def bare_kernel_run(inputs: np.ndarray, opts: np.ndarray, processes: int) -> tuple[float, float]:
    """(wall s, CPU s) of the strides through the kernel's batch loop: here on one
    core, or split into ``processes`` contiguous parts run at once by forked copies
    of this process (the kernel loaded), which is what the machine itself gives
    for that many cores: two busy cores each run slower than one alone."""
    if processes == 1:
        t0, c0 = time.perf_counter(), time.process_time()
        _bare_kernel(inputs, opts)
        return time.perf_counter() - t0, time.process_time() - c0
    ctx = multiprocessing.get_context("fork")
    ready, done, go = ctx.Queue(), ctx.Queue(), ctx.Event()
    procs = [
        ctx.Process(target=_bare_worker, args=(part, opts, ready, go, done))
        for part in np.array_split(inputs, processes)
    ]
    for proc in procs:
        proc.start()
    for _ in procs:
        ready.get()
    t0 = time.perf_counter()
    go.set()
    ends = [done.get() for _ in procs]
    for proc in procs:
        proc.join()
    return max(end for end, _ in ends) - t0, sum(cpu for _, cpu in ends)


def sweep_run(
    config, out: Path, workers: int, chunk_size: int | None = None, executor: str = "thread"
) -> tuple:
    """(wall s until it returns, CPU s of this process and its workers, once they
    have exited, the strides' CPU s in the kernel, the CPU s the hypervisor took
    meanwhile from the workers' cores, its steal time) of run_sweep in this process:
    the machinery, no interpreter start-up.  Into ``out`` as a new folder, removed
    afterwards (untimed: a sweep's cost is not removing the last run's results)."""
    from cpod.sweep.executors import wait_for_closing_pools
    from cpod.sweep.runner import DEFAULT_CHUNK_SIZE, run_sweep

    size = DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    shutil.rmtree(out, ignore_errors=True)
    stolen = steal_per_core()
    t0, c0 = time.perf_counter(), time.process_time()
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    report = run_sweep(config, out, workers=workers, executor=executor, chunk_size=size, quiet=True)
    wall = time.perf_counter() - t0
    # (a core with nothing to run accrues next to no steal time: that of the busiest
    # cores, as many as there are workers, is the workers')
    stolen = float(sum(sorted(np.subtract(steal_per_core(), stolen), reverse=True)[:workers]))
    wait_for_closing_pools()  # (the workers' CPU time counts once they are reaped)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - c0
    cpu += (children.ru_utime - children0.ru_utime) + (children.ru_stime - children0.ru_stime)
    shutil.rmtree(out)
    return wall, cpu, report.kernel_cpu, stolen


def steal_per_core() -> list[float]:
    """Per core of this virtual machine, the time the hypervisor has run something
    else on it since it booted (/proc/stat's steal time, in 1/100 s, so to 10 ms),
    which no thread's CPU time counts where the kernel accounts steal time apart
    (CONFIG_PARAVIRT_TIME_ACCOUNTING, as here); zeros where there is no such count."""
    try:
        with open("/proc/stat") as stat:
            lines = [line.split() for line in stat if re.match(r"cpu\d", line)]
        return [int(fields[8]) / os.sysconf("SC_CLK_TCK") for fields in lines]
    except (OSError, IndexError, ValueError):
        return [0.0] * (os.cpu_count() or 1)


class Interleaved(NamedTuple):
    """Runs of the bare kernel and of variants of the sweep, interleaved."""

    bare: list[tuple[float, float]]  # (wall s, CPU s), repeat + 1 runs
    runs: dict  # variant -> [(wall s, CPU s, kernel CPU s, steal s)], repeat runs each
    workers: int

    def best(self, key=None) -> tuple[float, float]:
        """The least wall time and the least CPU time of the bare kernel (or ``key``)."""
        runs = self.bare if key is None else self.runs[key]
        return min(run[0] for run in runs), min(run[1] for run in runs)

    def paired(self, key, what: int = 0, against: int | None = None) -> list[float]:
        """Each run of ``key`` over the mean of the bare kernel runs just before and
        just after it: wall time (``what`` 0), CPU time (1) or kernel CPU time (2),
        against the bare runs' wall (0) or CPU time (1; ``against`` defaults to
        ``what``).  A slow spell of the shared machine that spans the three runs
        cancels, and so does a drift."""
        bare, against = self.bare, what if against is None else against
        return [
            run[what] / (0.5 * (bare[i][against] + bare[i + 1][against]))
            for i, run in enumerate(self.runs[key])
        ]

    def in_run(self, key, without_steal: bool = False) -> list[float]:
        """Each run of ``key``: the workers' time (wall time x workers) over the CPU
        time its strides took in the kernel, measured in the same run: a machine
        that runs slower for a while slows both alike.  ``without_steal``: less the
        time the hypervisor took the workers' cores away, which no thread's CPU
        time counts (on a shared virtual machine, several per cent in some runs)."""
        return [
            (run[0] * self.workers - (run[3] if without_steal else 0.0)) / run[2]
            for run in self.runs[key]
        ]


def interleave(bare: Callable, variants: dict, repeat: int, workers: int) -> Interleaved:
    """bare(), then each variant, ``repeat`` times, and bare() once more: B V.. B V.. B."""
    found = Interleaved([bare()], {key: [] for key in variants}, workers)
    for _ in range(repeat):
        for key, run in variants.items():
            found.runs[key].append(run())
        found.bare.append(bare())
    return found


def median_interval(ratios: list[float], level: float = 0.95) -> tuple[float, float]:
    """A bootstrap confidence interval of the median of ``ratios`` (percentile
    method, a fixed seed: the same runs give the same interval).  Of a handful of
    runs it is little more than their range."""
    rng = np.random.default_rng(0)
    values = np.asarray(ratios)
    medians = np.median(rng.choice(values, (4000, len(values))), axis=1)
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(medians, [tail, 100 - tail])
    return float(low), float(high)


def _percent(ratio: float) -> str:
    return f"{100 * (ratio - 1):+.1f}"


def overhead_line(found: Interleaved, key, label: str) -> str:
    """Two lines, in %: against the bare kernel's runs, best against best, median
    against median, and the paired runs' median (with its 95 % interval) and
    quartiles; then the in-run accounting, and the kernel's own CPU time against the
    bare kernel's."""
    (bare_wall, bare_cpu), (wall, cpu) = found.best(), found.best(key)
    bare_median = statistics.median(run[0] for run in found.bare)
    median_wall = statistics.median(run[0] for run in found.runs[key])
    paired = found.paired(key)
    q1, median, q3 = statistics.quantiles(paired, n=4)
    low, high = median_interval(paired)
    cpu_median = statistics.median(found.paired(key, 1))
    in_run = found.in_run(key)
    r1, r_median, r3 = statistics.quantiles(in_run, n=4)
    r_low, r_high = median_interval(in_run)
    unstolen = found.in_run(key, without_steal=True)
    u_low, u_high = median_interval(unstolen)
    # (whether the sweep slows the kernel itself, which in_run would not show)
    kernel = statistics.median(found.paired(key, 2, against=1))
    return (
        f"  {label}: best {wall:.2f} s against {bare_wall:.2f} s "
        f"({_percent(wall / bare_wall)} %), "
        f"{cpu:.2f} CPU s against {bare_cpu:.2f} ({_percent(cpu / bare_cpu)} %); "
        f"medians {median_wall:.2f} s against {bare_median:.2f} s "
        f"({_percent(median_wall / bare_median)} %); "
        f"paired runs ({len(paired)}): median {_percent(median)} % "
        f"(95 % interval {_percent(low)} to {_percent(high)}; "
        f"quartiles {_percent(q1)}, {_percent(q3)}), CPU {_percent(cpu_median)} %\n"
        f"    in each run, wall time x {found.workers} worker(s) against the strides' CPU "
        f"time in the kernel: median {_percent(r_median)} % (95 % interval "
        f"{_percent(r_low)} to {_percent(r_high)}; quartiles {_percent(r1)}, "
        f"{_percent(r3)}); less the hypervisor's steal time: median "
        f"{_percent(statistics.median(unstolen))} % (95 % interval {_percent(u_low)} to "
        f"{_percent(u_high)}); that kernel time against the bare kernel's CPU time: "
        f"{_percent(kernel)} %"
    )


EXECUTORS = ("thread", "process")  # on this machine; dask's costs are its own


def compare(config_path: Path, out: Path, workers: int, repeat: int) -> dict:
    """Bare kernel and run_sweep on 1 and ``workers`` cores, on worker threads (the
    default) and processes, each interleaved with the bare kernel on as many cores
    ``repeat`` times (so that a slow spell of the shared machine hits both alike)."""
    config, inputs, opts = _config_inputs(config_path)
    _bare_kernel(inputs[:2], opts)
    found = {}
    for w in sorted({1, workers}):
        for executor in EXECUTORS:
            sweep_run(config, out / "sweep", w, executor=executor)  # (all loaded)
        found[w] = interleave(
            lambda w=w: bare_kernel_run(inputs, opts, w),
            {
                e: lambda w=w, e=e: sweep_run(config, out / "sweep", w, executor=e)
                for e in EXECUTORS
            },
            repeat,
            w,
        )
    return {"n": len(inputs), "found": found}


def chunk_sizes(
    config_path: Path, out: Path, workers: int, sizes: list[int], repeat: int, executor: str
):
    """run_sweep with ``workers`` workers and each chunk size, interleaved with the
    bare kernel on as many cores ``repeat`` times."""
    config, inputs, opts = _config_inputs(config_path)
    _bare_kernel(inputs[:2], opts)
    sweep_run(config, out, workers, executor=executor)
    return interleave(
        lambda: bare_kernel_run(inputs, opts, workers),
        {size: lambda size=size: sweep_run(config, out, workers, size, executor) for size in sizes},
        repeat,
        workers,
    )


def output_costs(config_path: Path, tmp: Path, repeat: int) -> dict[str, float]:
    """CPU seconds per 100,000 rows of each step the results go through, on one core,
    for the config's rows in default-size chunks: what a sweep adds to the kernel's
    own cost."""
    import io
    import pickle

    import pyarrow.csv as pa_csv

    from cpod.sweep.runner import DEFAULT_CHUNK_SIZE, stride_options
    from cpod.sweep.storage import CSV, ChunkStore, unfinished_path
    from cpod.sweep.table import SCHEMA, row_labels, strides_csv, strides_table
    from cpod.sweep.table_files import CsvPiece, CsvText, TableWriter
    from cpod.sweep.worker import simulate_chunk

    config, inputs, opts = _config_inputs(config_path)
    rows = simulate_chunk(0, inputs, opts, "fast").rows
    options = stride_options(config)
    size = DEFAULT_CHUNK_SIZE
    starts = range(0, len(rows), size)
    chunks = [rows[a : a + size] for a in starts]
    csv_of = [bytes(strides_csv(c, options)) for c in chunks]
    store = ChunkStore(tmp / "costs")
    store.start({})
    table = strides_table(rows, options).cast(SCHEMA)

    def arrow_csv() -> None:
        pa_csv.write_csv(table, io.BytesIO(), pa_csv.WriteOptions(quoting_style="needed"))

    def csv_files() -> list[Path]:  # names for the CSV lines of each chunk
        ends = [a + len(c) for a, c in zip(starts, chunks, strict=True)]
        return [unfinished_path(store.dir, "csv", a, b) for a, b in zip(starts, ends, strict=True)]

    def write_csv_files(paths: list[Path]) -> list[CsvPiece]:  # as the workers write them
        pieces = []
        for path, text in zip(paths, csv_of, strict=True):
            with open(path, "wb") as handle:
                handle.write(text)
            pieces.append(CsvPiece(path, zlib.crc32(text)))
        return pieces

    def tables(from_files: list[CsvPiece]) -> None:  # the parent's writer
        writer = TableWriter(tmp / "costs", options)
        for a, c, piece in zip(starts, chunks, from_files, strict=True):
            writer.feed(store.load(a, a + len(c)), piece)
        writer.finish()

    def tables_from_threads(texts: list[CsvText]) -> None:
        writer = TableWriter(tmp / "costs", options)
        for c, text in zip(chunks, texts, strict=True):
            writer.feed(c, text)
        writer.finish()

    steps = {
        "CSV text, cpod's writer (in the workers)": (
            None,
            lambda _: [strides_csv(c, options) for c in chunks],
        ),
        "CSV text, Arrow's writer (for comparison)": (None, lambda _: arrow_csv()),
        "CSV text written to a file, with its CRC-32 (in worker processes)": (
            csv_files,
            write_csv_files,
        ),
        "  of which its CRC-32": (None, lambda _: [zlib.crc32(text) for text in csv_of]),
        "chunk files saved (in the workers)": (
            None,
            lambda _: [store.save(a, c) for a, c in zip(starts, chunks, strict=True)],
        ),
        "labels (the string columns; workers and parent)": (
            None,
            lambda _: [row_labels(c, options) for c in chunks],
        ),
        "parent's writer, from worker threads: CSV lines written, Parquet (+ its CRC-32)": (
            lambda: [CsvText(text, zlib.crc32(text)) for text in csv_of],
            tables_from_threads,
        ),
        "parent's writer, from worker processes: chunks mapped, CSV lines copied, Parquet": (
            lambda: write_csv_files(csv_files()),
            tables,
        ),
        "rows and CSV text pickled and unpickled (dask only)": (
            None,
            lambda _: [
                pickle.loads(pickle.dumps(pair, protocol=5))
                for pair in zip(chunks, csv_of, strict=True)
            ],
        ),
    }
    costs = {}
    for name, (prepare, step) in steps.items():
        best = math.inf
        for _ in range(repeat):
            given = prepare() if prepare else None
            c0 = time.process_time()
            step(given)
            best = min(best, time.process_time() - c0)
        costs[name] = best * 100_000 / len(rows)
    store.remove()
    (tmp / "costs" / CSV).unlink(missing_ok=True)
    return costs


def sample_config(path: Path, n: int, height: tuple[float, float]) -> Path:
    path.write_text(
        yaml.safe_dump(
            {
                "name": path.stem,
                "sample": {
                    "method": "random",
                    "n": n,
                    "seed": 0,
                    "ranges": {
                        "height": {"start": height[0], "stop": height[1], "scale": "r0"},
                        "speed": {"start": -10, "stop": 10, "scale": "r0"},
                        "angle": [-45, 45],
                    },
                },
            }
        )
    )
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--big", type=int, default=1_000_000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--scipy-n", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--chunk-sizes",
        help="only compare these chunk sizes (comma-separated) on the all-simulated strides",
    )
    parser.add_argument(
        "--executor", choices=EXECUTORS, default="thread", help="with --chunk-sizes"
    )
    args = parser.parse_args()
    if args.repeat < 2:
        parser.error("--repeat must be at least 2 (for the quartiles)")
    if args.chunk_sizes:
        sizes = [int(size) for size in args.chunk_sizes.split(",")]
        with tempfile.TemporaryDirectory() as tmp:
            config = sample_config(Path(tmp) / "s.yaml", args.n, (2.0, 2.6))
            found = chunk_sizes(
                config, Path(tmp) / "o", args.workers, sizes, args.repeat, args.executor
            )
        print(
            f"{args.n:,} random strides, all simulated, {args.workers} worker "
            f"{args.executor}(s), against the bare kernel on {args.workers} cores:"
        )
        for size in sizes:
            print(overhead_line(found, size, f"chunks of {size}"))
        return

    params = Params()
    ics = feasible_table2_ics(args.scipy_n, 0, params.r0)
    opts = StrideOptions().as_array()
    row = np.empty(codes.N_OUT)
    t0 = time.perf_counter()
    for h, v, a in ics:
        run_stride_scipy(h, v, a, 0.0, params_array(params), opts, row)
    scipy_rate = len(ics) / (time.perf_counter() - t0)

    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; scipy path on {len(ics)} feasible Table 2 strides: "
        f"{scipy_rate:,.0f} strides/s"
    )
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        domains = {
            "all simulated (apex 2.0-2.6 r0, speed +-10 r0/s, angle +-45 deg)": (2.0, 2.6),
            "the Table 2 domain (most strides infeasible, rejected at once)": (1.0, 2.0),
        }
        for label, height in domains.items():
            config = sample_config(tmp / f"s{height[0]}.yaml", args.n, height)
            found = compare(config, tmp, args.workers, args.repeat)
            costs = output_costs(config, tmp, args.repeat)
            n = found["n"]
            t1 = found["found"][1].best()[0]
            print(f"{n:,} random strides, {label}:")
            print(f"  bare kernel, 1 core: {t1:.2f} s = {n / t1:,.0f} strides/s")
            print("  run_sweep against the bare kernel on as many cores:")
            for w, runs in found["found"].items():
                for executor in EXECUTORS:
                    wall = runs.best(executor)[0]
                    label = f"{w} worker {executor}(s), {n / wall:,.0f} strides/s"
                    print(overhead_line(runs, executor, label))
            print("  CPU seconds per 100,000 rows, one core, of each step the results take:")
            for step, seconds in costs.items():
                print(f"    {step}: {seconds:.3f}")
            wall, _, _, _ = run_measured(sweep(config, tmp / "cmd", args.workers))
            print(
                f"  `cpod sweep` command, {args.workers} workers, with interpreter start-up "
                f"and imports: {wall:.2f} s = {n / wall:,.0f} strides/s "
                f"({n / wall / scipy_rate:.0f}x the scipy path on one core)"
            )
        if args.big < 1:
            return
        side = round(args.big ** (1 / 3))
        grid = tmp / "big.yaml"
        grid.write_text(
            yaml.safe_dump(
                {
                    "name": "big",
                    "grid": {
                        "height": {"start": 1.0, "stop": 2.0, "num": side, "scale": "r0"},
                        "speed": {"start": -10, "stop": 10, "num": side, "scale": "r0"},
                        "angle": {"start": -45, "stop": 45, "num": side},
                    },
                }
            )
        )
        wall, tree_mib, single_mib, _ = run_measured(sweep(grid, tmp / "big", args.workers))
        print(
            f"cpod sweep, {side**3:,} strides (Table 2 grid {side}^3), {args.workers} "
            f"workers: {wall:.1f} s; peak memory {tree_mib:.0f} MiB for the whole process "
            f"tree, {single_mib:.0f} MiB the largest process"
        )
        wall, _, _, summary = run_measured(
            sweep(ROOT / "configs" / "table2.yaml", tmp / "t2", args.workers)
        )
        print(
            f"configs/table2.yaml, {args.workers} workers: {wall:.1f} s end to end "
            f"({summary.split(' -> ')[0]})"
        )


if __name__ == "__main__":
    main()
