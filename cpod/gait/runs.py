"""simulate_run: strides chained apex to apex, each chosen by a controller."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from cpod.gait.controllers import Apex, Controller, FixedAngle, checked_controller
from cpod.models import model_of
from cpod.models.cpod import Params
from cpod.models.point_mass import mechanical_energy
from cpod.models.slip import Params as SlipParams
from cpod.params import ANGLE, ParameterError, checked_float
from cpod.sim.codes import LEDGER_COLUMNS
from cpod.sim.options import check_initial_condition
from cpod.sim.stride import StrideResult, simulate_stride
from cpod.sim.trajectory import MAX_TRAJECTORY_SAMPLES, TRAJECTORY_DT, TrajectoryTooLong

if TYPE_CHECKING:
    import pandas as pd

STRIDE_COLUMNS = (
    "stride",
    "height",
    "speed",
    "angle",
    "hip_torque",
    "status",
    "phases",
    "E0",
    "E1",
    "PE",
    *LEDGER_COLUMNS,
    "apex_height_next",
    "apex_speed_next",
    "t_stance",
    "message",
)
# Strides of one run (simulate_run, `cpod run --strides`); a sweep's runs have their own
# smaller limit, cpod.gait.run_config.MAX_SWEEP_RUN_STRIDES.
MAX_RUN_STRIDES = 100_000


@dataclass(frozen=True)
class RunResult:
    """A run of strides, as simulate_run returns it.

    Attributes
    ----------
    strides : pandas.DataFrame
        One row per attempted stride (STRIDE_COLUMNS): ``stride`` from 0, the apex
        ``height`` [m], ``speed`` [m/s], touchdown ``angle`` [deg] and ``hip_torque``
        [N m] it started from, then its outcome as in StrideResult.
    n_ok : int
        Strides that reached their next apex.
    status : str
        ``ok`` if every stride did, else the failing stride's status.
    final_height, final_speed : float
        The last apex reached [m, m/s].
    trajectory : pandas.DataFrame or None
        With ``trajectory=True``: the whole run sampled as simulate_stride samples one
        stride, time and x running on from stride to stride, and a ``stride`` column.
    """

    strides: pd.DataFrame
    n_ok: int
    status: str
    final_height: float
    final_speed: float
    trajectory: pd.DataFrame | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """The run as strict JSON values: ``strides`` a list of rows (None for NaN)."""
        rows = [
            {
                k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in r.items()
            }
            for r in self.strides.to_dict("records")
        ]
        finals = (self.final_height, self.final_speed)
        height, speed = (v if math.isfinite(v) else None for v in finals)
        return {
            "status": self.status,
            "n_ok": self.n_ok,
            "final_height": height,
            "final_speed": speed,
            "strides": rows,
        }


def simulate_run(
    height: float,
    speed: float,
    angle: float,
    strides: int,
    params: Params | SlipParams | None = None,
    controller: Controller | None = None,
    *,
    trajectory: bool = False,
    **stride_options,
) -> RunResult:
    """Simulate up to ``strides`` strides from one apex, each starting at the last
    one's apex, until one does not reach its next apex.

    Parameters
    ----------
    height, speed, angle : float
        The first apex [m, m/s] and the run's touchdown angle [deg].
    strides : int
        Strides to attempt, >= 1.
    params : Params or SlipParams, optional
        The model (as for simulate_stride); a controller may change its hip torque
        from stride to stride.
    controller : callable, optional
        ``controller(apex) -> (angle, hip_torque)`` per stride (cpod.gait.controllers;
        None for either keeps the run's own).  Default FixedAngle: ``angle`` and the
        params' hip torque every stride.
    trajectory : bool
        Also return the run sampled (RunResult.trajectory).
    **stride_options
        Passed to simulate_stride: toe_to_rolling, touchdown_angle, integrator,
        rtol, atol, fall_height, t_max, max_switches, dt.

    Returns
    -------
    RunResult

    Raises
    ------
    ParameterError
        A bad argument, ``strides`` not a whole number in [1, MAX_RUN_STRIDES], or a
        controller's angle or torque that is not a usable number (naming the stride);
        with ``trajectory``, a run of more than MAX_TRAJECTORY_SAMPLES samples in all
        (TrajectoryTooLong).
    """
    strides = _checked_strides(strides)
    height, speed, angle = check_initial_condition(height, speed, angle)
    params, controller = _checked_model(params, controller)
    return _chained(height, speed, angle, strides, params, controller, trajectory, stride_options)


def _checked_strides(strides: object) -> int:
    """simulate_run's ``strides``, checked (ParameterError)."""
    if isinstance(strides, bool) or not isinstance(strides, numbers.Integral):
        raise ParameterError(f"strides must be a whole number, got {strides!r}")
    if not 1 <= strides <= MAX_RUN_STRIDES:
        raise ParameterError(f"strides must be within 1..{MAX_RUN_STRIDES:,}, got {strides}")
    return int(strides)


def _checked_model(params, controller) -> tuple[Params | SlipParams, Controller]:
    """simulate_run's ``params`` and ``controller``, checked (None: the default)."""
    params = Params() if params is None else params
    model_of(params)  # (ParameterError for what is no model's parameters)
    controller = checked_controller(controller)
    return params, FixedAngle() if controller is None else controller


def _chained(
    height: float,
    speed: float,
    angle: float,
    strides: int,
    params: Params | SlipParams,
    controller: Controller,
    trajectory: bool,
    stride_options: dict,
) -> RunResult:
    """simulate_run's strides, its arguments checked."""
    import pandas as pd

    rows, parts = [], []
    samples = 0
    t0 = x0 = 0.0
    status = "ok"
    for k in range(strides):
        chosen_angle, stride_params = controlled_stride_params(
            controller, k, height, speed, angle, params
        )
        torque = stride_params.hip_torque
        result = simulate_stride(
            height, speed, chosen_angle, stride_params, trajectory=trajectory, **stride_options
        )
        rows.append(_row(k, height, speed, chosen_angle, torque, result))
        if trajectory and result.trajectory is not None:
            part = result.trajectory.assign(t=result.trajectory.t + t0, x=result.trajectory.x + x0)
            parts.append(part.assign(stride=k))
            samples += len(part)
            # (checked as it grows: a run's length is not known before it is run)
            if samples > MAX_TRAJECTORY_SAMPLES:
                raise TrajectoryTooLong(samples, stride_options.get("dt", TRAJECTORY_DT))
        if result.status != "ok":
            status = result.status
            break
        lo = result.liftoff
        rise = lo.vy / params.g
        t0, x0 = t0 + lo.t + rise, x0 + lo.x + lo.vx * rise
        height, speed = result.apex_height_next, result.apex_speed_next
    table = pd.DataFrame(rows, columns=list(STRIDE_COLUMNS))
    n_ok = int((table.status == "ok").sum())
    whole = pd.concat(parts, ignore_index=True) if parts else None
    return RunResult(table, n_ok, status, float(height), float(speed), whole)


def controlled_stride_params(
    controller: Controller, k: int, height: float, speed: float, angle: float, params
) -> tuple[float, Params | SlipParams]:
    """Stride ``k``'s touchdown angle and parameters (its hip torque) as the controller
    chooses them at the apex (height, speed), the run's own being ``angle`` and
    ``params``."""
    energy = mechanical_energy(height, speed, 0.0, params.mass, params.g)  # as compiled
    apex = Apex(k, float(height), float(speed), energy, float(angle), params.hip_torque)
    chosen_angle, torque = _action(controller, apex)
    return chosen_angle, dataclasses.replace(params, hip_torque=torque)


def _action(controller: Controller, apex: Apex) -> tuple[float, float]:
    """The controller's (angle, torque) for this apex, checked."""
    chosen = controller(apex)
    try:
        angle, torque = chosen
    except (TypeError, ValueError):
        raise ParameterError(
            f"stride {apex.stride}: the controller must return (angle, hip_torque), got {chosen!r}"
        ) from None
    chosen = []
    for name, value, own in (("angle", angle, apex.angle), ("hip_torque", torque, apex.hip_torque)):
        value = own if value is None else value
        chosen.append(
            checked_float(value, f"stride {apex.stride}: the controller's {name}", text=False)
        )
    angle, torque = chosen
    name = f"stride {apex.stride}: the controller's angle"
    checked_float(angle, name, inside=ANGLE)
    return float(angle), float(torque)


def _row(k: int, height: float, speed: float, angle: float, torque: float, r: StrideResult):
    return (
        k, float(height), float(speed), angle, torque, r.status, r.phases, r.E0, r.E1, r.PE,
        *(getattr(r, name) for name in LEDGER_COLUMNS),
        r.apex_height_next, r.apex_speed_next, r.t_stance, r.message,
    )  # fmt: skip


def format_run(result: RunResult) -> str:
    """What ``cpod run`` prints: one line per stride, then the run's outcome."""
    lines = []
    for r in result.strides.itertuples(index=False):
        outcome = f"{r.status:<10} {r.phases or '-':<18}"
        if r.status == "ok":
            outcome += (
                f" next {r.apex_height_next:.6f} m {r.apex_speed_next:+.6f} m/s  PE {r.PE:.4g} %"
            )
        lines.append(
            f"stride {r.stride:>4}  apex {r.height:.6f} m {r.speed:+.6f} m/s  "
            f"angle {r.angle:+.4f} deg  torque {r.hip_torque:+.4g} N m  {outcome}"
        )
    total = len(result.strides)
    lines.append(
        f"run         {result.status}: {result.n_ok} of {total} strides reached their next "
        f"apex; last apex {result.final_height:.6f} m, {result.final_speed:+.6f} m/s"
    )
    return "\n".join(lines)
