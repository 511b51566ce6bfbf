"""simulate_stride: the high-level, friendly entry to the compiled kernel."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from cpod.models import model_of
from cpod.models._jit import entry_point
from cpod.models.cpod import Params
from cpod.models.slip import Params as SlipParams
from cpod.params import ParameterError
from cpod.sim import codes
from cpod.sim.integrate import Samples
from cpod.sim.options import KernelOptions, StrideOptions, check_initial_condition
from cpod.sim.trajectory import (
    MAX_TRAJECTORY_SAMPLES,
    TRAJECTORY_DT,
    TrajectoryTooLong,
    assemble_trajectory,
    check_dt,
    flight_samples,
    stance_samples,
)

if TYPE_CHECKING:  # (pandas is imported only to build a trajectory: it is slow to load)
    import pandas as pd


@dataclass(frozen=True)
class HipState:
    """The hip's time [s], position x, y [m] and velocity vx, vy [m/s] at one instant
    (x from the apex's, y above the ground)."""

    t: float
    x: float
    y: float
    vx: float
    vy: float


@dataclass(frozen=True)
class StrideResult:
    """One apex-to-apex stride, as simulate_stride returns it.

    Quantities the stride did not get to (the next apex of a fall, ...) are NaN, or
    None for the hip states.

    Attributes
    ----------
    status : str
        How it ended (cpod.sim.codes.STATUS_NAMES): ``ok`` (reached the next apex),
        ``infeasible``, ``scuff``, ``fall``, ``no_apex``, ``no_liftoff``, ``zeno``,
        ``error`` (the solver failed; see ``message``) or ``slip`` (the ground
        reaction left the friction cone).
    phases : str
        The stance phases in order, e.g. ``rolling>toe``; empty without touchdown.
    stride_class : str or None
        For an ok stride, Table 2's group: ``rolling_only``, ``toe_only`` or ``both``.
    E0, E1 : float
        Mechanical energy ``m v^2 / 2 + m g y`` at the apex and at the next apex [J].
    PE : float
        ``100 |E0 - E1| / E0`` [%].
    W_damping : float
        Energy the damper dissipated in stance, the integral of ``c delta'^2`` [J]
        (>= 0; 0 without damping).
    W_torque : float
        Work of the hip torque in stance, the integral of ``(tau / rho_c) t . v``
        [J] (0 without torque).
    W_release : float
        The leg's elastic energy where it lifted off [J], lost as the massless leg
        relaxes in flight (> 0 only where the damper's force ends the stance early).
    E_model : float
        ``E1 - E0 + W_damping - W_torque + W_release`` [J]: the energy the model
        itself makes or loses (the rolling stance's, docs/model.md); 0 to
        integration accuracy for toe stance and SLIP.
    E_spring, E_damper : float
        E_model's two parts [J]: the spring's work on the body plus W_release (the
        rolling leg's energy error), and the damper's work plus W_damping (0 where
        the contact does not move).
    min_normal_force : float
        Smallest vertical ground reaction during stance [N], >= 0.
    max_friction_ratio : float
        Largest ``|F_x / F_y|`` of the ground reaction applied during stance: the
        friction coefficient the stance needs; ``friction`` where the torque was
        cut to the friction cone (inf with no friction limit: F_y = 0 there).
    torque_limited_time : float
        Stance time during which the hip torque was cut to the friction cone [s].
    apex_height_next : float
        Hip height at the next apex [m].
    apex_speed_next : float
        Horizontal speed at the next apex [m/s].
    t_stance : float
        Stance duration, touchdown to liftoff [s].
    message : str
        One sentence on how the stride ended.
    touchdown, liftoff : HipState or None
        The hip at touchdown and at liftoff (time from the apex).
    n_switches : int
        Rolling/toe switches during stance.
    n_steps : int
        Integration steps taken in stance.
    trajectory : pandas.DataFrame or None
        With ``trajectory=True``: the stride sampled every ``dt`` s and at each phase
        change, columns ``t`` [s], ``x``, ``y`` [m], ``vx``, ``vy`` [m/s], ``phase``
        (flight, rolling, toe), ``leg_angle`` [deg], ``r`` (leg radius) [m],
        ``contact_x`` [m], ``force`` (along the leg) [N].
    """

    status: str
    phases: str
    stride_class: str | None
    E0: float
    E1: float
    PE: float
    W_damping: float
    W_torque: float
    W_release: float
    E_model: float
    E_spring: float
    E_damper: float
    min_normal_force: float
    max_friction_ratio: float
    torque_limited_time: float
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
        """The fields as strict JSON values (a non-finite float is None), without the
        trajectory."""
        data = asdict(self)
        data.pop("trajectory")
        return _finite_or_none(data)


def _finite_or_none(value: object) -> object:
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _hip_state(values: list[float], t: float, first: int) -> HipState | None:
    if math.isnan(values[first]):
        return None
    return HipState(t, *values[first : first + 4])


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
        from cpod.models import model_module

        unit = model_module(options.model).LENGTH_UNIT
        return f"hip fell to {options.fall_height:g} {unit}"
    if status == codes.NO_APEX:
        return "lifted off moving downwards (vy <= 0): no next apex"
    if status == codes.NO_LIFTOFF:
        return f"no liftoff within t_max = {options.t_max:g} s of stance"
    if status == codes.SLIP:
        return "the ground reaction left the friction cone: the foot slips"
    if status == codes.ZENO:
        return f"more than {options.max_switches} rolling/toe switches in one stance"
    error = codes.ERROR_MESSAGES.get(int(row[codes.ERR_CODE]), "solver failed")
    return f"solver failed at t = {row[codes.ERR_TIME]:.6g} s: {error}"


def result_from_row(
    row: np.ndarray,
    height: float,
    params: Params | SlipParams,
    options: StrideOptions,
    trajectory: pd.DataFrame | None = None,
) -> StrideResult:
    """A StrideResult from one kernel output row."""
    v = row.tolist()  # (Python floats, read once)
    status = int(v[codes.STATUS])
    model = model_of(params)
    phases = codes.decode_phases(int(v[codes.PHASES]), model.PHASE_NAMES)
    t_td = v[codes.T_TOUCHDOWN]
    return StrideResult(
        status=codes.STATUS_NAMES[status],
        phases=phases,
        stride_class=model.stride_class(phases) if status == codes.OK else None,
        E0=v[codes.E0],
        E1=v[codes.E1],
        PE=v[codes.PE],
        W_damping=v[codes.W_DAMPING],
        W_torque=v[codes.W_TORQUE],
        W_release=v[codes.W_RELEASE],
        E_model=v[codes.E_MODEL],
        E_spring=v[codes.E_SPRING],
        E_damper=v[codes.E_DAMPER],
        torque_limited_time=v[codes.TORQUE_LIMITED_TIME],
        min_normal_force=v[codes.MIN_NORMAL_FORCE],
        max_friction_ratio=v[codes.MAX_FRICTION_RATIO],
        apex_height_next=v[codes.APEX_HEIGHT_NEXT],
        apex_speed_next=v[codes.APEX_SPEED_NEXT],
        t_stance=v[codes.T_STANCE],
        message=stride_message(row, options),
        touchdown=_hip_state(v, t_td, codes.TD_X),
        liftoff=_hip_state(v, t_td + v[codes.T_STANCE], codes.LO_X),
        n_switches=int(v[codes.N_SWITCHES]),
        n_steps=int(v[codes.N_STEPS]),
        trajectory=trajectory,
    )


def simulate_stride(
    height: float,
    speed: float,
    angle: float,
    params: Params | SlipParams | None = None,
    toe_to_rolling: bool = False,
    trajectory: bool = False,
    *,
    dt: float = TRAJECTORY_DT,
    **options: Any,
) -> StrideResult:
    """Simulate one apex-to-apex stride of the C-Pod (or of SLIP).

    Parameters
    ----------
    height : float
        Apex hip height [m], > 0.
    speed : float
        Horizontal speed at the apex [m/s], finite.
    angle : float
        Touchdown angle [deg], within (-90, 90), from the vertical; > 0 puts the
        contact ahead of the hip.
    params : Params or SlipParams, optional
        The model, by its parameters' type: the C-Pod (Params, by default the
        paper's RHex values) or SLIP (SlipParams).
    toe_to_rolling : bool
        Let toe stance switch back to rolling stance when the leg's arc would pass
        below the ground (not in the paper; C-Pod only).
    trajectory : bool
        Also return the stride sampled every ``dt`` s (``StrideResult.trajectory``).
    dt : float
        Sampling interval of the trajectory [s], > 0 (used with ``trajectory``).
    **options
        The stride's other options, keywords of StrideOptions with its defaults:

    touchdown_angle : {"leg", "virtual_leg"}
        How ``angle`` is read for the C-Pod: the paper's leg angle phi, or the
        angle of the hip-contact line at touchdown (phi / 2 on the arc, phi on the
        toe).  SLIP's leg is its own virtual leg.
    integrator : {"fast", "scipy"}
        The compiled DOP853 path, or scipy's solve_ivp as a cross-check (its
        trajectory is sampled on the compiled path).
    rtol, atol : float
        Tolerances of the adaptive integrator, > 0.
    fall_height : float
        Hip height at which the body has fallen, in units of r0 (SLIP: of
        leg_length / 2), > 0.
    t_max : float
        Longest stance [s], > 0; beyond it the status is ``no_liftoff``.
    max_switches : int
        More rolling/toe switches than this (0..24) in one stance is status ``zeno``.

    Returns
    -------
    StrideResult
        A physical outcome, however extreme, is its ``status``, never an exception.

    Raises
    ------
    ParameterError
        (a ValueError) naming the argument: one that is not a number, not finite or
        out of range; an apex energy ``m (v^2/2 + g height)``, a fall time
        ``sqrt(2 height / g)`` or a leg stiffness scale ``EI / r0^3`` that is not a
        finite float (> 0); with ``trajectory``, a stride that would take more than
        MAX_TRAJECTORY_SAMPLES samples ``dt`` apart (TrajectoryTooLong, checked
        before any is taken: give a larger ``dt``).
    TypeError
        For a keyword that is no option's.
    """
    from cpod.sim.kernel import run_stride  # compiled on first use, not at import

    height, speed, angle = check_initial_condition(height, speed, angle)
    params = Params() if params is None else params
    model = model_of(params)
    options, opts = _stride_options(toe_to_rolling, model.NAME, options)
    _check_scales(height, speed, params, model)
    if trajectory:
        dt = check_dt(dt)
    apex = (height, speed, angle, 0.0)
    p = params.record()
    row = np.empty(codes.N_OUT)
    fast = row
    if options.integrator == "scipy":
        from cpod.sim.scipy_path import run_stride_scipy

        run_stride_scipy(model.KERNEL, apex, p, opts, row)
        fast = np.empty(codes.N_OUT)  # the samples come from the compiled path's dense output
        if trajectory:
            run_stride(model.KERNEL, apex, p, opts, fast, _NO_SAMPLES)
    else:
        _run_single_stride(model, apex, p, opts, row)
    table = _trajectory(model, apex[:3], params, options, dt, fast) if trajectory else None
    return result_from_row(row, height, params, options, table)


def _check_scales(height: float, speed: float, params: object, model: ModuleType) -> None:
    """ParameterError if the apex energy, the fall from the apex or the leg's
    stiffness overflows (or underflows to 0): the stride's numbers would not be finite
    from the start."""
    m, g = params.mass, params.g
    problem = model.scale_problem(params)
    if problem is not None:
        raise ParameterError(problem)
    energy = m * (0.5 * speed * speed + g * height)
    if not math.isfinite(energy):
        raise ParameterError(
            f"the apex energy mass (speed^2/2 + g height) overflows: mass {m!r} kg, "
            f"speed {speed!r} m/s, height {height!r} m, g {g!r} m/s^2"
        )
    fall = math.sqrt(2.0 * height / g)
    if not (math.isfinite(fall) and math.isfinite(speed * fall)):
        raise ParameterError(
            f"the fall from the apex, sqrt(2 height / g), overflows: height {height!r} m, "
            f"g {g!r} m/s^2, speed {speed!r} m/s"
        )


def _stride_options(
    toe_to_rolling: object, model: str, options: dict[str, Any]
) -> tuple[StrideOptions, KernelOptions]:
    """The StrideOptions of a call and its kernel record, checked once for each set of
    values (a loop of single strides passes the same ones every call)."""
    typed = tuple((name, type(value), value) for name, value in sorted(options.items()))
    try:
        return _checked_options(type(toe_to_rolling), toe_to_rolling, model, typed)
    except TypeError:  # (a value that cannot be hashed: checked afresh, refused there)
        checked = StrideOptions(toe_to_rolling=toe_to_rolling, model=model, **options)
        return checked, checked.as_record()


@functools.lru_cache(maxsize=64)
def _checked_options(
    kind: type, toe_to_rolling: object, model: str, typed: tuple
) -> tuple[StrideOptions, KernelOptions]:
    """_stride_options' cache: each value keyed with its type (1 is not True)."""
    options = StrideOptions(
        toe_to_rolling=toe_to_rolling, model=model, **{k: v for k, _, v in typed}
    )
    return options, options.as_record()


_NO_SAMPLES = Samples(np.empty((0, codes.N_TRAJ)), 0.0)
_SINGLE_STRIDE: dict[str, Callable] = {}  # each model's run_stride, by entry_point


def _run_single_stride(model: ModuleType, apex: tuple, p: tuple, opts: tuple, row) -> None:
    """run_stride(model.KERNEL, apex, p, opts, row, no samples) through the machine
    code its first call chose (cpod.models._jit.entry_point): the arguments here are
    checked floats and the model's records, of the same types every call."""
    args = (model.KERNEL, apex, p, opts, row, _NO_SAMPLES)
    run = _SINGLE_STRIDE.get(model.NAME)
    if run is None:
        from cpod.sim.kernel import run_stride

        _SINGLE_STRIDE[model.NAME] = entry_point(run_stride, args)  # (runs it too)
    else:
        run(*args)


_FIRST_ROWS = 4096  # room for a typical stance when its length is not known


def _trajectory(
    model: ModuleType,
    apex: tuple[float, float, float],
    params: object,
    options: StrideOptions,
    dt: float,
    row: np.ndarray,
) -> pd.DataFrame:
    """The stride sampled every ``dt`` s.  ``row`` holds the compiled path's result
    (run without samples), from which they are counted before any is taken."""
    from cpod.sim.kernel import run_stride

    n_flight, n_stance = flight_samples(row, dt), stance_samples(row, dt)
    n_known = n_flight + (0.0 if math.isnan(n_stance) else n_stance)
    if n_known > MAX_TRAJECTORY_SAMPLES:
        raise TrajectoryTooLong(n_known, dt)
    # The stance's samples are known where it lifted off; else the room grows.
    rows = _FIRST_ROWS if math.isnan(n_stance) else int(n_stance)
    p, opts = params.record(), options.as_record()
    while True:
        buffer = np.empty((rows, codes.N_TRAJ))
        n = run_stride(model.KERNEL, (*apex, 0.0), p, opts, row, Samples(buffer, dt))
        full = row[codes.STATUS] == codes.ERROR and row[codes.ERR_CODE] == codes.ERR_TRAJECTORY_FULL
        if not full:
            return assemble_trajectory(model, apex, params, options, row, buffer[:n], dt)
        if rows >= MAX_TRAJECTORY_SAMPLES:
            raise TrajectoryTooLong(n_flight + rows, dt)
        rows = min(8 * rows, MAX_TRAJECTORY_SAMPLES)
