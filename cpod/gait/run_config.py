"""The ``run`` section of a sweep config: each row a run of strides under a built-in
controller, compiled (cpod.sim.run_kernel), for survival maps."""

from __future__ import annotations

import dataclasses
from typing import Any

from cpod.config_file import (
    Refused,
    checked_choice,
    checked_mapping,
    checked_number,
    checked_whole,
    shown_value,
)
from cpod.gait.controllers import CONTROLLERS, controller_from
from cpod.params import ParameterError

RUN_KEYS = ("strides", "controller")
# Strides per run of a sweep, which holds up to 1e8 runs: a smaller limit than one run's
# (cpod.gait.runs.MAX_RUN_STRIDES, of simulate_run and `cpod run`).
MAX_SWEEP_RUN_STRIDES = 10_000
SETTINGS = tuple(dict.fromkeys(f for c in CONTROLLERS.values() for f in c.__dataclass_fields__))


def resolve_run(run: Any, solver: dict) -> dict:
    """The run section in canonical form: {strides, controller: {kind, settings}};
    Refused (key, problem) for anything else."""
    checked_mapping("run", run, RUN_KEYS, ("strides",))
    strides = checked_whole("run.strides", run["strides"], 1, MAX_SWEEP_RUN_STRIDES)
    spec = run.get("controller")  # (absent or null: fixed; 0, false, "", [] are no controller)
    spec = "fixed" if spec is None else spec
    if isinstance(spec, str) and spec:
        spec = {"kind": spec}
    elif not isinstance(spec, dict) or not spec:
        raise Refused(
            "run.controller",
            f"must be a controller's kind ({', '.join(CONTROLLERS)}) or a mapping with "
            f"its kind and settings, got {shown_value(spec)}",
        )
    checked_mapping("run.controller", spec, ("kind", *SETTINGS), ("kind",))
    kind = checked_choice("run.controller.kind", spec["kind"], tuple(CONTROLLERS))
    settings = {k: checked_number(f"run.controller.{k}", v) for k, v in spec.items() if k != "kind"}
    try:
        controller = controller_from({"kind": kind, **settings})
    except ParameterError as error:
        raise Refused("run.controller", str(error)) from None
    if solver["integrator"] != "fast":
        raise Refused("run", "runs are compiled: they need solver.integrator fast")
    return {"strides": strides, "controller": {"kind": kind, **dataclasses.asdict(controller)}}


def run_settings(run: dict | None) -> tuple[int, tuple[float, ...]] | None:
    """The strides per run and the controller's compiled row of a resolved run section
    (resolve_run's), or None for none (a sweep of single strides)."""
    if run is None:
        return None
    return run["strides"], tuple(controller_from(run["controller"]).as_array().tolist())
