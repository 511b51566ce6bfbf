"""A stride result as readable text."""

from __future__ import annotations

import math

from cpod.sim.stride import StrideResult


def _fixed(value: float, digits: int = 6) -> str:
    """Fixed-point with ``digits`` decimals; in exponent notation where that would
    run to hundreds of digits (an absurd apex)."""
    return f"{value:.{digits}f}" if abs(value) < 1e9 else f"{value:.{digits}g}"


def _number(value: float | None, unit: str, digits: int = 6) -> str:
    return "-" if value is None or math.isnan(value) else f"{_fixed(value, digits)} {unit}"


def format_stride(height: float, speed: float, angle: float, result: StrideResult) -> str:
    """The summary that ``cpod stride`` prints.

    Parameters
    ----------
    height, speed, angle : float
        The apex state as given [m, m/s, deg].
    result : StrideResult
        What simulate_stride returned for it.

    Returns
    -------
    str
        Lines ``apex``, ``status``, ``phases``, then ``touchdown`` and ``liftoff``
        where the stride got there, ``next apex`` and ``energy`` for an ok stride.
    """
    lines = [
        f"apex        height {height:g} m, speed {speed:g} m/s, touchdown angle {angle:g} deg",
        f"status      {result.status}: {result.message}",
        f"phases      {result.phases or '-'}"
        + (f"  ({result.stride_class})" if result.stride_class else ""),
    ]
    if result.touchdown is not None:
        td = result.touchdown
        lines.append(f"touchdown   t {_fixed(td.t)} s, x {_fixed(td.x)} m, y {_fixed(td.y)} m")
    if result.liftoff is not None:
        lo = result.liftoff
        lines.append(
            f"liftoff     t {_fixed(lo.t)} s, x {_fixed(lo.x)} m, y {_fixed(lo.y)} m "
            f"(stance {_fixed(result.t_stance)} s)"
        )
    if result.status == "ok":
        lines += [
            f"next apex   height {_number(result.apex_height_next, 'm')}, "
            f"speed {_number(result.apex_speed_next, 'm/s')}",
            f"energy      E0 {_number(result.E0, 'J')}, E1 {_number(result.E1, 'J')}, "
            f"PE {result.PE:.6g} %",
        ]
    if result.liftoff is not None or result.status == "ok":
        lines += [
            f"ledger      W_damping {_number(result.W_damping, 'J')}, "
            f"W_torque {_number(result.W_torque, 'J')}, "
            f"W_release {_number(result.W_release, 'J')}, E_model {result.E_model:.3g} J",
            f"ground      min normal force {_number(result.min_normal_force, 'N')}, "
            f"max |Fx/Fy| {result.max_friction_ratio:.6g}, "
            f"torque cut {_number(result.torque_limited_time, 's')}",
        ]
    return "\n".join(lines)
