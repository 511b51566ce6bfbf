"""The ``cpod`` command line.  Thin: each command parses, calls one function, prints.

Every error from bad input is one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import re
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from cpod import __version__
from cpod.params import ParameterError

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


class InputError(Exception):
    """Bad input from the user: reported as one line, exit code 2."""

    def __init__(self, command: str, message: str) -> None:
        super().__init__(message)
        self.command = command


def _version(value: bool) -> None:
    if value:
        typer.echo(f"cpod {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Show the version and exit."
        ),
    ] = False,
) -> None:
    """Simulate the C-Pod, a one-legged runner with RHex's half-circular compliant leg."""


@app.command()
def stride(
    height: Annotated[float, typer.Option(help="Apex hip height [m].")],
    speed: Annotated[float, typer.Option(help="Apex horizontal speed [m/s].")],
    angle: Annotated[
        float, typer.Option(help="Touchdown leg angle [deg]; > 0 puts the contact ahead.")
    ],
    toe_to_rolling: Annotated[
        bool, typer.Option("--toe-to-rolling", help="Let toe stance switch back to rolling.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
    plot: Annotated[
        Path | None, typer.Option(help="Draw the stride (Fig. 2 style) to this PNG file.")
    ] = None,
    mass: Annotated[float, typer.Option(help="Body mass [kg].")] = 1.5,
    r0: Annotated[float, typer.Option("--r0", help="Uncompressed leg radius [m].")] = 0.19,
    EI: Annotated[float, typer.Option("--EI", help="Leg bending stiffness [N m^2].")] = 2.7859,
    g: Annotated[float, typer.Option("--g", help="Gravity [m/s^2].")] = 9.81,
    integrator: Annotated[str, typer.Option(help="fast (compiled) or scipy (solve_ivp).")] = "fast",
) -> None:
    """Simulate one apex-to-apex stride and print what happened."""
    from cpod.params import Params
    from cpod.sim.stride import simulate_stride
    from cpod.sim.summary import format_stride

    if plot is not None and (plot.suffix.lower() not in PLOT_FORMATS or plot.is_dir()):
        raise InputError(
            "cpod stride", f"--plot {plot}: give a file name ending in {', '.join(PLOT_FORMATS)}"
        )
    try:
        params = Params(mass=mass, r0=r0, EI=EI, g=g)
        result = simulate_stride(
            height,
            speed,
            angle,
            params,
            toe_to_rolling,
            trajectory=plot is not None,
            integrator=integrator,
        )
    except ParameterError as error:
        raise InputError("cpod stride", str(error)) from None
    if plot is not None:
        from cpod.report.stride_plot import save_stride_plot

        try:
            save_stride_plot(result, params, plot)
        except OSError as error:
            raise InputError(
                "cpod stride", f"--plot {plot}: cannot write: {error.strerror or error}"
            ) from None
    if as_json:
        typer.echo(json.dumps(result.to_dict(), indent=2))
    else:
        typer.echo(format_stride(height, speed, angle, result))
        if plot is not None:
            typer.echo(f"plot        {plot}")


@app.command()
def sweep(
    config: Annotated[Path, typer.Argument(help="The sweep's YAML config.", show_default=False)],
    out: Annotated[
        Path | None, typer.Option(help="Output folder [default: results/<name>].")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Worker threads or processes [default: every core; with --address, the "
            "scheduler's threads]."
        ),
    ] = None,
    executor: Annotated[
        str | None,
        typer.Option(
            help="thread, process or dask [default: thread; process for the scipy integrator].",
            show_default=False,
        ),
    ] = None,
    address: Annotated[
        str | None,
        typer.Option(help="Dask scheduler, e.g. tcp://HOST:8786 (with --executor dask)."),
    ] = None,
    chunk_size: Annotated[
        int, typer.Option(help="Most strides per chunk of work (the last are smaller).")
    ] = 8000,  # (runner.DEFAULT_CHUNK_SIZE; not imported here, so that --help stays quick)
    force: Annotated[
        bool, typer.Option("--force", help="Replace results of another config.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Run (or resume) a config-driven sweep of strides into strides.parquet/.csv."""
    from cpod.sweep.config import ConfigError, load_config
    from cpod.sweep.executors import (
        EXECUTORS,
        ExecutorUnavailable,
        ExecutorWarning,
        default_workers,
        wait_for_closing_pools,
    )
    from cpod.sweep.runner import SweepInterrupted, SweepRefused, SweepSetupError, run_sweep
    from cpod.sweep.schedule import SweepWorkersFailing

    command = "cpod sweep"
    if executor is not None and executor not in EXECUTORS:
        raise InputError(
            command, f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}"
        )
    if address is not None and executor != "dask":
        raise InputError(command, "--address needs --executor dask")
    if address is not None and not _ADDRESS.match(address):
        raise InputError(command, f"--address must look like tcp://HOST:PORT, got {address!r}")
    if workers is not None and workers < 1:
        raise InputError(command, f"--workers must be >= 1, got {workers}")
    if chunk_size < 1:
        raise InputError(command, f"--chunk-size must be >= 1, got {chunk_size}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", ExecutorWarning)
            warnings.showwarning = _warning_line(command)
            loaded = load_config(config)
            report = run_sweep(
                loaded,
                out,
                workers=workers or default_workers(),
                executor=executor,
                address=address,
                chunk_size=chunk_size,
                force=force,
                quiet=quiet,
            )
    except (ConfigError, SweepRefused, SweepSetupError, ExecutorUnavailable) as error:
        raise InputError(command, str(error)) from None
    except SweepWorkersFailing as error:
        typer.echo(f"{command}: error: {error}", err=True)
        raise SystemExit(1) from None
    except SweepInterrupted as error:
        typer.echo(f"{command}: {error}", err=True)
        raise SystemExit(128 + error.signum) from None
    except OSError as error:  # the disk failed under the sweep (full, gone): what is saved stays
        where = f"{error.filename}: " if error.filename else ""
        typer.echo(f"{command}: error: {where}{error.strerror or error}", err=True)
        raise SystemExit(1) from None
    typer.echo(report.summary())
    # The pool closes in the background; wait here, where Ctrl-C is still one line,
    # rather than in the interpreter's exit.
    wait_for_closing_pools()


@app.command()
def report(
    results: Annotated[
        list[Path] | None,
        typer.Argument(
            help="Sweep results folders [default: every one under results/].", show_default=False
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Where to write [default: each results folder itself]."),
    ] = None,
    by: Annotated[
        str | None, typer.Option(help="Split the tables and Fig. 3 by this parameter.")
    ] = None,
    groups: Annotated[
        bool, typer.Option("--groups", help="Fig. 3: one series per stride group too.")
    ] = False,
) -> None:
    """Rebuild the paper's Table 2 and Fig. 3 (and a Fig. 2) from sweep results."""
    from cpod.report.report import ReportError, make_report, results_folders

    command = "cpod report"
    folders = list(results) if results else results_folders()
    if not folders:
        raise InputError(command, "no results found under results/ (run cpod sweep first)")
    for folder in folders:
        target = out if out is None or len(folders) == 1 else out / folder.name
        try:
            made = make_report(folder, target, by=by, groups=groups)
        except ReportError as error:
            raise InputError(command, str(error)) from None
        typer.echo(made.markdown)
        typer.echo("wrote " + ", ".join(str(p) for p in made.files) + "\n")


def _warning_line(command: str):
    """warnings.showwarning for a command: the warning's text alone, one line."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        typer.echo(f"{command}: warning: {message}", err=True)

    return show


def _fail(command: str, message: str) -> None:
    typer.echo(f"{command}: error: {message}", err=True)
    raise SystemExit(2)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the app, turning every input error into one line."""
    try:
        code = app(args=argv, prog_name="cpod", standalone_mode=False)
    except typer.Abort:
        typer.echo("cpod: aborted", err=True)
        raise SystemExit(130) from None
    except InputError as error:
        _fail(error.command, str(error))
    except typer.TyperException as error:  # usage errors: bad or missing flags, values
        ctx = getattr(error, "ctx", None)
        if not error.format_message():  # bare `cpod`: the help was shown
            raise SystemExit(2) from None
        _fail(ctx.command_path if ctx is not None else "cpod", error.format_message())
    raise SystemExit(code if isinstance(code, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
