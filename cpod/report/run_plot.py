"""Pictures of a run: the runner's path with the apex height and speed per stride,
and an animation of the body and its leg (the real arc, or SLIP's spring)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cpod.gait.runs import RunResult  # noqa: E402
from cpod.models import model_of  # noqa: E402
from cpod.models.cpod import Params  # noqa: E402
from cpod.models.slip import Params as SlipParams  # noqa: E402
from cpod.output_folder import write_atomic  # noqa: E402
from cpod.partial_files import removed_if_stopped  # noqa: E402
from cpod.report.gif_writer import StreamingGifWriter  # noqa: E402
from cpod.report.stride_plot import PHASE_COLOURS, leg_points, save_figure  # noqa: E402

FRAMES_PER_SECOND = 30  # of simulated time
MAX_FRAMES = 3000  # 100 s of run: a longer one is refused (AnimationTooLong)
PATH_SECONDS = 3.0  # the path drawn behind the body, in simulated seconds


class AnimationTooLong(ValueError):
    """A run of more than MAX_FRAMES frames' time."""


def save_run_plot(result: RunResult, path: Path | str) -> Path:
    """The runner's path over all strides (coloured by phase) above the apex height
    and speed of each stride; needs the run's trajectory."""
    traj = _trajectory(result)
    fig, (top, low) = plt.subplots(2, 1, figsize=(8, 5.6), dpi=120, height_ratios=(1.3, 1))
    try:
        top.plot(traj.x, traj.y, color="0.3", lw=0.8)
        for phase, part in traj.groupby("phase", sort=False):
            top.plot(part.x, part.y, ".", ms=1.2, color=PHASE_COLOURS[phase], label=phase)
        top.axhline(0.0, color="0.3", lw=1.0)
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        top.legend(loc="upper right", fontsize=8, markerscale=6)
        top.set_title(f"{result.status}: {result.n_ok} of {len(result.strides)} strides reached "
                      "their next apex", fontsize=9)  # fmt: skip
        strides = result.strides
        low.plot(strides.stride, strides.height, "o-", color="tab:blue", label="apex height [m]")
        low.set_xlabel("stride")
        low.set_ylabel("apex height [m]", color="tab:blue")
        right = low.twinx()
        right.plot(strides.stride, strides.speed, "s--", color="tab:red", label="apex speed")
        right.set_ylabel("apex speed [m/s]", color="tab:red")
        fig.tight_layout()
        return save_figure(fig, Path(path))
    finally:
        plt.close(fig)


def _trajectory(result: RunResult):
    if result.trajectory is None:
        raise ValueError("the run has no trajectory: simulate it with trajectory=True")
    return result.trajectory


def frame_times(result: RunResult) -> np.ndarray:
    """The simulated times of the animation's frames, FRAMES_PER_SECOND per second;
    AnimationTooLong beyond MAX_FRAMES."""
    traj = _trajectory(result)
    end = float(traj.t.iloc[-1])
    n = int(end * FRAMES_PER_SECOND) + 1
    if n > MAX_FRAMES:
        raise AnimationTooLong(
            f"the run lasts {end:.4g} s: more than {MAX_FRAMES // FRAMES_PER_SECOND} s, "
            f"{MAX_FRAMES:,} frames, to animate; give fewer strides"
        )
    return np.linspace(0.0, end, max(n, 2))


def save_run_animation(
    result: RunResult, params: Params | SlipParams, path: Path | str
) -> tuple[Path, int]:
    """An animated GIF of the run: the body, its leg as drawn in Fig. 2, the phase;
    returns the path and the number of frames.  Each frame is written as it is drawn
    (StreamingGifWriter): memory does not grow with the run's length."""
    traj = _trajectory(result)
    times = frame_times(result)
    t = traj.t.to_numpy()
    rows = np.minimum(np.searchsorted(t, times), len(traj) - 1)
    first = np.searchsorted(t, times - PATH_SECONDS)  # (the recent path only: frames cost O(1))
    xs_all, ys_all = traj.x.to_numpy(), traj.y.to_numpy()
    scale = model_of(params).length_unit_m(params)  # lengths of the picture
    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=90)
    path = Path(path)
    try:
        ax.axhline(0.0, color="0.3", lw=1.0)
        ax.set_aspect("equal")
        ax.set_ylim(-0.1 * scale, float(traj.y.max()) + 0.5 * scale)
        (leg,) = ax.plot([], [], lw=2.5)
        (body,) = ax.plot([], [], "o", color="black", ms=9)
        (path_line,) = ax.plot([], [], color="0.6", lw=0.8)
        label = ax.text(0.02, 0.9, "", transform=ax.transAxes, fontsize=9)
        ax.set_xlabel("x [m]")

        def draw(i: int):
            row = traj.iloc[rows[i]]
            xs, ys = leg_points(row, params)
            leg.set_data(xs, ys)
            leg.set_color(PHASE_COLOURS[row.phase])
            body.set_data([row.x], [row.y])
            path_line.set_data(xs_all[first[i] : rows[i] + 1], ys_all[first[i] : rows[i] + 1])
            ax.set_xlim(row.x - 3 * scale, row.x + 3 * scale)
            label.set_text(f"t {times[i]:.2f} s   stride {int(row.stride)}   {row.phase}")
            return leg, body, path_line, label

        def write(handle) -> None:  # (each frame written as it is drawn: memory O(1))
            writer = StreamingGifWriter(fps=FRAMES_PER_SECOND)
            with writer.saving(fig, handle, fig.dpi):
                for i in range(len(times)):
                    draw(i)
                    writer.grab_frame()

        # written aside and renamed: a killed run leaves the old file or the new one, a
        # stopped one (SIGINT, SIGTERM) no temporary file either
        with removed_if_stopped(path):
            write_atomic(path, write)
    finally:
        plt.close(fig)
    return path, len(times)
