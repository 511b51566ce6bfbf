"""What the cpod commands share: the flags of a stride (each flag's name, type, help
and default in one place, the defaults the records', cpod.models' Params and
cpod.sim.options.StrideOptions), the errors a command ends with, its model
parameters and picture files."""

from __future__ import annotations

import ast
import contextlib
import errno
import importlib.util
import math
import os
from collections.abc import Callable
from inspect import Parameter, Signature
from pathlib import Path
from typing import Annotated, Any

from typer import Option

PLOT_FORMATS = (".png", ".pdf", ".svg")
REQUIRED = Parameter.empty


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


def model_from_flags(command: str, flags: dict[str, Any]):
    """The Params or SlipParams the flags (MODEL_FLAGS) give, or InputError."""
    from cpod.models import model_params
    from cpod.params import ParameterError

    try:
        return model_params(flags["model"], **{k: flags[k] for k in PARAM_FLAGS})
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


def record_defaults(module: str, record: str) -> dict[str, Any]:
    """The field defaults of dataclass ``record`` of ``module`` (those written as
    literals or math), read from its source, not imported: the models load numba,
    which must wait for check_environment."""
    spec = importlib.util.find_spec(module)
    source = Path(spec.origin).read_text(encoding="utf-8")  # type: ignore[union-attr, arg-type]
    found = next(n for n in ast.parse(source).body if getattr(n, "name", "") == record)
    defaults = {}
    for item in found.body:  # type: ignore[attr-defined]
        if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name) and item.value:
            code = compile(ast.Expression(item.value), module, "eval")
            with contextlib.suppress(NameError):  # (a default from another module: unused)
                defaults[item.target.id] = eval(code, {"__builtins__": {}, "math": math})
    return defaults


CPOD = record_defaults("cpod.models.cpod", "Params")
SLIP = record_defaults("cpod.models.slip", "Params")
OPTIONS = record_defaults("cpod.sim.options", "StrideOptions")
# The flags both models have, and the model's own ones (None: the model's default).
SHARED_PARAMS = tuple(k for k in CPOD if k in SLIP)
PARAM_FLAGS = SHARED_PARAMS + tuple(k for k in (*CPOD, *SLIP) if k not in SHARED_PARAMS)
if any(CPOD[k] != SLIP[k] for k in SHARED_PARAMS):  # (one flag, one default)
    raise AssertionError("the models' shared parameters have different defaults")


def flag(name: str, kind: Any, option: str, text: str, default: Any = REQUIRED) -> Parameter:
    """One flag of a command: a keyword ``name`` of type ``kind``, ``option`` on the
    command line, ``text`` its help (REQUIRED: no default)."""
    return Parameter(name, Parameter.KEYWORD_ONLY, default=default,
                     annotation=Annotated[kind, Option(option, help=text)])  # fmt: skip


def with_flags(*flags: Parameter) -> Callable[[Callable], Callable]:
    """Give a command taking ``**flags`` these flags, in this order: typer reads the
    command's inspect.signature."""

    def command(function: Callable) -> Callable:
        function.__signature__ = Signature(flags)  # type: ignore[attr-defined]
        return function

    return command


APEX_FLAGS = (
    flag("height", float, "--height", "Apex hip height [m], > 0."),
    flag("speed", float, "--speed", "Apex horizontal speed [m/s]."),
    flag("angle", float, "--angle", "Touchdown leg angle [deg]; > 0 puts the contact ahead."),
)
OUTPUT_FLAGS = (
    flag("toe_to_rolling", bool, "--toe-to-rolling", "Let toe stance switch back to rolling.",
         OPTIONS["toe_to_rolling"]),
    flag("as_json", bool, "--json", "Print the result as strict JSON.", False),
)  # fmt: skip
_STIFFNESS = f"{SLIP['stiffness']:.4g}, 2 EI / (pi r0^3)"
MODEL_FLAGS = (
    flag("model", str, "--model", "cpod (the half-circular leg) or slip.", OPTIONS["model"]),
    flag("mass", float, "--mass", "Body mass [kg].", CPOD["mass"]),
    flag("r0", float | None, "--r0",
         f"C-Pod: uncompressed leg radius [m]. [default: {CPOD['r0']:g}]", None),
    flag("EI", float | None, "--EI",
         f"C-Pod: leg bending stiffness [N m^2]. [default: {CPOD['EI']:g}]", None),
    flag("leg_length", float | None, "--leg-length",
         f"SLIP: leg rest length [m]. [default: {SLIP['leg_length']:g}]", None),
    flag("stiffness", float | None, "--stiffness",
         f"SLIP: leg stiffness [N/m]. [default: {_STIFFNESS}]", None),
    flag("g", float, "--g", "Gravity [m/s^2].", CPOD["g"]),
    flag("damping", float, "--damping", "Leg damping [N s/m], >= 0.", CPOD["damping"]),
    flag("hip_torque", float, "--hip-torque", "Hip torque in stance [N m].", CPOD["hip_torque"]),
    flag("friction", float, "--friction",
         "Friction coefficient of the foot, >= 0 (inf: the ground only has to push).",
         CPOD["friction"]),
    flag("touchdown_angle", str, "--touchdown-angle",
         "C-Pod: --angle is the leg's (leg) or the hip-contact line's (virtual_leg).",
         OPTIONS["touchdown_angle"]),
    flag("integrator", str, "--integrator", "fast (compiled) or scipy (solve_ivp).",
         OPTIONS["integrator"]),
)  # fmt: skip
STRIDE_OPTION_FLAGS = ("toe_to_rolling", "touchdown_angle", "integrator")
