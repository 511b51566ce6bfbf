"""Running, not one stride: runs of strides under a controller, periodic gaits and
their stability, gait families."""

from cpod.gait.controllers import Apex, EnergyRegulator, FixedAngle, RaibertSpeed
from cpod.gait.periodic import ApexStep, PeriodicGait, apex_map, find_periodic_gait
from cpod.gait.runs import RunResult, simulate_run

__all__ = [
    "Apex",
    "ApexStep",
    "EnergyRegulator",
    "FixedAngle",
    "PeriodicGait",
    "RaibertSpeed",
    "RunResult",
    "apex_map",
    "find_periodic_gait",
    "simulate_run",
]
