"""cpod: simulator and experiment runner for the C-Pod, a planar one-legged runner
with the half-circular compliant leg of the RHex robot.

    from cpod import Params, simulate_stride
    res = simulate_stride(height=0.36, speed=0.7, angle=35.0)
    run = simulate_run(height=0.36, speed=0.7, angle=35.0, strides=10)

Every name here is loaded on first use, so ``import cpod`` (and the ``cpod``
command's start, which installs its signal handlers just after it) costs nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cpod.gait.runs import RunResult, simulate_run
    from cpod.models.cpod import Params
    from cpod.models.slip import Params as SlipParams
    from cpod.params import ParameterError
    from cpod.sim.options import StrideOptions
    from cpod.sim.stride import HipState, StrideResult, simulate_stride

    __version__: str

__all__ = [
    "HipState",
    "ParameterError",
    "Params",
    "RunResult",
    "SlipParams",
    "StrideOptions",
    "StrideResult",
    "__version__",
    "simulate_run",
    "simulate_stride",
]

_LAZY = {
    "ParameterError": "cpod.params",
    "Params": "cpod.models.cpod",
    "SlipParams": "cpod.models.slip",
    "simulate_run": "cpod.gait.runs",
    "RunResult": "cpod.gait.runs",
    "simulate_stride": "cpod.sim.stride",
    "StrideResult": "cpod.sim.stride",
    "HipState": "cpod.sim.stride",
    "StrideOptions": "cpod.sim.options",
}


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cpod")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value = _version()
    elif name in _LAZY:
        import importlib

        module = importlib.import_module(_LAZY[name])
        value = getattr(module, "Params" if name == "SlipParams" else name)
    else:
        raise AttributeError(f"module 'cpod' has no attribute {name!r}")
    globals()[name] = value  # (looked up once)
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
