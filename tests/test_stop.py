"""A stop is prompt: Ctrl-C or SIGTERM ends a command within about a second, keeps
what is finished, and leaves no temporary file behind (issue 19, item 11)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cpod.partial_files import remove_partial_files, removed_if_stopped


def wait_for(found, proc: subprocess.Popen, what: str, seconds: float = 120):
    deadline = time.time() + seconds
    while not (result := found()):
        assert proc.poll() is None, (what, proc.communicate())
        assert time.time() < deadline, f"no {what} in {seconds} s"
        time.sleep(0.02)
    return result


# --- no temporary file left ---------------------------------------------------------


def test_a_stop_removes_the_temporary_files_of_what_is_being_written(tmp_path):
    from cpod.output_folder import write_atomic

    path, other = tmp_path / "fig.png", tmp_path / ".fig.png.1.0123456789abcdef.tmp"
    other.write_bytes(b"not this process's, nor a temporary_path name")
    removed = []

    class Stopped(Exception):
        pass

    def write(handle):
        handle.write(b"half")
        removed.extend(remove_partial_files())  # (what the command's stop calls)
        raise Stopped  # (the command's stop ends the process instead)

    with removed_if_stopped(path), pytest.raises(Stopped):
        write_atomic(path, write)
    assert len(removed) == 1 and removed[0].name.startswith(f".fig.png.{os.getpid()}.")
    assert remove_partial_files() == []  # (nothing is being written any more)
    assert sorted(tmp_path.iterdir()) == [other]


def test_a_signal_while_a_gif_is_written_leaves_no_temporary_file(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    run = ["run", "--height", "0.404", "--speed", "0.628", "--angle", "30", "--strides",
           "12", "--damping", "1", "--hip-torque", "0.02", "--controller",
           "raibert:angle0=30,gain=40,target_speed=0.6282602"]  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-m", "cpod", *run, "--animate", str(out / "r.gif")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    wait_for(lambda: list(out.glob(".r.gif.*")), proc, "temporary file of r.gif")
    time.sleep(0.3)  # (some frames in it)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT, err
    assert err == "cpod run: interrupted\n"
    assert list(out.iterdir()) == []


# --- a sweep stops within about a second ----------------------------------------------

# 100 runs that fall at once (chunk 1), then 100 of 10,000 strides each (about 0.1 to
# 1 s a run): the old stop waited for the whole second chunk, 10 to 100 s.
LONG_RUNS = """
name: long-runs
params: {damping: 1.0, hip_torque: 0.02}
run:
  strides: 10000
  controller: {kind: raibert, angle0: 30.0, gain: 40.0, target_speed: 0.6282602}
grid:
  height: [0.2, 0.404]
  speed: {start: 0.6, stop: 0.65, num: 100}
  angle: [30.0]
"""


def chunk_names(out: Path) -> list[str]:
    return sorted(p.name for p in (out / "chunks").iterdir()) if (out / "chunks").is_dir() else []


def test_a_stop_of_long_runs_is_prompt_and_keeps_the_finished_chunks(tmp_path):
    (tmp_path / "long.yaml").write_text(LONG_RUNS)
    out = tmp_path / "o"
    args = [sys.executable, "-m", "cpod", "sweep", str(tmp_path / "long.yaml"), "--out",
            str(out), "--workers", "1", "--chunk-size", "100", "--executor", "thread",
            "--quiet"]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = wait_for(lambda: [n for n in chunk_names(out) if n.startswith("rows-")], proc,
                     "first chunk")  # fmt: skip
    assert first[0].startswith("rows-000000000000-000000000100-"), first
    time.sleep(0.5)  # (the long runs under way)
    proc.send_signal(signal.SIGINT)
    stopped = time.monotonic()
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError("the sweep did not stop within 30 s of Ctrl-C") from None
    took = time.monotonic() - stopped
    assert proc.returncode == 128 + signal.SIGINT, err
    assert took < 10, f"{took:.1f} s"  # (generous: about a run's time)
    assert err.count("\n") == 1 and "interrupted: 100 of 200 strides are saved" in err, err
    assert chunk_names(out) == ["plan.json", first[0]]  # (no half chunk, no temporary file)


def test_a_second_signal_is_not_ignored():
    from cpod.sweep import schedule

    before = list(schedule.STOPPED_BY)
    try:
        with schedule.stop_signals_noted() as signals:
            signal.raise_signal(signal.SIGINT)  # the first: noted, the sweep stops
            assert signals.requested()
            with pytest.raises(KeyboardInterrupt):  # the second: what it was without
                signal.raise_signal(signal.SIGINT)
    finally:
        schedule.STOPPED_BY[:] = before


@pytest.mark.parametrize("name", ["quick", "survival-cpod-raibert"])
def test_the_rows_do_not_depend_on_how_many_go_to_the_kernel_at_once(monkeypatch, name):
    from cpod.gait.run_config import run_settings
    from cpod.sweep import chunks
    from cpod.sweep.config import load_config, stride_options
    from cpod.sweep.initial_conditions import chunk_inputs

    config = load_config(Path(__file__).parent.parent / "configs" / f"{name}.yaml")
    settings = run_settings(config.resolved.get("run"))
    run = None if settings is None else chunks.RunSpec(*settings)
    inputs, options = chunk_inputs(config, 0, 60), stride_options(config)
    whole = chunks._simulate(inputs, options, run)
    monkeypatch.setattr(chunks, "STRIDES_PER_CALL", 7 * (1 if run is None else run.strides))
    assert chunks.rows_per_call(options, run) == 7
    cut = chunks._simulate(inputs, options, run)
    assert whole[0].tobytes() == cut[0].tobytes()
    assert (whole[1] is None) == (run is None)
    assert run is None or whole[1].tobytes() == cut[1].tobytes()


def test_a_second_signal_ends_the_sweep_at_once_with_its_line(tmp_path):
    (tmp_path / "long.yaml").write_text(LONG_RUNS)
    out = tmp_path / "o"
    args = [sys.executable, "-m", "cpod", "sweep", str(tmp_path / "long.yaml"), "--out",
            str(out), "--workers", "1", "--chunk-size", "100", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: [n for n in chunk_names(out) if n.startswith("rows-")], proc, "a chunk")
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # (the user will not wait; nor does the sweep)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGINT, err
    assert err.count("\n") == 1 and "interrupted: 100 of 200 strides are saved" in err, err
    assert sorted(p.name for p in out.iterdir()) == [".cpod.lock", "chunks"]  # (no temporary)
    assert len(chunk_names(out)) == 2  # (the plan, the finished chunk)
