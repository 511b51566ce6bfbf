"""The `cpod` command: every exit says why, in one line on stderr, with its exit code
(2 bad input, 130/143 SIGINT/SIGTERM at any moment), strict JSON, no library
warnings on stderr, --version and --help."""

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from cpod import __version__
from cpod.cli import main
from cpod.sim.codes import STATUS_NAMES
from cpod.sim.trajectory import MAX_TRAJECTORY_SAMPLES

CPOD = str(Path(sys.executable).parent / "cpod")
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
STRIDE = ["stride", "--height", "0.346101", "--speed", "1.437387", "--angle", "43.8381"]


def run_cli(capsys, *args):
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    captured = capsys.readouterr()
    return exit_info.value.code, captured.out, captured.err


def strict_json(text):
    def refuse(constant):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def assert_one_error_line(err, command="cpod stride"):
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"{command}: error: ") and "Traceback" not in err


def test_stride_summary(capsys):
    code, out, err = run_cli(capsys, *STRIDE)
    assert code == 0 and err == ""
    assert "status      ok" in out
    assert "rolling>toe  (both)" in out
    assert "PE 2.78791 %" in out


def test_stride_json_has_every_field(capsys):
    code, out, _ = run_cli(
        capsys,
        *("stride", "--height", "0.299879", "--speed", "-1.375502", "--angle", "-38.5322"),
        *("--toe-to-rolling", "--json"),
    )
    assert code == 0
    data = strict_json(out)
    for key in (
        *("status", "phases", "stride_class", "E0", "E1", "PE", "apex_height_next"),
        *("apex_speed_next", "t_stance", "message", "touchdown", "liftoff"),
    ):
        assert key in data
    assert data["phases"] == "toe>rolling>toe" and data["stride_class"] == "both"
    assert abs(data["PE"] - 1.08023) < 1e-5


def test_stride_of_the_full_models(capsys, tmp_path):
    args = [*STRIDE[:7], "--damping", "1.5", "--hip-torque", "0.05", "--json"]
    code, out, _ = run_cli(capsys, *args)
    data = strict_json(out)
    assert code == 0 and data["W_damping"] > 0 and data["status"] == "ok"
    slip = ["stride", "--height", "0.42", "--speed", "1.2", "--angle", "20", "--model", "slip"]
    code, out, _ = run_cli(capsys, *slip, "--plot", str(tmp_path / "slip.png"))
    assert code == 0 and "phases      stance" in out and "ledger" in out
    assert (tmp_path / "slip.png").read_bytes()[:4] == b"\x89PNG"


def test_stride_json_of_an_infeasible_stride_uses_null(capsys):
    code, out, _ = run_cli(
        capsys, "stride", "--height", "0.3", "--speed", "1", "--angle", "10", "--json"
    )
    data = strict_json(out)
    assert code == 0 and data["status"] == "infeasible" and data["PE"] is None


def test_stride_plot_writes_a_png(capsys, tmp_path):
    path = tmp_path / "stride.png"
    code, out, _ = run_cli(capsys, *STRIDE, "--plot", str(path))
    assert code == 0 and f"plot        {path}" in out
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same stride draws the same bytes (no timestamps or versions in the file)
    again = tmp_path / "again.png"
    run_cli(capsys, *STRIDE, "--plot", str(again))
    assert again.read_bytes() == path.read_bytes()


@pytest.mark.parametrize(
    "args, words",
    [
        (["stride", "--height", "abc", "--speed", "1", "--angle", "3"], "--height"),
        (["stride", "--height", "-1", "--speed", "1", "--angle", "3"], "height must be > 0"),
        (["stride", "--height", "0.4", "--speed", "1"], "--angle"),
        (["stride", "--height", "0.4", "--speed", "1", "--angle", "91"], "angle"),
        (["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--mass", "0"], "mass"),
        (["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--bogus"], "--bogus"),
        (
            ["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--integrator", "rk4"],
            "integrator",
        ),
        (
            ["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--plot", "/no/x.png"],
            "--plot",
        ),
        (["stride", "--height", "1e308", "--speed", "1", "--angle", "3"], "apex energy"),
        (["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--g", "5e-324"], "fall"),
        (["nonsense"], "nonsense"),
        (["stride", "--height", "0.4", "--speed", "1", "--angle", "3", "--damping", "-1"], "damp"),
        ([*STRIDE[:7], "--model", "slip", "--r0", "0.2"], "r0 is not a parameter of model slip"),
        ([*STRIDE[:7], "--stiffness", "300"], "stiffness is not a parameter of model cpod"),
        ([*STRIDE[:7], "--model", "hopper"], "model must be one of cpod, slip"),
        ([*STRIDE[:7], "--touchdown-angle", "hip"], "touchdown_angle"),
        ([*STRIDE[:7], "--model", "slip", "--leg-length", "-1"], "leg_length"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, args, words):
    code, _, err = run_cli(capsys, *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("cpod") and "error:" in err and words in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "flag", ["--height", "--speed", "--angle", "--mass", "--r0", "--EI", "--g"]
)
@pytest.mark.parametrize("value", ["inf", "nan", "1e308", "-0", "-1e308", "0", "5e-324", "1e154"])
def test_a_hostile_value_of_any_stride_flag_is_a_status_or_one_line(capsys, flag, value):
    args = {"--height": "0.36", "--speed": "0.7", "--angle": "35", flag: value}
    code, out, err = run_cli(capsys, "stride", *[x for kv in args.items() for x in kv], "--json")
    if code == 0:
        assert err == "" and strict_json(out)["status"] in STATUS_NAMES
    else:
        assert code == 2 and out == ""
        assert_one_error_line(err)


@pytest.mark.parametrize("height", ["1e10", "1e154", "1e308"])
def test_plot_of_an_absurd_apex_is_one_line_at_once(capsys, tmp_path, height):
    started = time.monotonic()
    code, out, err = run_cli(
        capsys,
        *("stride", "--height", height, "--speed", "0.7", "--angle", "35"),
        *("--plot", str(tmp_path / "x.png")),
    )
    assert code == 2 and out == "" and time.monotonic() - started < 10
    assert_one_error_line(err)
    assert not (tmp_path / "x.png").exists()
    if height == "1e10":
        assert "--plot" in err and f"{MAX_TRAJECTORY_SAMPLES:,}" in err


def test_library_warnings_do_not_reach_stderr(capsys):
    # solve_ivp on this absurd stride trips numpy's overflow warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, out, err = run_cli(
            capsys,
            *("stride", "--height", "0.36", "--speed", "1e154", "--angle", "35"),
            *("--integrator", "scipy", "--json"),
        )
    assert code == 0 and err == "" and not caught
    assert strict_json(out)["status"] == "error"


@pytest.mark.parametrize("plot", ["out.xyz", "", "."])
def test_plot_needs_a_picture_file_name(capsys, tmp_path, plot):
    code, _, err = run_cli(
        capsys,
        *("stride", "--height", "0.36", "--speed", "0.7", "--angle", "35"),
        *("--plot", str(tmp_path / plot) if plot else plot),
    )
    assert code == 2 and "--plot" in err
    assert_one_error_line(err)


def test_help_and_bare_cpod(capsys):
    code, out, _ = run_cli(capsys, "stride", "--help")
    assert code == 0 and "--toe-to-rolling" in out and "--plot" in out
    assert f"{MAX_TRAJECTORY_SAMPLES:,} samples" in " ".join(out.split())
    code, out, err = run_cli(capsys)
    assert code == 2 and "Usage: cpod" in err and "error" not in err


def test_sweep_help_states_the_runners_chunk_size(capsys):
    from cpod.sweep.runner import DEFAULT_CHUNK_SIZE

    code, out, _ = run_cli(capsys, "sweep", "--help")
    assert code == 0 and f"[default: {DEFAULT_CHUNK_SIZE}]" in " ".join(out.split())


def test_version_from_the_installed_command():
    version = subprocess.run([CPOD, "--version"], capture_output=True, text=True, check=True)
    assert version.stdout.strip() == f"cpod {__version__}" and version.stderr == ""


def test_import_is_light():
    probe = (
        "import sys, cpod; light = not {'numpy', 'importlib.metadata'} & set(sys.modules); "
        "import cpod.cli; print(int(light), int('numba' in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1", "0"]


# --- signals, delivered to a real `cpod` process -----------------------------------------

needs_proc = pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs Linux /proc")


def _handlers_installed(pid):
    """cpod.cli's handlers are in: SIGTERM is caught (Python alone does not)."""
    status = Path(f"/proc/{pid}/status").read_text()
    caught = int(next(x for x in status.splitlines() if x.startswith("SigCgt:")).split()[1], 16)
    return bool(caught >> (signal.SIGTERM - 1) & 1)


def _loaded(library):
    """The process has mapped ``library``: it is importing what uses it."""
    return lambda pid: library in Path(f"/proc/{pid}/maps").read_text()


def _signalled(args, ready, signals, argv=None):
    """Start cpod, wait until ``ready(pid)``, send ``signals``; (code, stdout, stderr)."""
    proc = subprocess.Popen(
        argv or [CPOD, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 60
    try:
        while True:
            try:
                if ready(proc.pid):
                    break
            except (OSError, StopIteration):  # (the process is just starting or gone)
                pass
            assert proc.poll() is None, "cpod ended before the signal: " + proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.001)
        for signum in signals:
            proc.send_signal(signum)
            time.sleep(0.01)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return proc.returncode, out, err


def assert_interrupted(result, command, code):
    returncode, _, err = result
    assert returncode == code, err
    assert err == f"{command}: interrupted\n"


@needs_proc
def test_sigint_during_the_imports():
    result = _signalled(STRIDE, _handlers_installed, [signal.SIGINT])
    assert_interrupted(result, "cpod stride", 130)


@needs_proc
def test_sigint_then_sigterm_while_the_kernel_loads_is_one_line_and_130():
    result = _signalled(
        [*STRIDE, "--json"], _loaded("libllvmlite"), [signal.SIGINT, signal.SIGTERM]
    )
    assert_interrupted(result, "cpod stride", 130)


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    with pytest.raises(SystemExit) as exit_info:
        main(["sweep", str(CONFIGS / "quick.yaml"), "--out", str(out), "--quiet"])
    assert exit_info.value.code == 0
    return out


def test_report_shows_no_library_warnings(capsys, quick_results, tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, out, err = run_cli(capsys, "report", str(quick_results), "--out", str(tmp_path))
    assert code == 0 and err == "" and not caught
    assert "Table 2 from quick" in out and (tmp_path / "fig3.png").exists()


@needs_proc
def test_sigterm_while_cpod_report_draws(quick_results):
    table = quick_results / "table2.csv"
    table.unlink(missing_ok=True)
    result = _signalled(
        ["report", str(quick_results)], lambda pid: table.exists(), [signal.SIGTERM]
    )
    assert_interrupted(result, "cpod report", 143)


@needs_proc
def test_sigint_then_sigterm_while_a_sweep_runs(tmp_path):
    """The sweep's own line: its finished chunks (in DIR/chunks/) are kept."""
    chunks = tmp_path / "chunks"
    code, _, err = _signalled(
        ["sweep", str(CONFIGS / "table2.yaml"), "--out", str(tmp_path), "--chunk-size", "500"],
        lambda pid: chunks.is_dir() and len(list(chunks.iterdir())) > 2,
        [signal.SIGINT, signal.SIGTERM],
    )
    assert code == 130 and len(err.splitlines()) == 1, err
    assert err.startswith("cpod sweep: interrupted: ") and "saved" in err


@needs_proc
def test_sigterm_after_the_results_are_printed():
    """At the interpreter's exit (here: an exit hook that signals the process)."""
    script = (
        "import atexit, os, signal, sys\n"
        f"sys.argv = ['cpod', *{STRIDE!r}]\n"
        "from cpod.cli import main\n"
        "atexit.register(os.kill, os.getpid(), signal.SIGTERM)\n"
        "main()\n"
    )
    code, out, err = _signalled([], lambda pid: True, [], argv=[sys.executable, "-c", script])
    assert "status      ok" in out
    assert_interrupted((code, out, err), "cpod stride", 143)


def test_cpod_leaves_no_handler_in_a_program_that_calls_main(capsys):
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    run_cli(capsys, "--version")
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert os.environ.get("PYTHONWARNINGS") != "ignore"


def test_an_error_naming_a_file_with_a_newline_is_still_one_line(capsys, tmp_path):
    (tmp_path / "odd\nname").write_text("mine")
    code, _, err = run_cli(capsys, "sweep", str(CONFIGS / "quick.yaml"), "--out", str(tmp_path))
    assert code == 2 and err.count("\n") == 1 and "odd\\nname" in err


# --- the environment is input too ----------------------------------------------------


def _every_command(tmp_path):
    run = ["run", *STRIDE[1:]]
    sweep = ["sweep", str(CONFIGS / "quick.yaml"), "--out", str(tmp_path / "s")]
    gaits = ["gaits", str(CONFIGS / "gaits-cpod-damped.yaml"), "--out", str(tmp_path / "g")]
    return [STRIDE, run, sweep, ["report", str(tmp_path / "s")], gaits]


@pytest.mark.parametrize(
    "name, value, words",
    [
        ("NUMBA_NUM_THREADS", "0", "must be a whole number >= 1, got '0'"),
        ("NUMBA_NUM_THREADS", "-3", "must be a whole number >= 1, got '-3'"),
        ("NUMBA_NUM_THREADS", "two", "must be a whole number >= 1, got 'two'"),
        (
            "NUMBA_CACHE_DIR",
            "/dev/null",
            "must be a folder cpod can write numba's cache in, got '/dev/null': not a folder",
        ),  # fmt: skip
        ("NUMBA_OPT", "fast", "not a value numba can read, got 'fast'"),
    ],
)
def test_a_bad_environment_variable_is_one_line_in_every_command(tmp_path, name, value, words):
    env = {**os.environ, name: value}
    for args in _every_command(tmp_path)[: 5 if name == "NUMBA_NUM_THREADS" else 1]:
        done = subprocess.run([CPOD, *args], capture_output=True, text=True, env=env)
        command = f"cpod {args[0]}"
        assert done.returncode == 2 and done.stdout == "", done.stderr
        assert_one_error_line(done.stderr, command)
        assert done.stderr.strip() == f"{command}: error: environment variable {name}: {words}"
    assert not (tmp_path / "s").exists() and not (tmp_path / "g").exists()


def test_an_environment_variable_of_the_default_or_no_concern_is_not_refused(tmp_path):
    """Empty is unset; cpod draws with Agg whatever MPLBACKEND says."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "", "NUMBA_OPT": "", "MPLBACKEND": "no-such"}
    plot = tmp_path / "stride.png"
    done = subprocess.run(
        [CPOD, *STRIDE, "--plot", str(plot)], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0 and done.stderr == "" and plot.stat().st_size > 0


# --- one convention for every command ------------------------------------------------


def _writing_commands(out, results):
    """Each command, with ``out`` where it writes."""
    return [
        [*STRIDE, "--plot", f"{out}.png"],
        ["run", *STRIDE[1:], "--animate", f"{out}.gif"],
        ["sweep", str(CONFIGS / "quick.yaml"), "--out", str(out), "--quiet"],
        ["report", str(results), "--out", str(out)],
        ["gaits", str(CONFIGS / "gaits-cpod-damped.yaml"), "--out", str(out)],
    ]


@pytest.mark.parametrize("where", ["a file", "a name too long", "through a file"])
def test_the_same_mistake_is_the_same_exit_code_in_every_command(
    capsys, tmp_path, quick_results, where
):
    (tmp_path / "a-file").write_text("")
    (tmp_path / "a-file.png").mkdir()  # (a picture flag's own mistake: a folder)
    (tmp_path / "a-file.gif").mkdir()
    out = {"a file": tmp_path / "a-file", "a name too long": tmp_path / ("x" * 300),
           "through a file": tmp_path / "a-file" / "out"}[where]  # fmt: skip
    for args in _writing_commands(out, quick_results):
        code, out_text, err = run_cli(capsys, *args)
        assert code == 2, err
        assert_one_error_line(err, f"cpod {args[0]}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "a-file.gif", "a-file.png"]


@pytest.mark.parametrize(
    "args",
    [
        ["report", "results/table2", "--axes", "height"],
        ["report", "--out"],
        ["stride", "--height"],
        ["run", "--height", "1", "--speed", "0", "--angle", "0", "--strides"],
        ["sweep", "configs/quick.yaml", "--workers"],
        ["gaits"],
    ],
)
def test_every_usage_error_names_its_command(capsys, args):
    code, _, err = run_cli(capsys, *args)
    assert code == 2
    assert_one_error_line(err, f"cpod {args[0]}")


@pytest.mark.parametrize(
    "args",
    [
        ["run", *STRIDE[1:], "--controller", f"raibert:gain={'1' * 100_000},angle0=1,"
         "target_speed=1"],
        ["run", *STRIDE[1:], "--controller", f"energy:torque0={'x ' * 50_000}"],
        [*STRIDE, "--model", "m" * 100_000],
        ["sweep", "configs/quick.yaml", "--executor", "e" * 100_000],
        ["report", "QUICK", "--by", "b" * 100_000],
    ],
)  # fmt: skip
def test_a_value_echoed_in_an_error_is_cut_to_a_readable_length(capsys, quick_results, args):
    args = [str(quick_results) if arg == "QUICK" else arg for arg in args]
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and len(err) < 400, err[:400]
    assert_one_error_line(err, f"cpod {args[0]}")
    assert "..." in err


def test_the_stride_flags_defaults_are_the_records():
    """cpod.cli_support reads them from the records' source (no numba before the
    environment is checked): the same values the records have."""
    import dataclasses

    from cpod import Params, SlipParams, StrideOptions
    from cpod.cli_support import CPOD, OPTIONS, SLIP

    assert Params().as_dict() == CPOD and SlipParams().as_dict() == SLIP
    options = dataclasses.asdict(StrideOptions())
    assert {k: options[k] for k in OPTIONS} == OPTIONS and "integrator" in OPTIONS
