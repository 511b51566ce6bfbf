"""Running, not one stride: runs of strides under a controller, periodic gaits and
their stability, gait families.

Every name here is loaded on first use, so that reading a config's sections
(cpod.gait.stride_config, which every sweep config needs) does not import the
compiled runs and scipy's root finders.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cpod.gait.controllers import (
        Apex,
        EnergyRegulator,
        FixedAngle,
        LinearFeedback,
        RaibertEnergy,
        RaibertSpeed,
    )
    from cpod.gait.feedback import FeedbackDesign, design_feedback, observed_decay_rate
    from cpod.gait.periodic import ApexStep, PeriodicGait, apex_map, find_periodic_gait
    from cpod.gait.runs import RunResult, simulate_run

__all__ = [
    "Apex",
    "ApexStep",
    "EnergyRegulator",
    "FeedbackDesign",
    "FixedAngle",
    "LinearFeedback",
    "PeriodicGait",
    "RaibertEnergy",
    "RaibertSpeed",
    "RunResult",
    "apex_map",
    "design_feedback",
    "find_periodic_gait",
    "observed_decay_rate",
    "simulate_run",
]

_LAZY = {
    "Apex": "cpod.gait.controllers",
    "EnergyRegulator": "cpod.gait.controllers",
    "FixedAngle": "cpod.gait.controllers",
    "LinearFeedback": "cpod.gait.controllers",
    "RaibertEnergy": "cpod.gait.controllers",
    "FeedbackDesign": "cpod.gait.feedback",
    "design_feedback": "cpod.gait.feedback",
    "observed_decay_rate": "cpod.gait.feedback",
    "RaibertSpeed": "cpod.gait.controllers",
    "ApexStep": "cpod.gait.periodic",
    "PeriodicGait": "cpod.gait.periodic",
    "apex_map": "cpod.gait.periodic",
    "find_periodic_gait": "cpod.gait.periodic",
    "RunResult": "cpod.gait.runs",
    "simulate_run": "cpod.gait.runs",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module 'cpod.gait' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value  # (looked up once)
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
