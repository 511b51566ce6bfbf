"""Strides per second of the compiled path and of the scipy cross-check path.

    python benchmarks/bench_stride.py [--n 1000] [--seed 0] [--damping 0.5] [--torque 0.02]

Both paths simulate the same n feasible initial conditions drawn uniformly from the
paper's Table 2 domain (height r0..2r0, speed -10..10 r0/s, angle -45..45 deg, apex
above touchdown), on one core.  The compiled path is timed after a warm-up call; a
second, fresh process then reports whether it loaded the kernel from numba's cache
(hits, misses) and how long its first stride took.  The full C-Pod (with --damping
and --torque) and the equivalent SLIP then run the same initial conditions on the
compiled path: their cost per stride and per integration step against the lossless
C-Pod's (their strides differ, so the cost per step separates the model's own cost
from the outcomes').
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np

from cpod import Params, SlipParams
from cpod.sim import codes
from cpod.sim.batch import stride_rows
from cpod.sim.options import StrideOptions

FRESH_PROCESS = """
import json, time
t0 = time.perf_counter()
from cpod import simulate_stride
from cpod.sim.kernel import run_stride
simulate_stride(0.36, 0.7, 35.0)
first = time.perf_counter() - t0
s = run_stride.stats
print(json.dumps({"hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values()),
                  "first_stride_s": first}))
"""


def feasible_table2_ics(n: int, seed: int, r0: float) -> np.ndarray:
    """n initial conditions from the Table 2 domain whose apex is above touchdown."""
    rng = np.random.default_rng(seed)
    rows = []
    while len(rows) < n:
        h = rng.uniform(r0, 2 * r0)
        v = rng.uniform(-10 * r0, 10 * r0)
        a = rng.uniform(-45.0, 45.0)
        phi = math.radians(a)
        y_td = r0 * (1 + math.cos(phi)) if phi >= 0 else 2 * r0 * math.cos(phi)
        if h > y_td:
            rows.append((h, v, a))
    return np.array(rows)


def best_time(ics, table, options, repeat: int) -> tuple[float, np.ndarray]:
    """The shortest of ``repeat`` runs of the compiled path [s], and its rows."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = stride_rows(ics, table, options)
        times.append(time.perf_counter() - t0)
    return min(times), out


def other_models(ics, args, t_lossless: float, steps_lossless: float) -> list[str]:
    """Lines comparing the full C-Pod and SLIP with the lossless C-Pod."""
    lines = []
    models = (
        (f"full C-Pod (c {args.damping:g}, tau {args.torque:g})",
         Params(damping=args.damping, hip_torque=args.torque), "cpod"),
        ("SLIP (equivalent)", SlipParams(), "slip"),
    )  # fmt: skip
    for name, params, model in models:
        table = np.tile(params.record(), (len(ics), 1))
        options = StrideOptions(model=model)
        stride_rows(ics[:2], table[:2], options)  # load or compile
        t, out = best_time(ics, table, options, args.repeat)
        steps = float(out[:, codes.N_STEPS].sum())
        ok = np.mean(out[:, codes.STATUS] == codes.OK)
        lines.append(
            f"{name}: {len(ics) / t:,.0f} strides/s, {t / t_lossless:.2f}x the lossless "
            f"C-Pod's time per stride, {(t / steps) / (t_lossless / steps_lossless):.2f}x "
            f"per step; {100 * ok:.0f} % ok"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=5, help="timed runs of the fast path")
    parser.add_argument("--damping", type=float, default=0.5, help="full C-Pod's c [N s/m]")
    parser.add_argument("--torque", type=float, default=0.02, help="full C-Pod's tau [N m]")
    args = parser.parse_args()

    params = Params()
    ics = feasible_table2_ics(args.n, args.seed, params.r0)
    table = np.tile(params.record(), (len(ics), 1))
    options = StrideOptions()
    stride_rows(ics[:2], table[:2], options)  # load or compile

    t_fast, out_fast = best_time(ics, table, options, args.repeat)

    t0 = time.perf_counter()
    out_scipy = stride_rows(ics, table, StrideOptions(integrator="scipy"))
    t_scipy = time.perf_counter() - t0

    ok = (out_fast[:, codes.STATUS] == codes.OK) & (out_scipy[:, codes.STATUS] == codes.OK)
    same_status = np.mean(out_fast[:, codes.STATUS] == out_scipy[:, codes.STATUS])
    max_dpe = float(np.max(np.abs(out_fast[ok, codes.PE] - out_scipy[ok, codes.PE])))

    env = dict(os.environ)
    fresh = subprocess.run(
        [sys.executable, "-c", FRESH_PROCESS], capture_output=True, text=True, check=True, env=env
    )
    cache = json.loads(fresh.stdout.strip().splitlines()[-1])

    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {len(ics)} feasible Table 2 initial conditions, "
        f"seed {args.seed}; rtol 1e-10, atol 1e-12; one core"
    )
    print(f"{'path':<10}{'strides/s':>14}{'s per 1000':>14}")
    print(f"{'fast':<10}{len(ics) / t_fast:>14,.0f}{1000 * t_fast / len(ics):>14.4f}")
    print(f"{'scipy':<10}{len(ics) / t_scipy:>14,.0f}{1000 * t_scipy / len(ics):>14.4f}")
    print(f"speed-up fast/scipy: {t_scipy / t_fast:.0f}x")
    print(
        f"same status: {100 * same_status:.1f} %; max |PE fast - PE scipy| over "
        f"{int(ok.sum())} ok strides: {max_dpe:.2e} percentage points"
    )
    print(
        f"fresh process: cache hits {cache['hits']}, misses {cache['misses']}, "
        f"import + first stride {cache['first_stride_s']:.2f} s"
    )
    for line in other_models(ics, args, t_fast, float(out_fast[:, codes.N_STEPS].sum())):
        print(line)


if __name__ == "__main__":
    main()
