"""A stride result as readable text."""

from __future__ import annotations

import math

from cpod.sim.stride import StrideResult


def _number(value: float, unit: str, digits: int = 6) -> str:
    return "-" if value is None or math.isnan(value) else f"{value:.{digits}f} {unit}".rstrip()


def format_stride(height: float, speed: float, angle: float, result: StrideResult) -> str:
    """The summary that ``cpod stride`` prints."""
    lines = [
        f"apex        height {height:g} m, speed {speed:g} m/s, touchdown angle {angle:g} deg",
        f"status      {result.status}: {result.message}",
        f"phases      {result.phases or '-'}"
        + (f"  ({result.stride_class})" if result.stride_class else ""),
    ]
    if result.touchdown is not None:
        td = result.touchdown
        lines.append(f"touchdown   t {td.t:.6f} s, x {td.x:.6f} m, y {td.y:.6f} m")
    if result.liftoff is not None:
        lo = result.liftoff
        lines.append(
            f"liftoff     t {lo.t:.6f} s, x {lo.x:.6f} m, y {lo.y:.6f} m "
            f"(stance {result.t_stance:.6f} s)"
        )
    if result.status == "ok":
        lines += [
            f"next apex   height {_number(result.apex_height_next, 'm')}, "
            f"speed {_number(result.apex_speed_next, 'm/s')}",
            f"energy      E0 {_number(result.E0, 'J')}, E1 {_number(result.E1, 'J')}, "
            f"PE {result.PE:.6g} %",
        ]
    return "\n".join(lines)
