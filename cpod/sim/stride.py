"""simulate_stride: the high-level, friendly entry to the compiled kernel."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cpod.params import ParameterError, Params
from cpod.sim import codes
from cpod.sim.options import StrideOptions, check_initial_condition, params_array
from cpod.sim.trajectory import TRAJECTORY_DT, assemble_trajectory

if TYPE_CHECKING:  # (pandas is imported only to build a trajectory: it is slow to load)
    import pandas as pd


@dataclass(frozen=True)
class HipState:
    """The hip's time, position and velocity at one instant."""

    t: float
    x: float
    y: float
    vx: float
    vy: float


@dataclass(frozen=True)
class StrideResult:
    """One apex-to-apex stride.  Fields that a stride did not reach are NaN/None."""

    status: str
    phases: str
    stride_class: str | None
    E0: float
    E1: float
    PE: float
    apex_height_next: float
    apex_speed_next: float
    t_stance: float
    message: str
    touchdown: HipState | None
    liftoff: HipState | None
    n_switches: int
    n_steps: int
    trajectory: pd.DataFrame | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """JSON-ready fields (NaN as None); the trajectory is left out."""
        data = asdict(self)
        data.pop("trajectory")
        return _nan_to_none(data)


def _nan_to_none(value: object) -> object:
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def _hip_state(row: np.ndarray, t: float, first: int) -> HipState | None:
    if math.isnan(row[first]):
        return None
    return HipState(float(t), *(float(row[first + i]) for i in range(4)))


def stride_message(row: np.ndarray, options: StrideOptions) -> str:
    """One human sentence on how the stride ended (it depends on the status and, for
    solver failures, on the failure; not on the stride's parameters)."""
    status = int(row[codes.STATUS])
    if status == codes.OK:
        return "reached the next apex"
    if status == codes.INFEASIBLE:
        return "apex at or below the touchdown height: the leg would start in the ground"
    if status == codes.SCUFF:
        return "at touchdown the leg would lengthen at once: the contact cannot bear load"
    if status == codes.FALL:
        return f"hip fell to {options.fall_height:g} r0"
    if status == codes.NO_APEX:
        return "lifted off moving downwards (vy <= 0): no next apex"
    if status == codes.NO_LIFTOFF:
        return f"no liftoff within t_max = {options.t_max:g} s of stance"
    if status == codes.ZENO:
        return f"more than {options.max_switches} rolling/toe switches in one stance"
    error = codes.ERROR_MESSAGES.get(int(row[codes.ERR_CODE]), "solver failed")
    return f"solver failed at t = {row[codes.ERR_TIME]:.6g} s: {error}"


def result_from_row(
    row: np.ndarray,
    height: float,
    params: Params,
    options: StrideOptions,
    trajectory: pd.DataFrame | None = None,
) -> StrideResult:
    """A StrideResult from one kernel output row."""
    status = int(row[codes.STATUS])
    phases = codes.decode_phases(int(row[codes.PHASES]))
    t_td = float(row[codes.T_TOUCHDOWN])
    return StrideResult(
        status=codes.STATUS_NAMES[status],
        phases=phases,
        stride_class=codes.stride_class(phases) if status == codes.OK else None,
        E0=float(row[codes.E0]),
        E1=float(row[codes.E1]),
        PE=float(row[codes.PE]),
        apex_height_next=float(row[codes.APEX_HEIGHT_NEXT]),
        apex_speed_next=float(row[codes.APEX_SPEED_NEXT]),
        t_stance=float(row[codes.T_STANCE]),
        message=stride_message(row, options),
        touchdown=_hip_state(row, t_td, codes.TD_X),
        liftoff=_hip_state(row, t_td + float(row[codes.T_STANCE]), codes.LO_X),
        n_switches=int(row[codes.N_SWITCHES]),
        n_steps=int(row[codes.N_STEPS]),
        trajectory=trajectory,
    )


def simulate_stride(
    height: float,
    speed: float,
    angle: float,
    params: Params | None = None,
    toe_to_rolling: bool = False,
    trajectory: bool = False,
    *,
    integrator: str = "fast",
    rtol: float = 1.0e-10,
    atol: float = 1.0e-12,
    fall_height: float = 0.05,
    t_max: float = 5.0,
    max_switches: int = 20,
    dt: float = TRAJECTORY_DT,
) -> StrideResult:
    """Simulate one apex-to-apex stride of the C-Pod.

    height: apex hip height [m]; speed: apex horizontal speed [m/s]; angle: touchdown
    leg angle [degrees], > 0 puts the contact ahead of the hip.  With
    ``trajectory=True`` the result carries the whole stride sampled every ``dt``
    seconds (and at every phase change).  Bad arguments raise ParameterError (a
    ValueError); a physical outcome is the result's ``status``.
    """
    from cpod.sim.kernel import run_stride  # compiled on first use, not at import

    height, speed, angle = check_initial_condition(height, speed, angle)
    params = Params() if params is None else params
    options = StrideOptions(
        toe_to_rolling, fall_height, t_max, rtol, atol, integrator, max_switches
    )
    p = params_array(params)
    row = np.empty(codes.N_OUT)
    if integrator == "scipy":
        from cpod.sim.scipy_path import run_stride_scipy

        run_stride_scipy(height, speed, angle, 0.0, p, options.as_array(), row)
        table = None
        if trajectory:  # the samples come from the compiled path's dense output
            table = _trajectory(height, speed, angle, p, options, dt, np.empty(codes.N_OUT))
        return result_from_row(row, height, params, options, table)
    if not trajectory:
        run_stride(height, speed, angle, 0.0, p, options.as_array(), row, _NO_TRAJ, 0.0)
        return result_from_row(row, height, params, options)
    table = _trajectory(height, speed, angle, p, options, dt, row)
    return result_from_row(row, height, params, options, table)


_NO_TRAJ = np.empty((0, codes.N_TRAJ))
_MAX_TRAJECTORY_ROWS = 16_777_216  # 1 GiB of samples: beyond it, the status says so


def _trajectory(
    height: float,
    speed: float,
    angle: float,
    p: np.ndarray,
    options: StrideOptions,
    dt: float,
    row: np.ndarray,
) -> pd.DataFrame:
    from cpod.sim.kernel import run_stride

    if not (dt > 0.0 and math.isfinite(dt)):
        raise ParameterError(f"dt must be > 0, got {dt!r}")
    # Room for a typical stance; a stance that fills it is run again with more room.
    rows = 4096
    while True:
        buffer = np.empty((rows, codes.N_TRAJ))
        n = run_stride(height, speed, angle, 0.0, p, options.as_array(), row, buffer, dt)
        full = row[codes.STATUS] == codes.ERROR and row[codes.ERR_CODE] == codes.ERR_TRAJECTORY_FULL
        if not full or rows >= _MAX_TRAJECTORY_ROWS:
            return assemble_trajectory(height, speed, angle, p, row, buffer[:n], dt)
        rows = min(8 * rows, _MAX_TRAJECTORY_ROWS)
