"""cpod: simulator and experiment runner for the C-Pod, a planar one-legged runner
with the half-circular compliant leg of the RHex robot.

    from cpod import Params, simulate_stride
    res = simulate_stride(height=0.36, speed=0.7, angle=35.0)

The compiled core is loaded on first use, so ``import cpod`` stays quick.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from cpod.params import ParameterError, Params

try:
    __version__ = version("cpod")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

if TYPE_CHECKING:
    from cpod.sim.options import StrideOptions
    from cpod.sim.stride import HipState, StrideResult, simulate_stride

__all__ = [
    "HipState",
    "ParameterError",
    "Params",
    "StrideOptions",
    "StrideResult",
    "__version__",
    "simulate_stride",
]

_LAZY = {
    "simulate_stride": "cpod.sim.stride",
    "StrideResult": "cpod.sim.stride",
    "HipState": "cpod.sim.stride",
    "StrideOptions": "cpod.sim.options",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'cpod' has no attribute {name!r}")
