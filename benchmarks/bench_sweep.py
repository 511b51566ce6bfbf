"""What the sweep machinery costs, and what a big sweep needs.

    python benchmarks/bench_sweep.py [--n 100000] [--big 1000000] [--workers 2]
    python benchmarks/bench_sweep.py --chunk-sizes 2000,8000,12000,20000 --repeat 6

1. The scipy path's strides per second on feasible Table 2 strides, for comparison.
2. For n random strides (a sample config), in two domains (one where every stride is
   simulated, and the Table 2 domain itself): the bare kernel on exactly the config's
   strides (cpod.sim.kernel.run_strides, kernel loaded), on one core and split over
   W processes at once; run_sweep on them in this process with 1 and W workers
   (chunks, executor, chunk files, result tables, manifest: the machinery), against
   the bare kernel on as many cores; wall and CPU seconds; then the `cpod sweep`
   command end to end.  The runs are interleaved --repeat times, best of each.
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
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from pathlib import Path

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


def sweep_run(config, out: Path, workers: int) -> tuple[float, float]:
    """(wall s, CPU s of this process and its workers) of run_sweep in this process:
    the machinery, no interpreter start-up."""
    from cpod.sweep.runner import run_sweep

    t0, c0 = time.perf_counter(), time.process_time()
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    run_sweep(config, out, workers=workers, force=True, quiet=True)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - c0
    cpu += (children.ru_utime - children0.ru_utime) + (children.ru_stime - children0.ru_stime)
    return time.perf_counter() - t0, cpu


def compare(config_path: Path, out: Path, workers: int, repeat: int) -> dict:
    """Bare kernel and run_sweep, on 1 and ``workers`` cores, interleaved ``repeat``
    times (so that a slow spell of the shared machine hits all alike); the best wall
    time and the least CPU time of each, and the median over the repetitions of
    run_sweep's wall time over the bare kernel's just before it ("paired")."""
    config, inputs, opts = _config_inputs(config_path)
    _bare_kernel(inputs[:2], opts)
    counts = sorted({1, workers})
    best: dict = {}
    ratios: dict = {w: [] for w in counts}
    for _ in range(repeat):
        for w in counts:
            walls = {}
            for what, run in (
                ("bare", lambda w=w: bare_kernel_run(inputs, opts, w)),
                ("sweep", lambda w=w: sweep_run(config, out / f"w{w}", w)),
            ):
                wall, cpu = run()
                walls[what] = wall
                old = best.get((what, w), (math.inf, math.inf))
                best[(what, w)] = (min(old[0], wall), min(old[1], cpu))
            ratios[w].append(walls["sweep"] / walls["bare"])
    paired = {w: statistics.median(r) for w, r in ratios.items()}
    return {"n": len(inputs), "counts": counts, "best": best, "paired": paired}


def chunk_sizes(config_path: Path, out: Path, workers: int, sizes: list[int], repeat: int):
    """run_sweep with ``workers`` workers and each chunk size, interleaved with the
    bare kernel on as many cores ``repeat`` times; (best wall s, best CPU s) of each
    ("bare" and each size)."""
    from cpod.sweep.runner import run_sweep

    config, inputs, opts = _config_inputs(config_path)
    _bare_kernel(inputs[:2], opts)
    found: dict = {"bare": []} | {size: [] for size in sizes}
    for _ in range(repeat):
        for size in sizes:
            found["bare"].append(bare_kernel_run(inputs, opts, workers))
            t0, c0 = time.perf_counter(), time.process_time()
            children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            run_sweep(config, out, workers=workers, chunk_size=size, force=True, quiet=True)
            children = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = time.process_time() - c0 + (children.ru_utime - children0.ru_utime)
            cpu += children.ru_stime - children0.ru_stime
            found[size].append((time.perf_counter() - t0, cpu))
    bare = found["bare"]
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in found.items()}
    paired = {  # each sweep over the bare kernel run just before it
        size: statistics.median(
            found[size][i][0] / bare[i * len(sizes) + j][0] for i in range(repeat)
        )
        for j, size in enumerate(sizes)
    }
    return best, paired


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
    from cpod.sweep.table_files import CsvPiece, TableWriter
    from cpod.sweep.worker import simulate_chunk

    config, inputs, opts = _config_inputs(config_path)
    _, rows = simulate_chunk(0, inputs, opts, "fast")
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

    steps = {
        "CSV text, cpod's writer (in the workers)": (
            None,
            lambda _: [strides_csv(c, options) for c in chunks],
        ),
        "CSV text, Arrow's writer (for comparison)": (None, lambda _: arrow_csv()),
        "CSV text written to a file, with its CRC-32 (in the workers)": (
            csv_files,
            write_csv_files,
        ),
        "chunk files saved (in the workers)": (
            None,
            lambda _: [store.save(a, c) for a, c in zip(starts, chunks, strict=True)],
        ),
        "labels (the string columns; workers and parent)": (
            None,
            lambda _: [row_labels(c, options) for c in chunks],
        ),
        "parent's writer: chunks mapped, CSV lines copied, Parquet (+ its CRC-32)": (
            lambda: write_csv_files(csv_files()),
            tables,
        ),
        "  of which CRC-32 of the CSV (in the workers)": (
            None,
            lambda _: [zlib.crc32(text) for text in csv_of],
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
    args = parser.parse_args()
    if args.chunk_sizes:
        sizes = [int(size) for size in args.chunk_sizes.split(",")]
        with tempfile.TemporaryDirectory() as tmp:
            config = sample_config(Path(tmp) / "s.yaml", args.n, (2.0, 2.6))
            best, paired = chunk_sizes(config, Path(tmp) / "o", args.workers, sizes, args.repeat)
        print(f"{args.n:,} random strides, all simulated, {args.workers} workers:")
        wall, cpu = best.pop("bare")
        print(f"  bare kernel on {args.workers} cores: {wall:.2f} s, {cpu:.2f} CPU s (best)")
        for size, (w, c) in best.items():
            print(
                f"  chunks of {size}: best {w:.2f} s ({100 * (w / wall - 1):+.1f} %), "
                f"{c:.2f} CPU s ({100 * (c / cpu - 1):+.1f} %); paired runs, median of "
                f"{args.repeat}: {100 * (paired[size] - 1):+.1f} %"
            )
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
            n, best = found["n"], found["best"]
            t1 = best[("bare", 1)][0]
            print(f"{n:,} random strides, {label}:")
            print(f"  bare kernel, 1 core: {t1:.2f} s = {n / t1:,.0f} strides/s")
            for w in found["counts"]:
                bare, (wall, cpu) = best[("bare", w)], best[("sweep", w)]
                print(
                    f"  run_sweep, {w} worker(s): {wall:.2f} s = {n / wall:,.0f} strides/s; "
                    f"overhead against the bare kernel on {w} core(s) ({bare[0]:.2f} s): "
                    f"{100 * (wall / bare[0] - 1):+.1f} %"
                    + (
                        f", against 1 core's time / {w}: {100 * (wall * w / t1 - 1):+.1f} %"
                        if w > 1
                        else ""
                    )  # fmt: skip
                )
                print(
                    f"    paired runs (run_sweep / the bare kernel run just before it), "
                    f"median of {args.repeat}: {100 * (found['paired'][w] - 1):+.1f} %"
                )
                print(
                    f"    CPU seconds of all processes: bare kernel {bare[1]:.2f}, "
                    f"run_sweep {cpu:.2f} ({100 * (cpu / bare[1] - 1):+.1f} %)"
                )
            print("  CPU seconds per 100,000 rows, one core, of each step the results take:")
            for step, seconds in costs.items():
                print(f"    {step}: {seconds:.3f}")
            wall, _, _, _ = run_measured(sweep(config, tmp / "cmd", args.workers))
            print(
                f"  `cpod sweep` command, {args.workers} workers, with interpreter start-up "
                f"and imports: {wall:.2f} s = {n / wall:,.0f} strides/s "
                f"({n / wall / scipy_rate:.0f}x the scipy path on one core)"
            )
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
