"""The kernel's output row and the codes in it, shared by the compiled kernel and the
Python layers: statuses and solver errors (IntEnums), the row's columns, the
trajectory buffer's.  Phases are each model's own (cpod.models).
"""

from __future__ import annotations

from enum import IntEnum


# Stride outcomes (a physical outcome is a status, never an exception).
class Status(IntEnum):
    """How a stride ended (the output row's STATUS column)."""

    OK = 0
    INFEASIBLE = 1
    SCUFF = 2
    FALL = 3
    NO_APEX = 4
    NO_LIFTOFF = 5
    ZENO = 6
    ERROR = 7
    SLIP = 8


# (plain ints for compiled code, which cannot store an IntEnum member in a float row)
OK, INFEASIBLE, SCUFF, FALL, NO_APEX, NO_LIFTOFF, ZENO, ERROR, SLIP = map(int, Status)
STATUS_NAMES = tuple(status.name.lower() for status in Status)


class SolverError(IntEnum):
    """Why the solver failed, behind status ERROR (the row's ERR_CODE column)."""

    NONE = 0
    STEP_TOO_SMALL = 1
    NOT_FINITE = 2
    TOO_MANY_STEPS = 3
    TRAJECTORY_FULL = 4
    WORKER_DIED = 5


(
    ERR_NONE,
    ERR_STEP_TOO_SMALL,
    ERR_NOT_FINITE,
    ERR_TOO_MANY_STEPS,
    ERR_TRAJECTORY_FULL,
    ERR_WORKER_DIED,
) = map(int, SolverError)
ERROR_MESSAGES = {
    ERR_STEP_TOO_SMALL: "step size fell below the floating-point resolution",
    ERR_NOT_FINITE: "the stance dynamics returned a non-finite value (no leg configuration)",
    ERR_TOO_MANY_STEPS: "more integration steps than the limit",
    ERR_TRAJECTORY_FULL: "trajectory buffer full",
    ERR_WORKER_DIED: "the sweep worker failed on this stride every time it was tried",
}

# Limits of one stance (the switch limit is an option; this is its default).
MAX_SWITCHES = 20
# The phase code holds a stance's phases exactly up to 26 of them (2 bits each in a
# float's 53): switches beyond this would garble its phases.
MAX_SWITCHES_LIMIT = 24
MAX_STEPS = 200_000

# Columns of the kernel's output row.
STATUS = 0
PHASES = 1  # the model's phase numbers as digits, first phase least significant
N_SWITCHES = 2
E0 = 3
E1 = 4
PE = 5
APEX_HEIGHT_NEXT = 6
APEX_SPEED_NEXT = 7
T_STANCE = 8
T_TOUCHDOWN = 9
TD_X = 10
TD_Y = 11
TD_VX = 12
TD_VY = 13
LO_X = 14
LO_Y = 15
LO_VX = 16
LO_VY = 17
T_APEX_NEXT = 18
X_APEX_NEXT = 19
ERR_CODE = 20
ERR_TIME = 21
N_STEPS = 22
W_DAMPING = 23  # energy ledger of the stance [J]: dissipated by the damper
W_TORQUE = 24  # work of the hip torque [J]
E_MODEL = 25  # E1 - E0 + W_damping - W_torque + W_release: the model's own error [J]
MIN_NORMAL_FORCE = 26  # smallest vertical ground reaction in stance [N]
MAX_FRICTION_RATIO = 27  # largest |F_x / F_y| in stance
W_RELEASE = 28  # the leg's elastic energy at liftoff, lost in flight [J]
E_SPRING = 29  # E_model's spring part: the spring's work + W_release [J]
E_DAMPER = 30  # E_model's damper part: the damper's work + W_damping [J]
TORQUE_LIMITED_TIME = 31  # stance time with the torque cut by the friction cone [s]
N_OUT = 32
# The energy ledger and the ground reaction as a results table names them (the row's
# columns of those names): a sweep's table, a run's strides, a report's ledger table.
LEDGER_COLUMNS = (
    "W_damping",
    "W_torque",
    "W_release",
    "E_model",
    "E_spring",
    "E_damper",
    "min_normal_force",
    "max_friction_ratio",
    "torque_limited_time",
)

# The stance state: the motion, then the ledger's integrals.
S_W_DAMPING, S_W_TORQUE, S_SPRING_WORK, S_DAMPER_WORK, S_LIMITED_TIME = 4, 5, 6, 7, 8

# Trajectory buffer columns.
# (x_ref and c are the phase's contact data: x_c,td and l_td rolling, x_t toe.)
TRAJ_T, TRAJ_X, TRAJ_Y, TRAJ_VX, TRAJ_VY, TRAJ_PHASE, TRAJ_X_REF, TRAJ_C = range(8)
N_TRAJ = 8


class Ending(IntEnum):
    """How a stance phase ended (cpod.sim.integrate.PhaseEnd)."""

    GUARD = 0  # one of the model's guards fired
    REACHED_END = 1  # t_max
    FAILED = 2  # the solver failed (a SolverError)


def decode_phases(code: int, names: tuple[str, ...]) -> str:
    """'rolling>toe'-style string from a phase code whose digits (base len(names) + 1)
    number the model's phases ``names`` from 1."""
    base = len(names) + 1
    tokens = []
    while code > 0:
        tokens.append(names[code % base - 1])
        code //= base
    return ">".join(tokens)
