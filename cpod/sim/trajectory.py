"""A whole stride as a table: flight, the stance samples the kernel recorded on its
dense output, flight to the next apex, with the leg's angle, radius, contact point
and force on every row.

The samples are ``dt`` apart (and at every phase change), so their number is the
stride's duration over ``dt``: at most MAX_TRAJECTORY_SAMPLES, checked before
anything that size is allocated (an apex of 1e10 m falls for 45,000 s).
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from cpod.models._jit import compiled
from cpod.params import ParameterError, checked_float
from cpod.sim import codes

if TYPE_CHECKING:
    import pandas as pd

TRAJECTORY_DT = 1.0e-3
# About 2,000 s of stride at the default dt; some 200 MB of table.
MAX_TRAJECTORY_SAMPLES = 2_000_000
COLUMNS = ("t", "x", "y", "vx", "vy", "phase", "leg_angle", "r", "contact_x", "force")


class TrajectoryTooLong(ParameterError):
    """The stride would take more than MAX_TRAJECTORY_SAMPLES samples ``dt`` apart.

    Attributes
    ----------
    samples : float
        The samples it would take (at least this many; may be inf).
    dt : float
        The sampling interval asked for [s].
    """

    def __init__(self, samples: float, dt: float) -> None:
        super().__init__(
            f"dt = {dt:g} s: the stride would take {samples:.4g} trajectory samples, "
            f"more than {MAX_TRAJECTORY_SAMPLES:,}; give a larger dt"
        )
        self.samples, self.dt = samples, dt


def check_dt(dt: object) -> float:
    """``dt`` as a float > 0 and finite, or ParameterError."""
    return checked_float(dt, "dt", above=0.0)


def flight_samples(row: np.ndarray, dt: float) -> float:
    """How many rows the flight phases of the stride in ``row`` (a kernel output
    row) take at ``dt``: the fall to touchdown and, for an ok stride, the rise to
    the next apex.  A float, inf where a time is not finite."""
    t_td = float(row[codes.T_TOUCHDOWN])
    if math.isnan(t_td):  # no touchdown: the apex alone
        return 1.0
    n = t_td / dt + 1.0
    if int(row[codes.STATUS]) == codes.OK:
        t_lo = t_td + float(row[codes.T_STANCE])
        n += (float(row[codes.T_APEX_NEXT]) - t_lo) / dt + 2.0
    return n if math.isfinite(n) else math.inf


def stance_samples(row: np.ndarray, dt: float) -> float:
    """How many stance rows the kernel records at ``dt`` (samples and phase ends),
    where the stride in ``row`` lifted off; NaN where the stance did not end so."""
    t_stance = float(row[codes.T_STANCE])
    return t_stance / dt + 2.0 * float(row[codes.N_SWITCHES]) + 4.0


@compiled
def stance_leg_columns(model, rows: np.ndarray, p, out: np.ndarray) -> None:
    """Leg angle [rad], radius (NaN for a straight leg), contact x and leg force
    (spring and damper) for recorded stance rows (the model's leg_columns)."""
    for i in range(rows.shape[0]):
        x, y = rows[i, codes.TRAJ_X], rows[i, codes.TRAJ_Y]
        vx, vy = rows[i, codes.TRAJ_VX], rows[i, codes.TRAJ_VY]
        x_ref, c = rows[i, codes.TRAJ_X_REF], rows[i, codes.TRAJ_C]
        phase = int(rows[i, codes.TRAJ_PHASE])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = model.leg_columns(
            phase, c, p, x_ref, x, y, vx, vy
        )


def _flight(t: np.ndarray, t0: float, x0: float, y0: float, vx: float, vy0: float, g: float):
    tau = t - t0
    return x0 + vx * tau, y0 + vy0 * tau - 0.5 * g * tau * tau, np.full_like(t, vx), vy0 - g * tau


def _flight_rows(t, t0, state, g, leg_angle, r0) -> pd.DataFrame:
    import pandas as pd  # (here: a sweep imports this module, and never needs pandas)

    x, y, vx, vy = _flight(t, t0, *state, g)
    return pd.DataFrame(
        {
            "t": t,
            "x": x,
            "y": y,
            "vx": vx,
            "vy": vy,
            "phase": "flight",
            "leg_angle": leg_angle,
            "r": r0,
            "contact_x": math.nan,
            "force": 0.0,
        }
    )


def assemble_trajectory(
    model: ModuleType,
    apex: tuple[float, float, float],
    params: object,
    options: object,
    row: np.ndarray,
    stance: np.ndarray,
    dt: float,
) -> pd.DataFrame:
    """The stride's table (COLUMNS; leg_angle in degrees, SI otherwise) of ``model``
    (a model module) from the apex (height, speed, angle), its Params and its
    StrideOptions, the kernel's output ``row`` and its stance samples ``stance``.

    Raises
    ------
    TrajectoryTooLong
        Its flight phases would take more than MAX_TRAJECTORY_SAMPLES rows.
    """
    import pandas as pd

    n = flight_samples(row, dt) + len(stance)
    if n > MAX_TRAJECTORY_SAMPLES:
        raise TrajectoryTooLong(n, dt)
    height, speed, angle = apex
    g = params.g
    # in flight the leg is at rest (the model's rest radius), at the touchdown leg
    # angle (with the virtual-leg reading, not the angle given)
    r0 = model.rest_radius(params)
    angle = math.degrees(model.touchdown_leg_angle(angle, options.as_record()))
    names = ("flight", *model.PHASE_NAMES)
    t_td = float(row[codes.T_TOUCHDOWN])
    # no touchdown (infeasible): the apex only
    t = np.arange(0.0, t_td, dt) if math.isfinite(t_td) else np.array([0.0])
    parts = [_flight_rows(t, 0.0, (0.0, height, speed, 0.0), g, angle, r0)]
    if len(stance):
        legs = np.empty((len(stance), 4))
        stance_leg_columns(model.KERNEL, stance, params.record(), legs)
        parts.append(
            pd.DataFrame(
                {
                    "t": stance[:, codes.TRAJ_T],
                    "x": stance[:, codes.TRAJ_X],
                    "y": stance[:, codes.TRAJ_Y],
                    "vx": stance[:, codes.TRAJ_VX],
                    "vy": stance[:, codes.TRAJ_VY],
                    "phase": [names[int(k)] for k in stance[:, codes.TRAJ_PHASE]],
                    "leg_angle": np.degrees(legs[:, 0]),
                    "r": legs[:, 1],
                    "contact_x": legs[:, 2],
                    "force": legs[:, 3],
                }
            )
        )
        if int(row[codes.STATUS]) == codes.OK:
            t_lo = float(stance[-1, codes.TRAJ_T])
            t_apex = float(row[codes.T_APEX_NEXT])
            t_up = np.append(np.arange(math.floor(t_lo / dt) * dt + dt, t_apex, dt), t_apex)
            state = tuple(float(row[k]) for k in (codes.LO_X, codes.LO_Y, codes.LO_VX, codes.LO_VY))
            last_angle = float(legs[-1, 0] * 180.0 / math.pi)
            parts.append(_flight_rows(t_up, t_lo, state, g, last_angle, r0))
    table = pd.concat(parts, ignore_index=True)
    return table[list(COLUMNS)]
