"""Where a sweep's overhead goes: the same sweep with parts of its output left out.

    python benchmarks/sweep_parts.py [--n 100000] [--workers 2] [--repeat 5]

An ablation, for measurement only (the files these runs leave are not results):
run_sweep on bench_sweep.py's all-simulated random strides, on worker threads (which
see the parts patched out), as it is, without strides.csv (its writer does nothing),
without the Parquet row groups, without the chunk files (the workers' tables are
handed to the parent in memory), and without all three; the variants take turns
--repeat times.  For each, bench_sweep.py's in-run accounting (less the steal time
and other processes' CPU time), and its CPU figure, median (min to max).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_sweep import sample_config, spread, sweep_run  # noqa: E402

from cpod.sweep import chunks, runner, tables  # noqa: E402


@contextmanager
def _patched(module, name: str, value) -> Iterator[None]:
    real = getattr(module, name)
    setattr(module, name, value)
    try:
        yield
    finally:
        setattr(module, name, real)


def _left_out(part: str, stack: ExitStack) -> None:
    if part == "csv":
        stack.enter_context(_patched(tables.TableWriter, "_write_csv", lambda *a, **k: None))
    elif part == "parquet":

        def no_row_group(self, size: int) -> None:
            self._pending, self._held = [], 0

        stack.enter_context(_patched(tables.TableWriter, "_write_row_group", no_row_group))
    elif part == "chunk files":
        held: dict[str, object] = {}

        def keep(folder: Path, start: int, table, config_hash: str) -> Path:
            path = folder / f"in-memory-{start}"
            held[str(path)] = table
            return path

        for module in (chunks, runner):  # (wherever they are looked up)
            if hasattr(module, "save_chunk"):
                stack.enter_context(_patched(module, "save_chunk", keep))
            if hasattr(module, "read_chunk"):
                stack.enter_context(
                    _patched(module, "read_chunk", lambda p, _hash: held.pop(str(p)))
                )


VARIANTS = {
    "the sweep as it is": (),
    "without strides.csv": ("csv",),
    "without the Parquet row groups": ("parquet",),
    "without the chunk files": ("chunk files",),
    "without all three": ("csv", "parquet", "chunk files"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    found: dict[str, list[dict]] = {name: [] for name in VARIANTS}
    with tempfile.TemporaryDirectory() as tmp:
        config, out = sample_config(Path(tmp) / "sample.yaml", args.n), Path(tmp) / "out"
        sweep_run(config, out, args.workers, "thread")  # warm-up
        for _ in range(args.repeat):
            for name, parts in VARIANTS.items():
                with ExitStack() as stack:
                    for part in parts:
                        _left_out(part, stack)
                    found[name].append(sweep_run(config, out, args.workers, "thread"))
    print(
        f"{args.n:,} random strides, all simulated, {args.workers} worker threads, "
        f"{args.repeat} runs each, taking turns (median, min to max):"
    )
    full = statistics.median(run["less_others"] for run in found["the sweep as it is"])
    for name, runs in found.items():
        figure = [run["less_others"] for run in runs]
        part = f" (its part {100 * (full - statistics.median(figure)):.1f} points)"
        print(
            f"  {name}: wall x {args.workers} less steal and others' CPU / kernel CPU - 1 "
            f"{spread(figure)}{part if VARIANTS[name] else ''}; CPU / kernel CPU - 1 "
            f"{spread([run['cpu_overhead'] for run in runs])}"
        )


if __name__ == "__main__":
    main()
