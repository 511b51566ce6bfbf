"""Runs of strides: a survival map of a million runs, and what chaining strides costs.

    python benchmarks/bench_run.py [--runs 1000000] [--strides 24] [--sample 5000]
        [--workers 2]

1. Throughput, on one core: --sample runs of up to --strides strides of the lossless
   C-Pod from apex states of the Table 2 domain (cpod.sim.run_kernel.run_runs), and
   then the very strides those runs attempted, each simulated on its own from its
   recorded apex and angle (cpod.sim.kernel.run_strides): the time per stride of
   each.  The target: runs within 10 % of single strides.
2. `cpod sweep` of a survival map of --runs runs (a grid of apex height x touchdown
   angle at 1.5 r0/s, run: {strides: --strides}) as a subprocess: wall time, the
   strides attempted per second, and the peak memory of its process tree (the sum of
   the processes' PSS, sampled every 20 ms).  The target: under 1 GB.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sweep import cpod_sweep, machine, run_measured  # noqa: E402

from cpod.gait.controllers import FixedAngle  # noqa: E402
from cpod.params import Params  # noqa: E402
from cpod.sim import codes, run_kernel  # noqa: E402
from cpod.sim.dop853 import new_workspace  # noqa: E402
from cpod.sim.kernel import run_strides  # noqa: E402
from cpod.sim.options import StrideOptions, params_array  # noqa: E402

TARGET_SLOWDOWN = 0.10
TARGET_MEMORY = 1e9  # bytes


def sample_apexes(n: int, seed: int, r0: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(1.5 * r0, 2.0 * r0, n), rng.uniform(0.0, 10 * r0, n),
         rng.uniform(10.0, 45.0, n)]
    )  # fmt: skip


def throughput(n: int, strides: int, repeat: int = 3) -> tuple[float, float, int]:
    """(s per stride in runs, s per stride alone, strides attempted)."""
    p = params_array(Params())
    opts = StrideOptions().as_array()
    controller = FixedAngle().as_array()
    ics = sample_apexes(n, 1, Params().r0)
    table = np.tile(p, (n, 1))
    out = np.empty((n, codes.N_OUT))
    summary = np.empty((n, run_kernel.N_RUN))
    run_kernel.run_runs(ics[:2], table[:2], opts, controller, strides, out[:2], summary[:2])
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_kernel.run_runs(ics, table, opts, controller, strides, out, summary)
        times.append(time.perf_counter() - t0)
    t_runs = min(times)
    # the attempted strides' own apexes, from every run's rows
    rows = np.empty((strides, codes.N_OUT))
    apexes = []
    work = new_workspace()
    for i in range(n):
        one = np.empty(run_kernel.N_RUN)
        run_kernel.run_strides_of(*ics[i], strides, p, opts, controller, rows, one, work)
        attempted = int(one[run_kernel.RUN_N_OK]) + (one[run_kernel.RUN_STATUS] != codes.OK)
        h, v = ics[i, 0], ics[i, 1]
        for k in range(attempted):
            apexes.append((h, v, ics[i, 2]))
            h, v = rows[k, codes.APEX_HEIGHT_NEXT], rows[k, codes.APEX_SPEED_NEXT]
    single = np.array(apexes)
    out_single = np.empty((len(single), codes.N_OUT))
    params = np.tile(p, (len(single), 1))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_strides(single, params, opts, out_single)
        times.append(time.perf_counter() - t0)
    return t_runs / len(single), min(times) / len(single), len(single)


def survival_config(runs: int, strides: int) -> dict:
    """A grid of about ``runs`` apexes (height x angle) at 1.5 m/s."""
    side = math.isqrt(runs)
    grid = {
        "height": {"start": 1.5, "stop": 2.0, "num": side, "scale": "r0"},
        "speed": [1.5],
        "angle": {"start": 10.0, "stop": 45.0, "num": runs // side},
    }
    return {"name": "bench-survival", "run": {"strides": strides}, "grid": grid}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1_000_000)
    parser.add_argument("--strides", type=int, default=24)
    parser.add_argument("--sample", type=int, default=5_000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(machine())

    per_run, per_single, attempted = throughput(args.sample, args.strides)
    slower = per_run / per_single - 1.0
    verdict = "within" if slower <= TARGET_SLOWDOWN else "ABOVE"
    print(
        f"throughput, one core: {args.sample:,} runs of up to {args.strides} strides "
        f"attempted {attempted:,} strides; {1e6 * per_run:.1f} us per stride in runs, "
        f"{1e6 * per_single:.1f} us alone: {100 * slower:+.1f} % -> {verdict} the "
        f"{100 * TARGET_SLOWDOWN:.0f} % target"
    )

    config = survival_config(args.runs, args.strides)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "survival.yaml"
        path.write_text(yaml.safe_dump(config, sort_keys=False))
        n = config["grid"]["height"]["num"] * config["grid"]["angle"]["num"]
        wall, peak, line = run_measured(cpod_sweep(path, Path(tmp) / "out", args.workers))
        table = pd.read_parquet(Path(tmp) / "out" / "strides.parquet",
                                columns=["n_ok", "final_status"])  # fmt: skip
    strides_done = int(table.n_ok.sum() + (table.final_status != "ok").sum())
    survived = int((table.n_ok == args.strides).sum())
    mem = "within" if peak * 2**20 < TARGET_MEMORY else "ABOVE"
    print(
        f"cpod sweep of a survival map, {n:,} runs of up to {args.strides} strides, "
        f"{args.workers} workers: {wall:.1f} s, {strides_done:,} strides attempted "
        f"({strides_done / wall:,.0f} per second), {survived:,} runs survived every "
        f"stride; peak memory {peak:.0f} MiB -> {mem} the 1 GB target"
    )
    print(f"  {line}")


if __name__ == "__main__":
    main()
