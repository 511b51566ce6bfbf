"""What the cpod commands share: the flags of a stride (typer annotations, each
flag's name, type and help in one place), the errors a command ends with, its
model parameters and picture files."""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Annotated

from typer import Option

PLOT_FORMATS = (".png", ".pdf", ".svg")


class CommandFailed(Exception):
    """A command's end: one line ``command: line`` on stderr, and an exit code."""

    def __init__(self, command: str, line: str, code: int) -> None:
        super().__init__(line)
        self.command, self.line, self.code = command, line, code


def InputError(command: str, message: str) -> CommandFailed:  # noqa: N802 (raised like a class)
    """Bad input from the user: ``command: error: message``, exit code 2."""
    return CommandFailed(command, f"error: {message}", 2)


def check_environment(command: str) -> None:
    """InputError for an environment variable the command depends on that holds an
    unusable value (cpod.command.environment_problem: checked before numba is
    imported, then what numba itself could not read), as for a bad flag."""
    from cpod.command import environment_problem, numba_environment_problem

    problem = environment_problem(os.environ) or numba_environment_problem()
    if problem is not None:
        raise InputError(command, problem)


def model_from_flags(command: str, model: str, **values):
    """The Params or SlipParams the flags give, or InputError."""
    from cpod.models import model_params
    from cpod.params import ParameterError

    try:
        return model_params(model, **values)
    except ParameterError as error:
        raise InputError(command, str(error)) from None


def picture(command: str, flag: str, path: Path | None, suffixes: tuple[str, ...]) -> None:
    """InputError unless ``path`` (if given) is a file name ending in one of ``suffixes``."""
    # (os.path.isdir: a name too long or through a file is no folder, not an error)
    if path is not None and (path.suffix.lower() not in suffixes or os.path.isdir(path)):
        raise InputError(
            command, f"{flag} {path}: give a file name ending in {', '.join(suffixes)}"
        )


def write_picture(command: str, flag: str, path: Path, write) -> None:
    """Call ``write()``; a file that cannot be written is InputError naming ``flag``."""
    try:
        write()
    except OSError as error:
        why = error.strerror or error
        raise InputError(command, f"{flag} {path}: cannot write: {why}") from None


# What a file name given is to blame for, not the disk: bad input
_BAD_NAME = (errno.ENAMETOOLONG, errno.ENOTDIR, errno.ELOOP, errno.EISDIR)


def disk_failed(command: str, error: OSError) -> CommandFailed:
    """A disk failing under a command: one line, exit code 1; or a file name that
    cannot be one (too long, through a file, a loop of links): exit code 2, as for
    any bad input."""
    where = f"{error.filename}: " if error.filename else ""
    code = 2 if error.errno in _BAD_NAME else 1
    return CommandFailed(command, f"error: {where}{error.strerror or error}", code)


Height = Annotated[float, Option("--height", help="Apex hip height [m], > 0.")]
Speed = Annotated[float, Option("--speed", help="Apex horizontal speed [m/s].")]
Angle = Annotated[
    float, Option("--angle", help="Touchdown leg angle [deg]; > 0 puts the contact ahead.")
]
ToeToRolling = Annotated[
    bool, Option("--toe-to-rolling", help="Let toe stance switch back to rolling.")
]
AsJson = Annotated[bool, Option("--json", help="Print the result as strict JSON.")]
Model = Annotated[str, Option("--model", help="cpod (the half-circular leg) or slip.")]
Mass = Annotated[float, Option("--mass", help="Body mass [kg].")]
R0 = Annotated[
    float | None, Option("--r0", help="C-Pod: uncompressed leg radius [m]. [default: 0.19]")
]
BendingStiffness = Annotated[
    float | None, Option("--EI", help="C-Pod: leg bending stiffness [N m^2]. [default: 2.7859]")
]
LegLength = Annotated[
    float | None, Option("--leg-length", help="SLIP: leg rest length [m]. [default: 0.38]")
]
Stiffness = Annotated[
    float | None,
    Option("--stiffness", help="SLIP: leg stiffness [N/m]. [default: 258.6, 2 EI / (pi r0^3)]"),
]
Gravity = Annotated[float, Option("--g", help="Gravity [m/s^2].")]
Damping = Annotated[float, Option("--damping", help="Leg damping [N s/m], >= 0.")]
HipTorque = Annotated[float, Option("--hip-torque", help="Hip torque in stance [N m].")]
TouchdownAngle = Annotated[
    str,
    Option(
        "--touchdown-angle",
        help="C-Pod: --angle is the leg's (leg) or the hip-contact line's (virtual_leg).",
    ),
]
Integrator = Annotated[str, Option("--integrator", help="fast (compiled) or scipy (solve_ivp).")]
