"""Plain integer codes shared by the compiled kernel and the Python layers.

The kernel writes one float64 row per stride; the column indices and the codes for
phases and statuses live here so that every layer reads the same layout.
"""

from __future__ import annotations

# Models (the kernel's opts[OPT_MODEL]).
CPOD = 0
SLIP = 1
MODEL_NAMES = ("cpod", "slip")

# Phases: the C-Pod's rolling and toe stance, SLIP's one stance.
FLIGHT = 0
ROLLING = 1
TOE = 2
SLIP_STANCE = 3
PHASE_TOKENS = {ROLLING: "rolling", TOE: "toe", SLIP_STANCE: "stance"}
PHASE_BASE = 4  # the phase code's digits, one per stance phase

# Stride outcomes (a physical outcome is a status, never an exception).
OK = 0
INFEASIBLE = 1
SCUFF = 2
FALL = 3
NO_APEX = 4
NO_LIFTOFF = 5
ZENO = 6
ERROR = 7
STATUS_NAMES = ("ok", "infeasible", "scuff", "fall", "no_apex", "no_liftoff", "zeno", "error")

# Solver failures behind status ERROR.
ERR_NONE = 0
ERR_STEP_TOO_SMALL = 1
ERR_NOT_FINITE = 2
ERR_TOO_MANY_STEPS = 3
ERR_TRAJECTORY_FULL = 4
ERR_WORKER_DIED = 5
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
PHASES = 1  # base-4 digits, first phase least significant: 1 rolling, 2 toe, 3 stance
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
E_MODEL = 25  # E1 - E0 + W_damping - W_torque: the model's own energy error [J]
MIN_NORMAL_FORCE = 26  # smallest vertical ground reaction in stance [N]
MAX_FRICTION_RATIO = 27  # largest |F_x / F_y| in stance
N_OUT = 28

# Options vector given to the kernel (floats, so a sweep passes one array).
OPT_TOE_TO_ROLLING = 0
OPT_FALL_HEIGHT = 1  # in units of r0
OPT_T_MAX = 2
OPT_RTOL = 3
OPT_ATOL = 4
OPT_MAX_SWITCHES = 5  # more rolling/toe switches than this in one stance: zeno
OPT_MODEL = 6  # CPOD or SLIP
OPT_VIRTUAL_LEG_ANGLE = 7  # 1: the touchdown angle is the hip-contact line's
N_OPT = 8

# Trajectory buffer columns.
# (x_ref and c are the phase's contact data: x_c,td and l_td rolling, x_t toe.)
TRAJ_T, TRAJ_X, TRAJ_Y, TRAJ_VX, TRAJ_VY, TRAJ_PHASE, TRAJ_X_REF, TRAJ_C = range(8)
N_TRAJ = 8

# What a stance phase ended with: a guard index (cpod.sim.stance), or one of these.
REACHED_END = 3
FAILED = 4


def decode_phases(code: int) -> str:
    """'rolling>toe'-style string from the base-4 phase code."""
    tokens = []
    while code > 0:
        tokens.append(PHASE_TOKENS[code % PHASE_BASE])
        code //= PHASE_BASE
    return ">".join(tokens)


def stride_class(phases: str) -> str:
    """Table 2's groups: rolling_only, toe_only or both ('' when there was no stance,
    and for SLIP, whose one stance phase has no group of its own)."""
    tokens = set(phases.split(">")) - {""}
    if tokens == {"rolling"}:
        return "rolling_only"
    if tokens == {"toe"}:
        return "toe_only"
    if tokens == {"rolling", "toe"}:
        return "both"
    return ""
