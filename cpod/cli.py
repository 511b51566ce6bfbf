"""The ``cpod`` command line.  Thin: each command parses, calls one function, prints.

Every exit says why, in one line on stderr, never a traceback, the same in every
command: bad input (a flag, a file or folder name, a config, an environment variable
the command depends on) is ``cpod CMD: error: ...`` and exit code 2; a disk or the
workers failing, exit code 1; SIGINT (Ctrl-C) or SIGTERM at any moment, ``cpod CMD:
interrupted`` and exit code 130 or 143.  Each line names its command, usage errors
too, and a value it echoes is cut to a readable length (cpod.command.readable, where
the line is printed).  The libraries' warnings are not shown; cpod's own are one line
each.
"""

from __future__ import annotations

# First, before anything slow to import: from here on a signal stops the command.
from cpod.command import command_of, quiet_libraries, readable, say, work_done  # isort: skip

import re  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Annotated  # noqa: E402

import typer  # noqa: E402
from typer import Argument, Option  # noqa: E402

from cpod.cli_support import (  # noqa: E402
    APEX_FLAGS,
    MODEL_FLAGS,
    OUTPUT_FLAGS,
    PLOT_FORMATS,
    STRIDE_OPTION_FLAGS,
    CommandFailed,
    InputError,
    check_environment,
    disk_failed,
    flag,
    model_from_flags,
    picture,
    with_flags,
    write_picture,
)

app = typer.Typer(
    name="cpod",
    help="Simulate the C-Pod, a one-legged runner with RHex's half-circular compliant leg.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain: "[m]" is a unit, not markup
)

_ADDRESS = re.compile(r"^([a-z]+://)?[^\s/:]+:\d+$")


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


_STRIDE_PLOT = (
    "Draw the stride (Fig. 2 style) into this .png, .pdf or .svg file, sampled every 1 ms: "
    "a stride of more than 2,000,000 samples (about 2,000 s) is refused."
)
_RUN_PLOT = "Draw the path and the apex per stride into this .png, .pdf or .svg file."
_ANIMATE = "Animate the run into this .gif file (30 frames per second, up to 100 s)."
_CONTROLLER = (
    "fixed, raibert:angle0=A,gain=G,target_speed=V[,max_angle=M] (it sets each stride's "
    "angle), energy:torque0=T,gain=G,target_energy=E (its hip torque), raibert_energy "
    "(both: raibert's and energy_gain, torque0, target_energy) or linear:height0=...,"
    "speed0,angle0,torque0,k_angle_height,k_angle_speed[,k_torque_height,"
    "k_torque_speed] (cpod.gait.feedback designs one); deg, m, m/s, N m, J."
)


def _too_long(error) -> str:
    """A TrajectoryTooLong's samples, and the limit."""
    from cpod.sim.trajectory import MAX_TRAJECTORY_SAMPLES

    return f"{error.samples:.4g} samples 1 ms apart, at most {MAX_TRAJECTORY_SAMPLES:,}"


def _echo(result, as_json: bool, text, files: dict[str, Path | None]) -> None:
    """Print ``result`` as strict JSON, or as ``text()`` and each file written."""
    if as_json:
        import json

        typer.echo(json.dumps(result.to_dict(), indent=2, allow_nan=False))
        return
    typer.echo(text())
    for what, path in files.items():
        if path is not None:
            typer.echo(f"{what:<11} {path}")


@app.command()
@with_flags(
    *APEX_FLAGS, *OUTPUT_FLAGS, flag("plot", Path | None, "--plot", _STRIDE_PLOT, None),
    *MODEL_FLAGS,
)  # fmt: skip
def stride(**flags) -> None:
    """Simulate one apex-to-apex stride and print what happened.

    A physical outcome, however extreme the input, is the printed status (exit code
    0); a value that is not finite or out of range, or whose apex energy, fall time
    or leg stiffness overflows, is one line on stderr and exit code 2.
    """
    command = "cpod stride"
    check_environment(command)  # (before numba is imported)
    from cpod.params import ParameterError
    from cpod.sim.stride import simulate_stride
    from cpod.sim.summary import format_stride
    from cpod.sim.trajectory import TrajectoryTooLong

    plot, apex = flags["plot"], (flags["height"], flags["speed"], flags["angle"])
    picture(command, "--plot", plot, PLOT_FORMATS)
    params = model_from_flags(command, flags)
    options = {k: flags[k] for k in STRIDE_OPTION_FLAGS}
    try:
        result = simulate_stride(*apex, params, trajectory=plot is not None, **options)
    except TrajectoryTooLong as error:
        problem = f"--plot: the stride is too long to draw: {_too_long(error)}"
        raise InputError(command, problem) from None
    except ParameterError as error:
        raise InputError(command, str(error)) from None
    if plot is not None:
        from cpod.report.stride_plot import save_stride_plot

        write_picture(command, "--plot", plot, lambda: save_stride_plot(result, params, plot))
    _echo(result, flags["as_json"], lambda: format_stride(*apex, result), {"plot": plot})


@app.command()
@with_flags(
    *APEX_FLAGS,
    flag("strides", int, "--strides", "Strides to attempt, >= 1.", 10),
    flag("controller", str, "--controller", _CONTROLLER, "fixed"),
    *OUTPUT_FLAGS,
    flag("plot", Path | None, "--plot", _RUN_PLOT, None),
    flag("animate", Path | None, "--animate", _ANIMATE, None),
    *MODEL_FLAGS,
)
def run(**flags) -> None:
    """Simulate a run of strides, apex to apex, and print one line per stride.

    The run stops at the first stride that does not reach its next apex (a status,
    exit code 0).  Bad flags or controller settings are one line and exit code 2.
    """
    command = "cpod run"
    check_environment(command)  # (before numba is imported)
    from cpod.gait.runs import format_run
    from cpod.report.run_plot import AnimationTooLong, save_run_animation, save_run_plot

    plot, animate = flags["plot"], flags["animate"]
    picture(command, "--plot", plot, PLOT_FORMATS)
    picture(command, "--animate", animate, (".gif",))
    params = model_from_flags(command, flags)
    result = _simulate_run(command, flags, params)
    if plot is not None:
        write_picture(command, "--plot", plot, lambda: save_run_plot(result, plot))
    if animate is not None:
        try:
            write_picture(
                command, "--animate", animate, lambda: save_run_animation(result, params, animate)
            )
        except AnimationTooLong as error:
            raise InputError(command, f"--animate {animate}: {error}") from None
    files = {"plot": plot, "animation": animate}
    _echo(result, flags["as_json"], lambda: format_run(result), files)


def _simulate_run(command: str, flags: dict, params):
    """`cpod run`'s run (cpod.gait.runs.simulate_run), or InputError."""
    from cpod.gait.controllers import controller_from
    from cpod.gait.runs import simulate_run
    from cpod.params import ParameterError
    from cpod.sim.trajectory import TrajectoryTooLong

    plot, animate = flags["plot"], flags["animate"]
    apex = flags["height"], flags["speed"], flags["angle"]
    options = {k: flags[k] for k in STRIDE_OPTION_FLAGS}
    try:
        controller = controller_from(flags["controller"])
        drawn = plot is not None or animate is not None
        return simulate_run(
            *apex, flags["strides"], params, controller, trajectory=drawn, **options
        )
    except TrajectoryTooLong as error:
        which = "--plot/--animate" if plot and animate else "--plot" if plot else "--animate"
        raise InputError(command, f"{which}: the run is too long to draw ({_too_long(error)}): "
                         "give fewer --strides") from None  # fmt: skip
    except ParameterError as error:
        raise InputError(command, str(error)) from None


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
    command = "cpod sweep"
    check_environment(command)  # (before numba is imported)
    from cpod.output_folder import FolderRefused
    from cpod.sweep import executors, runner
    from cpod.sweep.config import ConfigError, load_config

    chunk_size = runner.DEFAULT_CHUNK_SIZE if chunk_size is None else chunk_size
    _check_sweep_flags(command, executor, address, workers, chunk_size)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", executors.ExecutorWarning)
            warnings.showwarning = lambda message, *_: typer.echo(
                readable(f"{command}: warning: {message}"), err=True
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
        raise disk_failed(command, error) from None
    typer.echo(report.summary())


def _check_sweep_flags(
    command: str, executor: str | None, address: str | None, workers: int | None, chunk_size: int
) -> None:
    """InputError for the first of `cpod sweep`'s flags that is bad."""
    from cpod.sweep import executors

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
    axes: Annotated[
        tuple[str, str] | None,
        Option(
            help="A sweep of runs: survival.png's x and y axes [default: the first two swept].",
            metavar="X Y",
        ),
    ] = None,
) -> None:
    """Rebuild the paper's Table 2 and Fig. 3 (and a Fig. 2) from sweep results.

    A folder without results or failing a check is one line and exit code 2; a disk
    failing, one line and exit code 1.
    """
    command = "cpod report"
    check_environment(command)  # (before numba is imported)
    from cpod.report.report import ReportError, make_reports, results_folders

    folders = list(results) if results else results_folders()
    if not folders:
        raise InputError(command, "no results found under results/ (run cpod sweep first)")
    try:
        made = make_reports(folders, out, by=by, groups=groups, axes=axes)
    except ReportError as error:
        raise InputError(command, str(error)) from None
    except OSError as error:
        raise disk_failed(command, error) from None
    for one in made:
        typer.echo(one.markdown)
        typer.echo("wrote " + ", ".join(str(p) for p in one.files) + "\n")


@app.command()
def gaits(
    config: Annotated[Path, Argument(help="The gait family's YAML config.", show_default=False)],
    out: Annotated[Path | None, Option(help="Output folder [default: results/<name>].")] = None,
) -> None:
    """Follow periodic gaits along one parameter into gaits.csv and gaits.png.

    Prints one line per gait and marks folds and stability changes.  A bad config,
    or no periodic gait near its guess, is one line and exit code 2.
    """
    command = "cpod gaits"
    check_environment(command)  # (before numba is imported)
    from cpod.gait.config import format_gaits, load_gaits_config
    from cpod.output_folder import FolderRefused
    from cpod.report.gaits import run_gaits
    from cpod.sweep.config import ConfigError

    try:
        loaded = load_gaits_config(config)
        table, files = run_gaits(loaded, out or Path("results") / loaded.name)
    except (ConfigError, FolderRefused) as error:
        raise InputError(command, str(error)) from None
    except OSError as error:
        raise disk_failed(command, error) from None
    typer.echo(format_gaits(table))
    typer.echo("wrote " + ", ".join(str(p) for p in files))


def _run(args: list[str]) -> int:
    """The app on ``args``: its exit code, or CommandFailed for one line."""
    try:
        code = app(args=args, prog_name="cpod", standalone_mode=False)
    except typer.TyperException as error:  # usage errors: bad or missing flags, values
        if type(error).__name__ == "NoArgsIsHelpError":  # bare `cpod`: the help, as click does
            error.show()
            return 2
        # (the command's, also for an error click raises without its context)
        path = getattr(getattr(error, "ctx", None), "command_path", "cpod")
        raise CommandFailed(
            command_of(args) if path == "cpod" else path, f"error: {error.format_message()}", 2
        ) from None
    except OSError as error:  # (any command's: a file name it cannot use, a disk failing)
        raise disk_failed(command_of(args), error) from None
    return code if isinstance(code, int) else 0


def main(argv: list[str] | None = None) -> None:
    """Run the ``cpod`` command on ``argv`` (default: the process's arguments); raises
    SystemExit with the exit code: 0 done, 1 a disk or the workers failed, 2 bad input,
    128 + the signal's number for SIGINT or SIGTERM (each but 0 after one line)."""
    args = sys.argv[1:] if argv is None else list(argv)
    with quiet_libraries():
        try:
            code = _run(args)
        except CommandFailed as error:
            say(f"{error.command}: {error.line}")
            code = error.code
    work_done()
    raise SystemExit(code)
