"""An animation is written frame by frame: its memory does not grow with the run, and
its file is the one matplotlib's PillowWriter would write."""

import weakref

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from PIL import Image  # noqa: E402

from cpod.report.gif_writer import StreamingGifWriter  # noqa: E402


def movie(tmp_path, writer, xs, name):
    fig, ax = plt.subplots(figsize=(2, 1.5), dpi=50)
    (line,) = ax.plot([0, 1], [0, 1])
    ax.set_xlim(0, 10)
    path = tmp_path / name
    try:
        with writer.saving(fig, path, fig.dpi):
            for x in xs:
                line.set_data([0, x], [0, 1])
                writer.grab_frame()
    finally:
        plt.close(fig)
    return path.read_bytes()


@pytest.mark.parametrize(
    "xs", [[1, 2, 3, 4, 5], [1, 1, 2, 2, 2, 3, 1], [3], [3, 3, 3], [1, 2, 2]]
)  # (changing frames, repeated ones, one frame, one repeated)
def test_a_streamed_gif_is_pillowwriters_byte_for_byte(tmp_path, xs):
    expected = movie(tmp_path, animation.PillowWriter(fps=30), xs, "pillow.gif")
    assert movie(tmp_path, StreamingGifWriter(fps=30), xs, "streamed.gif") == expected


def test_a_streamed_gif_goes_to_an_open_file_it_leaves_open(tmp_path):
    expected = movie(tmp_path, animation.PillowWriter(fps=30), [1, 2, 3], "pillow.gif")
    fig, ax = plt.subplots(figsize=(2, 1.5), dpi=50)
    (line,) = ax.plot([0, 1], [0, 1])
    ax.set_xlim(0, 10)
    writer = StreamingGifWriter(fps=30)
    with open(tmp_path / "streamed.gif", "wb") as handle:
        with writer.saving(fig, handle, fig.dpi):
            for x in [1, 2, 3]:
                line.set_data([0, x], [0, 1])
                writer.grab_frame()
        assert not handle.closed
    plt.close(fig)
    assert (tmp_path / "streamed.gif").read_bytes() == expected


def test_an_animation_holds_a_few_frames_whatever_its_length(tmp_path, monkeypatch):
    from cpod import Params
    from cpod.gait import simulate_run
    from cpod.report.run_plot import save_run_animation

    held = []  # the frames (PIL images) alive as each frame is drawn
    made = []  # weak references to every PIL image (one holds no cycle: it goes when let go)
    savefig, image_init = Figure.savefig, Image.Image.__init__

    def counting(self, *args, **kwargs):
        if kwargs.get("format") == "rgba":
            made[:] = [image for image in made if image() is not None]
            held.append(len(made))
        return savefig(self, *args, **kwargs)

    def tracked(self, *args, **kwargs):
        image_init(self, *args, **kwargs)
        made.append(weakref.ref(self))

    monkeypatch.setattr(Figure, "savefig", counting)
    monkeypatch.setattr(Image.Image, "__init__", tracked)
    run = simulate_run(0.36, 0.7, 35.0, 3, trajectory=True)
    _, frames = save_run_animation(run, Params(), tmp_path / "run.gif")
    assert frames >= 30 and len(held) >= frames  # (the old writer: one more per frame)
    assert max(held) - min(held) <= 4, held
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.n_frames >= 2
