"""`cpod stride` and the CLI's conventions: one-line errors, exit code 2, --version."""

import json
import subprocess
import sys

import pytest

from cpod import __version__
from cpod.cli import main


def run_cli(capsys, *args):
    with pytest.raises(SystemExit) as exit_info:
        main(list(args))
    captured = capsys.readouterr()
    return exit_info.value.code, captured.out, captured.err


def test_stride_summary(capsys):
    code, out, err = run_cli(
        capsys, "stride", "--height", "0.346101", "--speed", "1.437387", "--angle", "43.8381"
    )
    assert code == 0 and err == ""
    assert "status      ok" in out
    assert "rolling>toe  (both)" in out
    assert "PE 2.78791 %" in out


def test_stride_json_has_every_field(capsys):
    code, out, _ = run_cli(
        capsys,
        "stride",
        "--height",
        "0.299879",
        "--speed",
        "-1.375502",
        "--angle",
        "-38.5322",
        "--toe-to-rolling",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    for key in (
        "status",
        "phases",
        "stride_class",
        "E0",
        "E1",
        "PE",
        "apex_height_next",
        "apex_speed_next",
        "t_stance",
        "message",
        "touchdown",
        "liftoff",
    ):
        assert key in data
    assert data["phases"] == "toe>rolling>toe" and data["stride_class"] == "both"
    assert abs(data["PE"] - 1.08023) < 1e-5


def test_stride_json_of_an_infeasible_stride_uses_null(capsys):
    code, out, _ = run_cli(
        capsys, "stride", "--height", "0.3", "--speed", "1", "--angle", "10", "--json"
    )
    data = json.loads(out)
    assert code == 0 and data["status"] == "infeasible" and data["PE"] is None


def test_stride_plot_writes_a_png(capsys, tmp_path):
    stride = ["stride", "--height", "0.346101", "--speed", "1.437387", "--angle", "43.8381"]
    path = tmp_path / "stride.png"
    code, out, _ = run_cli(capsys, *stride, "--plot", str(path))
    assert code == 0 and f"plot        {path}" in out
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same stride draws the same bytes (no timestamps or versions in the file)
    again = tmp_path / "again.png"
    run_cli(capsys, *stride, "--plot", str(again))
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
            [
                "stride",
                "--height",
                "0.4",
                "--speed",
                "1",
                "--angle",
                "3",
                "--plot",
                "/no/such/x.png",
            ],
            "--plot",
        ),
        (["nonsense"], "nonsense"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, args, words):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("cpod") and "error:" in err and words in err
    assert "Traceback" not in err


def test_version_and_help_from_the_installed_command():
    version = subprocess.run(
        [sys.executable, "-m", "cpod", "--version"], capture_output=True, text=True, check=True
    )
    assert version.stdout.strip() == f"cpod {__version__}"
    helptext = subprocess.run(
        [sys.executable, "-m", "cpod", "stride", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "--toe-to-rolling" in helptext.stdout and "--plot" in helptext.stdout


def test_import_and_help_compile_nothing():
    probe = (
        "import sys, cpod, cpod.cli; "
        "print(int(any(m == 'numba' or m.startswith('numba.') for m in sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


@pytest.mark.parametrize("plot", ["out.xyz", "", "."])
def test_plot_needs_a_picture_file_name(capsys, tmp_path, plot):
    code, _, err = run_cli(
        capsys,
        "stride",
        "--height",
        "0.36",
        "--speed",
        "0.7",
        "--angle",
        "35",
        "--plot",
        str(tmp_path / plot) if plot else plot,
    )
    assert code == 2 and "--plot" in err and len(err.strip().splitlines()) == 1


def test_sweep_chunk_size_default_is_the_runners():
    """The CLI states the default itself (importing the runner would slow --help)."""
    import inspect

    from cpod.cli import sweep
    from cpod.sweep.runner import DEFAULT_CHUNK_SIZE

    assert inspect.signature(sweep).parameters["chunk_size"].default == DEFAULT_CHUNK_SIZE
