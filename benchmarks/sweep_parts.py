"""Where a sweep's overhead goes: the same sweep with parts of its output left out.

    python benchmarks/sweep_parts.py [--n 100000] [--workers 2] [--repeat 8]

An ablation, for measurement only: run_sweep on the all-simulated random strides of
bench_sweep.py, as it is, with the strides.csv text left out (the workers encode no
lines), with the Parquet row groups left out (nothing encoded), and with both, the
variants taking turns --repeat times.  For each, the in-run accounting of
bench_sweep.py: the workers' time (wall time x workers, less the hypervisor's steal
time) against the CPU time the strides took in the kernel in that same run, which
a slow spell of the shared machine changes far less than a comparison between
runs.  The workers are threads of this process (the default executor), so they
see what is left out.
The files these runs leave, in a temporary folder, are not results.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sweep import _percent, median_interval, sample_config, sweep_run  # noqa: E402

VARIANTS = {
    "the sweep as it is": (),
    "without the strides.csv text": ("csv",),
    "without the Parquet row groups": ("parquet",),
    "without either": ("csv", "parquet"),
}


@contextmanager
def left_out(parts: tuple[str, ...]) -> Iterator[None]:
    """While it lasts, the sweep leaves these parts of its output out (its worker
    threads see that, and so do workers forked meanwhile)."""
    from cpod.sweep import table_files, worker

    real_row_group = table_files.TableWriter._write_row_group
    # (the CSV text is encoded by the workers, or by the parent when it has a core
    # to itself: both are left out)
    real_csv = {module: module.strides_csv for module in (worker, table_files)}

    def no_lines(rows, options, labels=None) -> bytes:
        return b""

    def no_row_group(self) -> None:  # (nor status counts: the manifest has none)
        self._held = 0

    try:
        if "csv" in parts:
            for module in real_csv:
                module.strides_csv = no_lines
        if "parquet" in parts:
            table_files.TableWriter._write_row_group = no_row_group
        yield
    finally:
        for module, real in real_csv.items():
            module.strides_csv = real
        table_files.TableWriter._write_row_group = real_row_group


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--repeat", type=int, default=8)
    args = parser.parse_args()
    from cpod.sweep.config import load_config

    if args.repeat < 2:
        parser.error("--repeat must be at least 2 (for the quartiles)")
    found: dict[str, list[float]] = {name: [] for name in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        config = load_config(sample_config(Path(tmp) / "s.yaml", args.n, (2.0, 2.6)))
        out = Path(tmp) / "o"
        sweep_run(config, out, args.workers)  # (the kernel loaded, the folder made)
        for _ in range(args.repeat):
            for name, parts in VARIANTS.items():
                with left_out(parts):
                    wall, _, kernel_cpu, stolen = sweep_run(config, out, args.workers)
                found[name].append((wall * args.workers - stolen) / kernel_cpu)
    print(
        f"{args.n:,} random strides, all simulated, {args.workers} worker threads: wall "
        f"time x workers, less the hypervisor's steal time, against the strides' CPU "
        f"time in the kernel, in each run "
        f"({args.repeat} runs each, taking turns):"
    )
    full = statistics.median(found["the sweep as it is"])
    for name, ratios in found.items():
        q1, median, q3 = statistics.quantiles(ratios, n=4)
        low, high = median_interval(ratios)
        left = f"; the part left out: {100 * (full - median):.1f} points" if VARIANTS[name] else ""
        print(
            f"  {name}: median {_percent(median)} % (95 % interval {_percent(low)} to "
            f"{_percent(high)}; quartiles {_percent(q1)}, {_percent(q3)}; least "
            f"{_percent(min(ratios))})"
            f"{left}"
        )


if __name__ == "__main__":
    main()
