"""Runs of strides: what chaining strides costs, and a survival map whose runs survive.

    python benchmarks/bench_run.py [--side 200] [--workers 2] [--strides 24]
        [--sample 5000]

1. Throughput, on one core: --sample runs of up to --strides strides of the lossless
   C-Pod from apex states of the Table 2 domain (cpod.sim.batch.run_rows), and
   then the very strides those runs attempted, each simulated on its own from its
   recorded apex and angle (cpod.sim.batch.stride_rows): the time per stride of
   each.  The target: runs within 10 % of single strides.
2. `cpod sweep` of the survival map of configs/survival-cpod-raibert.yaml (the full
   C-Pod under Raibert's speed control, runs of 24 strides from a grid of apex height
   x speed) with --side x --side runs (200 x 200: 40,000 runs, most of which last all
   24 strides), as a subprocess on --workers workers: runs/s and strides/s (over the
   sweep's own wall time, from its manifest), strides attempted per run, the share of
   runs that survive, the time a million such runs would take at that rate, and the
   peak memory of the process tree (the sum of the processes' PSS, sampled every
   20 ms).  The target: under 1 GB.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sweep import cpod_sweep, machine, run_measured  # noqa: E402

from cpod import Params  # noqa: E402
from cpod.gait.controllers import FixedAngle  # noqa: E402
from cpod.models.cpod import KERNEL  # noqa: E402
from cpod.sim import codes, run_kernel  # noqa: E402
from cpod.sim.batch import run_rows, stride_rows  # noqa: E402
from cpod.sim.options import StrideOptions  # noqa: E402

SURVIVAL_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "survival-cpod-raibert.yaml"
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
    params = Params()
    options = StrideOptions()
    controller = FixedAngle().as_array()
    ics = sample_apexes(n, 1, params.r0)
    table = np.tile(params.record(), (n, 1))
    run_rows(ics[:2], table[:2], options, controller, strides)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run_rows(ics, table, options, controller, strides)
        times.append(time.perf_counter() - t0)
    t_runs = min(times)
    # the attempted strides' own apexes, from every run's rows
    rows = np.empty((strides, codes.N_OUT))
    apexes = []
    p, opts = params.record(), options.as_record()
    for i in range(n):
        one = np.empty(run_kernel.N_RUN)
        start = tuple(map(float, ics[i]))
        run_kernel.run_strides_of(KERNEL, start, strides, p, opts, controller, rows, one)
        attempted = int(one[run_kernel.RUN_N_OK]) + (one[run_kernel.RUN_STATUS] != codes.OK)
        h, v = ics[i, 0], ics[i, 1]
        for k in range(attempted):
            apexes.append((h, v, ics[i, 2]))
            h, v = rows[k, codes.APEX_HEIGHT_NEXT], rows[k, codes.APEX_SPEED_NEXT]
    single = np.array(apexes)
    singles = np.tile(params.record(), (len(single), 1))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        stride_rows(single, singles, options)
        times.append(time.perf_counter() - t0)
    return t_runs / len(single), min(times) / len(single), len(single)


def survival_config(side: int) -> dict:
    """configs/survival-cpod-raibert.yaml with its height and speed axes at ``side``
    points each (the full C-Pod under Raibert's speed control, 24-stride runs)."""
    config = yaml.safe_load(SURVIVAL_CONFIG.read_text())
    for axis in ("height", "speed"):
        config["grid"][axis]["num"] = side
    config["name"] = "bench-survival"
    return config


def survival_map(side: int, workers: int) -> list[str]:
    """`cpod sweep` of the survival map as a subprocess: the lines to print."""
    config = survival_config(side)
    with tempfile.TemporaryDirectory() as tmp:
        path, out = Path(tmp) / "survival.yaml", Path(tmp) / "out"
        path.write_text(yaml.safe_dump(config, sort_keys=False))
        wall, peak, line = run_measured(cpod_sweep(path, out, workers))
        own = json.loads((out / "manifest.json").read_text())["wall_time_last_run_s"]
        table = pd.read_parquet(out / "strides.parquet", columns=["n_ok", "final_status"])
    strides = config["run"]["strides"]
    runs = len(table)
    attempted = int(table.n_ok.sum() + (table.final_status != "ok").sum())
    survived = float((table.n_ok == strides).mean())
    mem = "within" if peak * 2**20 < TARGET_MEMORY else "ABOVE"
    return [
        f"cpod sweep of {SURVIVAL_CONFIG.name}'s grid at {side} x {side}: {runs:,} runs of "
        f"up to {strides} strides, {workers} workers",
        f"  {own:.1f} s in the sweep ({wall:.1f} s end to end, start-up included): "
        f"{runs / own:,.0f} runs/s, {attempted / own:,.0f} strides/s",
        f"  {attempted / runs:.2f} strides attempted per run; {100 * survived:.1f} % of the "
        f"runs survived all {strides}",
        f"  a million such runs: {1e6 / runs * own / 60:.1f} minutes at this rate",
        f"  peak memory (PSS of the process tree) {peak:.0f} MiB -> {mem} the 1 GB target",
        f"  {line}",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=200, help="survival map: side x side runs")
    parser.add_argument("--strides", type=int, default=24, help="throughput: strides per run")
    parser.add_argument("--sample", type=int, default=5_000, help="throughput: runs")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if min(args.side, args.strides, args.sample, args.workers) < 1:
        parser.error("--side, --strides, --sample and --workers must be >= 1")
    print(f"machine: {machine()}")

    per_run, per_single, attempted = throughput(args.sample, args.strides)
    slower = per_run / per_single - 1.0
    verdict = "within" if slower <= TARGET_SLOWDOWN else "ABOVE"
    print(
        f"throughput, one core: {args.sample:,} runs of up to {args.strides} strides "
        f"attempted {attempted:,} strides; {1e6 * per_run:.1f} us per stride in runs, "
        f"{1e6 * per_single:.1f} us alone: {100 * slower:+.1f} % -> {verdict} the "
        f"{100 * TARGET_SLOWDOWN:.0f} % target"
    )
    for line in survival_map(args.side, args.workers):
        print(line)


if __name__ == "__main__":
    main()
