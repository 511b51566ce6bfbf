"""Runs of strides, compiled: apex to apex until a stride does not reach its next
apex, each stride's touchdown angle and hip torque chosen by a built-in controller
from the apex it starts from.  The loop sweeps run inside each worker for survival
maps (cpod.gait holds the Python side: controllers, simulate_run).
"""

from __future__ import annotations

import math

import numpy as np

from cpod.models._jit import compiled
from cpod.sim import codes
from cpod.sim.dop853 import new_workspace
from cpod.sim.integrate import Samples
from cpod.sim.kernel import run_stride_in

# Controllers: a float row (kind, a, b, c, max_angle).
FIXED_ANGLE = 0  # the given angle and torque every stride
RAIBERT_SPEED = 1  # angle = a + b (speed - c), within +-max_angle [deg]
ENERGY_REGULATOR = 2  # hip torque = a + b (c - E), E the apex energy
# (angle, torque) = (a0, t0) - K ((height, speed) - (h0, v0)), the angle within
# +-max_angle: [kind, h0, v0, a0, t0, K_ah, K_av, K_th, K_tv, max_angle]
LINEAR_FEEDBACK = 3
# Raibert's angle and the energy regulator's torque:
# [kind, angle0, gain, target_speed, max_angle, torque0, energy_gain, target_energy]
RAIBERT_ENERGY = 4
N_CONTROLLER = 10  # a controller row's length (zeros beyond its settings)

# Columns of a run's summary row.
RUN_N_OK = 0  # strides that reached their next apex
RUN_STATUS = 1  # the last stride's status (OK if every stride reached its apex)
RUN_HEIGHT = 2  # the last apex reached [m]
RUN_SPEED = 3  # its horizontal speed [m/s]
RUN_W_DAMPING = 4  # the ledger summed over the run's strides [J]
RUN_W_TORQUE = 5
N_RUN = 6


@compiled
def control(
    controller: np.ndarray,
    angle: float,
    torque: float,
    height: float,
    speed: float,
    energy: float,
) -> tuple[float, float]:
    """The touchdown angle [deg] and hip torque [N m] of a stride from its apex
    (height [m], speed [m/s], energy [J]); ``angle`` and ``torque`` are the run's own,
    which FIXED_ANGLE keeps (and each controller keeps the one it does not set)."""
    kind = int(controller[0])
    if kind in (RAIBERT_SPEED, RAIBERT_ENERGY):
        limit = controller[4]
        wanted = controller[1] + controller[2] * (speed - controller[3])
        if kind == RAIBERT_ENERGY:
            torque = controller[5] + controller[6] * (controller[7] - energy)
        return min(max(wanted, -limit), limit), torque
    if kind == ENERGY_REGULATOR:
        return angle, controller[1] + controller[2] * (controller[3] - energy)
    if kind == LINEAR_FEEDBACK:
        dh, dv = height - controller[1], speed - controller[2]
        wanted = controller[3] - (controller[5] * dh + controller[6] * dv)
        limit = controller[9]
        torque = controller[4] - (controller[7] * dh + controller[8] * dv)
        return min(max(wanted, -limit), limit), torque
    return angle, torque


@compiled
def run_strides_of(
    model,
    start: tuple[float, float, float],
    n_strides: int,
    p,
    opts,
    controller: np.ndarray,
    rows: np.ndarray,
    summary: np.ndarray,
) -> None:
    """A run of ``model`` of up to ``n_strides`` strides from the apex ``start`` =
    (height, speed, angle).  The first ``rows.shape[0]`` strides' kernel rows go into
    ``rows`` (one, for a sweep's table; n_strides for a whole run), the run's summary
    (RUN_* columns) into ``summary``.  Each stride starts where the last apex was;
    only the hip torque of ``p`` changes from stride to stride (ENERGY_REGULATOR)."""
    height, speed, angle = start
    work = new_workspace()
    out = np.empty(codes.N_OUT)
    no_samples = Samples(np.empty((0, codes.N_TRAJ)), 0.0)
    x0 = 0.0
    n_ok = 0
    status = codes.OK
    w_damping = 0.0
    w_torque = 0.0
    for k in range(n_strides):
        energy = model.energy(height, speed, 0.0, p)
        a, torque = control(controller, angle, p.hip_torque, height, speed, energy)
        q = model.with_hip_torque(p, torque)
        run_stride_in(model, (height, speed, a, x0), q, opts, out, no_samples, work)
        if k < rows.shape[0]:
            rows[k, :] = out
        status = int(out[codes.STATUS])
        if not math.isnan(out[codes.W_DAMPING]):
            w_damping += out[codes.W_DAMPING]
            w_torque += out[codes.W_TORQUE]
        if status != codes.OK:
            break
        n_ok += 1
        height = out[codes.APEX_HEIGHT_NEXT]
        speed = out[codes.APEX_SPEED_NEXT]
        x0 = out[codes.X_APEX_NEXT]
    summary[RUN_N_OK] = n_ok
    summary[RUN_STATUS] = status
    summary[RUN_HEIGHT] = height
    summary[RUN_SPEED] = speed
    summary[RUN_W_DAMPING] = w_damping
    summary[RUN_W_TORQUE] = w_torque


@compiled
def run_runs(
    model,
    ics: np.ndarray,
    params: np.ndarray,
    opts,
    controller: np.ndarray,
    n_strides: int,
    out: np.ndarray,
    summary: np.ndarray,
) -> None:
    """Runs of ``model`` from rows of initial conditions (height, speed, angle) and
    parameters (its parameter fields in order): each run's first stride into ``out``,
    its summary into ``summary`` (the sweep's inner loop for survival maps)."""
    for i in range(ics.shape[0]):
        start = (ics[i, 0], ics[i, 1], ics[i, 2])
        p = model.record_of_row(params[i])
        run_strides_of(model, start, n_strides, p, opts, controller, out[i : i + 1], summary[i])
