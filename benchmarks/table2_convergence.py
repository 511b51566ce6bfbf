"""How the Table 2 means depend on the grid: configs/table2.yaml and finer grids.

    python benchmarks/table2_convergence.py [--config configs/table2.yaml] [--levels 3]

Each level halves the spacing of every axis of the config's grid (num -> 2 num - 1,
so the points nest) and prints the mean PE of each stride group over the ok strides,
and the change of the overall mean from the previous level.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cpod.models import cpod as cpod_model
from cpod.sim import codes
from cpod.sim.batch import stride_rows
from cpod.sweep.config import load_config, parse_config, stride_options
from cpod.sweep.initial_conditions import expand_inputs

ROOT = Path(__file__).resolve().parents[1]


def refined(resolved: dict, times: int) -> dict:
    grid = {}
    for name, axis in resolved["grid"].items():
        num = axis["num"]
        for _ in range(times):
            num = 2 * num - 1
        grid[name] = {"start": axis["start"], "stop": axis["stop"], "num": num}
        if axis["scale"]:
            grid[name]["scale"] = axis["scale"]
    return {**{k: v for k, v in resolved.items() if k != "grid"}, "grid": grid}


def group_means(config) -> tuple[int, dict[str, float]]:
    inputs = expand_inputs(config)
    out = stride_rows(inputs[:, :3], inputs[:, 3:], stride_options(config))
    ok = out[:, codes.STATUS] == codes.OK
    pe, phases = out[ok, codes.PE], out[ok, codes.PHASES]
    groups = {"all": np.ones(len(pe), bool), "rolling_only": phases == cpod_model.ROLLING,
              "toe_only": phases == cpod_model.TOE}  # fmt: skip
    groups["both"] = ~(groups["rolling_only"] | groups["toe_only"])
    return len(inputs), {k: float(pe[m].mean()) if m.any() else float("nan")
                         for k, m in groups.items()}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "table2.yaml")
    parser.add_argument("--levels", type=int, default=3)
    args = parser.parse_args()
    base = load_config(args.config)
    print(f"{args.config}: mean PE [%] of the ok strides, by grid")
    print(f"{'grid':>16} {'strides':>10} {'all':>8} {'rolling':>8} {'toe':>10} {'both':>8} "
          f"{'change':>8}")  # fmt: skip
    previous = None
    for level in range(args.levels):
        config = parse_config(refined(base.resolved, level), str(args.config))
        n, means = group_means(config)
        shape = "x".join(str(a["num"]) for a in config.resolved["grid"].values())
        change = "" if previous is None else f"{means['all'] - previous:+.3f}"
        print(f"{shape:>16} {n:>10,} {means['all']:>8.3f} {means['rolling_only']:>8.3f} "
              f"{means['toe_only']:>10.2e} {means['both']:>8.3f} {change:>8}")  # fmt: skip
        previous = means["all"]


if __name__ == "__main__":
    main()
