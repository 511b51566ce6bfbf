"""A stop is prompt: Ctrl-C or SIGTERM ends a command within about a second, keeps
what is finished, and leaves no temporary file behind (issue 19, item 11)."""

import os
import signal
import subprocess
import sys
import time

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
