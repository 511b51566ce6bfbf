"""The ``cpod`` command line.  Thin: each command parses, calls one function, prints.

Every exit says why, in one line on stderr, never a traceback: bad input is
``cpod CMD: error: ...`` and exit code 2; a disk or the workers failing, exit code 1;
SIGINT (Ctrl-C) or SIGTERM at any moment, ``cpod CMD: interrupted`` and exit code
130 or 143.  The libraries' warnings are not shown; cpod's own are one line each.
"""

from __future__ import annotations

# First, before anything slow to import: from here on a signal stops the command.
import atexit
import os
import signal
import sys
import warnings
from contextlib import contextmanager, suppress

COMMANDS = ("stride", "sweep", "report")


def _command(args: list[str]) -> str:
    """``cpod CMD`` for the command the arguments name, for the lines printed."""
    name = next((a for a in args if not a.startswith("-")), None)
    return f"cpod {name}" if name in COMMANDS else "cpod"


def _stop_now(signum: int, frame: object) -> None:
    """SIGINT or SIGTERM outside a sweep's chunks (run_sweep notes them there, and
    saves what is running): nothing cpod writes is ever half-done in place (files are
    written to a temporary name and renamed), so the command stops at once, with its
    line.  Raising instead could land inside an import or a library's cleanup."""
    sweep = sys.modules.get("cpod.sweep.schedule")
    if sweep is not None and sweep.STOPPED_BY:  # (the sweep took the first: it says so)
        return
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, signal.SIG_IGN)
    with suppress(OSError):
        os.write(2, f"{_command(sys.argv[1:])}: interrupted\n".encode())
    os._exit(128 + signum)


_LATE: list[int] = []  # a signal after the command's work, before the process ends


def _note_late(signum: int, frame: object) -> None:
    _LATE.append(signum)


def _done(ignore: bool = False) -> None:
    """The command has done its work: a signal from now on is noted (``ignore``: its
    line was said, ignored) and reported at the very end of the process (_at_exit),
    since the interpreter's exit puts the default action back for any handler but
    SIG_IGN, which would end the process without a word."""
    if _COMMAND_PROCESS:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN if ignore else _note_late)


def _at_exit() -> None:
    _done(ignore=True)
    if _LATE:
        with suppress(OSError):
            os.write(2, f"{_command(sys.argv[1:])}: interrupted\n".encode())
        os._exit(128 + _LATE[0])


def _say(line: str) -> None:
    """The last line the command prints on stderr."""
    _done(ignore=True)
    with suppress(OSError, ValueError):  # (a closed or broken stream: the code still says it)
        sys.stdout.flush()
    one_line = line.replace("\r", "\\r").replace("\n", "\\n")  # (a file name may hold them)
    with suppress(OSError, ValueError):
        print(one_line, file=sys.stderr, flush=True)


def _worker_process() -> bool:
    """A process multiprocessing started (a dask or pool worker re-importing the
    console script): it has imported multiprocessing by now, the command has not."""
    return "multiprocessing" in sys.modules


# The cpod command itself (its console script, or python -m cpod): not a program that
# imports cpod.cli and keeps its own signal handling, nor a worker process it started.
_CPOD = os.path.basename((getattr(sys, "argv", None) or [""])[0]) == "cpod" or (
    getattr(getattr(sys.modules.get("__main__"), "__spec__", None), "name", "") == "cpod.__main__"
)
_COMMAND_PROCESS = _CPOD and not _worker_process()
if _CPOD and _worker_process():  # Ctrl-C reaches the whole group: the command handles it
    signal.signal(signal.SIGINT, signal.SIG_IGN)
if _COMMAND_PROCESS:
    for _signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_signum, _stop_now)
    atexit.register(_at_exit)  # (first registered: it runs last)
    if not sys.warnoptions:  # (the user's -W or PYTHONWARNINGS win)
        warnings.simplefilter("ignore")
        os.environ["PYTHONWARNINGS"] = "ignore"  # and in worker processes

import re  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Annotated  # noqa: E402

import typer  # noqa: E402
from typer import Argument, Option  # noqa: E402

app = typer.Typer(
    name="cpod",
    help="Simulate the C-Pod, a one-legged runner with RHex's half-circular compliant leg.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain: "[m]" is a unit, not markup
)

_ADDRESS = re.compile(r"^([a-z]+://)?[^\s/:]+:\d+$")
PLOT_FORMATS = (".png", ".pdf", ".svg")


class CommandFailed(Exception):
    """A command's end: one line ``command: line`` on stderr, and an exit code."""

    def __init__(self, command: str, line: str, code: int) -> None:
        super().__init__(line)
        self.command, self.line, self.code = command, line, code


def InputError(command: str, message: str) -> CommandFailed:  # noqa: N802 (raised like a class)
    """Bad input from the user: ``command: error: message``, exit code 2."""
    return CommandFailed(command, f"error: {message}", 2)


def _version(value: bool) -> None:
    if value:
        from cpod import __version__

        typer.echo(f"cpod {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    """Simulate the C-Pod, a one-legged runner with RHex's half-circular compliant leg."""


@app.command()
def stride(
    height: Annotated[float, Option(help="Apex hip height [m], > 0.")],
    speed: Annotated[float, Option(help="Apex horizontal speed [m/s].")],
    angle: Annotated[float, Option(help="Touchdown leg angle [deg]; > 0 puts the contact ahead.")],
    toe_to_rolling: Annotated[
        bool, Option("--toe-to-rolling", help="Let toe stance switch back to rolling.")
    ] = False,
    as_json: Annotated[bool, Option("--json", help="Print the result as strict JSON.")] = False,
    plot: Annotated[
        Path | None,
        Option(
            help="Draw the stride (Fig. 2 style) into this .png, .pdf or .svg file, sampled "
            "every 1 ms: a stride of more than 2,000,000 samples (about 2,000 s) is refused."
        ),
    ] = None,
    model: Annotated[str, Option(help="cpod (the half-circular leg) or slip.")] = "cpod",
    mass: Annotated[float, Option(help="Body mass [kg].")] = 1.5,
    r0: Annotated[
        float | None, Option("--r0", help="C-Pod: uncompressed leg radius [m]. [default: 0.19]")
    ] = None,
    EI: Annotated[
        float | None,
        Option("--EI", help="C-Pod: leg bending stiffness [N m^2]. [default: 2.7859]"),
    ] = None,
    leg_length: Annotated[
        float | None, Option(help="SLIP: leg rest length [m]. [default: 0.38]")
    ] = None,
    stiffness: Annotated[
        float | None, Option(help="SLIP: leg stiffness [N/m]. [default: 258.6, 2 EI / (pi r0^3)]")
    ] = None,
    g: Annotated[float, Option("--g", help="Gravity [m/s^2].")] = 9.81,
    damping: Annotated[float, Option(help="Leg damping [N s/m], >= 0.")] = 0.0,
    hip_torque: Annotated[float, Option(help="Hip torque in stance [N m].")] = 0.0,
    touchdown_angle: Annotated[
        str,
        Option(help="C-Pod: --angle is the leg's (leg) or the hip-contact line's (virtual_leg)."),
    ] = "leg",
    integrator: Annotated[str, Option(help="fast (compiled) or scipy (solve_ivp).")] = "fast",
) -> None:
    """Simulate one apex-to-apex stride and print what happened.

    A physical outcome, however extreme the input, is the printed status (exit code
    0); a value that is not finite or out of range, or whose apex energy, fall time
    or leg stiffness overflows, is one line on stderr and exit code 2.
    """
    from cpod.params import ParameterError, model_params
    from cpod.sim.stride import simulate_stride
    from cpod.sim.summary import format_stride
    from cpod.sim.trajectory import MAX_TRAJECTORY_SAMPLES, TrajectoryTooLong

    command = "cpod stride"
    if plot is not None and (plot.suffix.lower() not in PLOT_FORMATS or plot.is_dir()):
        raise InputError(
            command, f"--plot {plot}: give a file name ending in {', '.join(PLOT_FORMATS)}"
        )
    try:
        params = model_params(
            model, mass=mass, g=g, damping=damping, hip_torque=hip_torque,
            r0=r0, EI=EI, leg_length=leg_length, stiffness=stiffness,
        )  # fmt: skip
        result = simulate_stride(
            height,
            speed,
            angle,
            params,
            toe_to_rolling,
            plot is not None,
            integrator=integrator,
            touchdown_angle=touchdown_angle,
        )
    except TrajectoryTooLong as error:
        too_long = f"{error.samples:.4g} samples 1 ms apart, at most {MAX_TRAJECTORY_SAMPLES:,}"
        raise InputError(command, f"--plot: the stride is too long to draw: {too_long}") from None
    except ParameterError as error:
        raise InputError(command, str(error)) from None
    if plot is not None:
        from cpod.report.stride_plot import save_stride_plot

        try:
            save_stride_plot(result, params, plot)
        except OSError as error:
            why = error.strerror or error
            raise InputError(command, f"--plot {plot}: cannot write: {why}") from None
    if as_json:
        import json

        typer.echo(json.dumps(result.to_dict(), indent=2, allow_nan=False))
    else:
        typer.echo(format_stride(height, speed, angle, result))
        if plot is not None:
            typer.echo(f"plot        {plot}")


@app.command()
def sweep(
    config: Annotated[Path, Argument(help="The sweep's YAML config.", show_default=False)],
    out: Annotated[Path | None, Option(help="Output folder [default: results/<name>].")] = None,
    workers: Annotated[
        int | None, Option(help="Workers [default: every core; with --address, its threads].")
    ] = None,
    executor: Annotated[
        str | None, Option(help="thread, process or dask [default: thread; scipy: process].")
    ] = None,
    address: Annotated[
        str | None, Option(help="Dask scheduler, e.g. tcp://HOST:8786 (with --executor dask).")
    ] = None,
    chunk_size: Annotated[
        int | None, Option(help="Chunk size, in strides [default: 8000].")
    ] = None,
    force: Annotated[bool, Option("--force", help="Replace results of another config.")] = False,
    quiet: Annotated[bool, Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Run (or resume) a config-driven sweep of strides into strides.parquet/.csv.

    Ends with one summary line.  A bad config or flag, or an output folder that holds
    another config's results, files cpod did not write or another sweep, is one line
    and exit code 2; a disk failing or a chunk that keeps failing, one line and exit
    code 1; Ctrl-C or SIGTERM saves the finished chunks (run the same command again
    to finish), one line and exit code 130 or 143.
    """
    from cpod.sweep import executors, runner
    from cpod.sweep.config import ConfigError, load_config
    from cpod.sweep.folder import FolderRefused

    command = "cpod sweep"
    chunk_size = runner.DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    for bad, problem in (
        (executor not in (None, *executors.EXECUTORS),
         f"--executor must be one of {', '.join(executors.EXECUTORS)}, got {executor!r}"),
        (address is not None and executor != "dask", "--address needs --executor dask"),
        (address is not None and not _ADDRESS.match(address),
         f"--address must look like tcp://HOST:PORT, got {address!r}"),
        (workers is not None and workers < 1, f"--workers must be >= 1, got {workers}"),
        (chunk_size < 1, f"--chunk-size must be >= 1, got {chunk_size}"),
    ):  # fmt: skip
        if bad:
            raise InputError(command, problem)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", executors.ExecutorWarning)
            warnings.showwarning = lambda message, *_: typer.echo(
                f"{command}: warning: {message}", err=True
            )
            report = runner.run_sweep(
                load_config(config), out, workers=workers or executors.default_workers(),
                executor=executor, address=address, chunk_size=chunk_size, force=force,
                quiet=quiet,
            )  # fmt: skip
    except (
        ConfigError, FolderRefused, runner.SweepRefused, runner.SweepSetupError,
        executors.ExecutorUnavailable,
    ) as error:  # fmt: skip
        raise InputError(command, str(error)) from None
    except runner.SweepWorkersFailing as error:
        raise CommandFailed(command, f"error: {error}", 1) from None
    except runner.SweepInterrupted as error:
        raise CommandFailed(command, str(error), 128 + error.signum) from None
    except OSError as error:  # the disk failed under the sweep (full, gone): what is saved stays
        raise _disk_failed(command, error) from None
    typer.echo(report.summary())


@app.command(short_help="Rebuild Table 2, Fig. 3 and a Fig. 2 from sweep results.")
def report(
    results: Annotated[
        list[Path] | None,
        Argument(help="Results folders [default: all under results/].", show_default=False),
    ] = None,
    out: Annotated[
        Path | None,
        Option(help="Where to write [default: each results folder; with several, OUT/<name>]."),
    ] = None,
    by: Annotated[str | None, Option(help="Split the tables and Fig. 3 by this parameter.")] = None,
    groups: Annotated[
        bool, Option("--groups", help="Fig. 3: one series per stride group too.")
    ] = False,
) -> None:
    """Rebuild the paper's Table 2 and Fig. 3 (and a Fig. 2) from sweep results.

    A folder without results or failing a check is one line and exit code 2; a disk
    failing, one line and exit code 1.
    """
    from cpod.report.report import ReportError, make_reports, results_folders

    command = "cpod report"
    folders = list(results) if results else results_folders()
    if not folders:
        raise InputError(command, "no results found under results/ (run cpod sweep first)")
    try:
        made = make_reports(folders, out, by=by, groups=groups)
    except ReportError as error:
        raise InputError(command, str(error)) from None
    except OSError as error:
        raise _disk_failed(command, error) from None
    for one in made:
        typer.echo(one.markdown)
        typer.echo("wrote " + ", ".join(str(p) for p in one.files) + "\n")


def _disk_failed(command: str, error: OSError) -> CommandFailed:
    where = f"{error.filename}: " if error.filename else ""
    return CommandFailed(command, f"error: {where}{error.strerror or error}", 1)


def _run(args: list[str]) -> int:
    """The app on ``args``: its exit code, or CommandFailed for one line."""
    try:
        code = app(args=args, prog_name="cpod", standalone_mode=False)
    except typer.TyperException as error:  # usage errors: bad or missing flags, values
        if type(error).__name__ == "NoArgsIsHelpError":  # bare `cpod`: the help, as click does
            error.show()
            return 2
        path = getattr(getattr(error, "ctx", None), "command_path", "cpod")
        raise CommandFailed(path, f"error: {error.format_message()}", 2) from None
    return code if isinstance(code, int) else 0


def main(argv: list[str] | None = None) -> None:
    """Run the ``cpod`` command on ``argv`` (default: the process's arguments); raises
    SystemExit with the exit code: 0 done, 1 a disk or the workers failed, 2 bad input,
    128 + the signal's number for SIGINT or SIGTERM (each but 0 after one line)."""
    args = sys.argv[1:] if argv is None else list(argv)
    with _quiet_libraries():
        try:
            code = _run(args)
        except CommandFailed as error:
            _say(f"{error.command}: {error.line}")
            code = error.code
    _done()
    raise SystemExit(code)


@contextmanager
def _quiet_libraries() -> Iterator[None]:
    """While main() runs: no library warnings, nor log records no handler takes
    (matplotlib's), on stderr."""
    import logging

    root, handler = logging.getLogger(), logging.NullHandler()
    root.addHandler(handler)
    try:
        with warnings.catch_warnings():
            if not _COMMAND_PROCESS:
                warnings.simplefilter("ignore")
            yield
    finally:
        root.removeHandler(handler)
