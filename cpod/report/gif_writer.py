"""An animated GIF written frame by frame as matplotlib draws them.

matplotlib's PillowWriter keeps every frame (about 1 MB each) until the end, and so
does Pillow's GIF ``save_all``, which compares each frame with the one before it and
merges a frame identical to it.  StreamingGifWriter does the same work on one frame at
a time, with Pillow's own steps (GifImagePlugin's frame helpers), so that its file is
PillowWriter's byte for byte; it holds at most the frame drawn, the one before it and
the one not yet written (whose duration grows while frames repeat it).
"""

from __future__ import annotations

from io import BytesIO
from typing import Any, BinaryIO

from matplotlib.animation import AbstractMovieWriter
from PIL import GifImagePlugin, Image


class StreamingGifWriter(AbstractMovieWriter):
    """A matplotlib movie writer of GIFs that writes each frame as the next is drawn.

    Use it as any movie writer, ``with writer.saving(fig, outfile, dpi):`` then
    ``writer.grab_frame()`` per frame, where ``outfile`` is a path or a binary file
    open for writing (which it leaves open).
    """

    def setup(self, fig, outfile: str | BinaryIO, dpi: float | None = None) -> None:
        # (AbstractMovieWriter.setup's, but ``outfile`` may be a file open for writing)
        self.fig, self.outfile, self.dpi = fig, outfile, fig.dpi if dpi is None else dpi
        self._own = not hasattr(outfile, "write")
        self._handle: BinaryIO = open(outfile, "wb") if self._own else outfile  # noqa: SIM115
        # (Image.save's encoder settings: PillowWriter's, and GIF's default optimize)
        self._info: dict[str, Any] = {"duration": int(1000 / self.fps), "loop": 0}
        self._info["optimize"] = True
        self._first: Image.Image | None = None  # (until a second, different frame)
        self._previous: Image.Image | None = None  # (the last frame kept, as a GIF frame)
        self._pending: list = []  # (the frame not yet written: [image, bbox, info])
        self.frames = 0  # drawn

    def grab_frame(self, **savefig_kwargs) -> None:
        """Draw the figure and add it as the next frame (PillowWriter.grab_frame)."""
        buffer = BytesIO()
        self.fig.savefig(buffer, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
        image = Image.frombuffer("RGBA", self.frame_size, buffer.getbuffer(), "raw", "RGBA", 0, 1)
        if image.getextrema()[3][0] == 255:  # (opaque: RGB converts to P a little better)
            image = image.convert("RGB")
        self._add(image)
        self.frames += 1

    def _add(self, image: Image.Image) -> None:
        """GifImagePlugin._write_multiple_frames's loop, for one frame."""
        gif = GifImagePlugin
        frame = gif._normalize_mode(image.copy())
        if self._first is None and not self._pending:
            self._first = image
            for key, value in frame.info.items():
                if key != "transparency" and isinstance(key, str):
                    self._info.setdefault(key, value)
        info = self._info.copy()
        if "transparency" in frame.info:
            info.setdefault("transparency", frame.info["transparency"])
        frame = gif._normalize_palette(frame, None, info)
        diff, bbox = None, None
        if self._pending:
            delta, bbox = gif._getbbox(self._previous, frame)
            if not bbox:  # (the same as the frame before: that one lasts longer)
                before = self._pending[2]
                before["duration"] = before.get("duration", 0) + info["duration"]
                return
            if frame.mode != "1":  # (optimize: what did not change is transparent)
                diff = _unchanged_transparent(frame, delta, info)
            self._write_pending()
        self._previous = frame
        self._pending = [diff or frame, bbox, info]

    def _write_pending(self) -> None:
        """The frame before, written (GifImagePlugin._write_multiple_frames's end)."""
        frame, bbox, info = self._pending
        self._first = None  # (more than one frame: a multi-frame file)
        if not bbox:  # (the first frame: the file's header)
            for part in GifImagePlugin._get_global_header(frame, info):
                self._handle.write(part)
            offset = (0, 0)
        else:
            info["include_color_table"] = True
            if bbox != (0, 0, *frame.size):
                frame = frame.crop(bbox)
            offset = bbox[:2]
        GifImagePlugin._write_frame_data(self._handle, frame, offset, info)

    def finish(self) -> None:
        """Write the last frame and the file's end; close the file if the writer opened
        it.  A single frame (or frames all alike) is written as Pillow writes one."""
        try:
            if self._first is not None:
                duration = self._pending[2]["duration"]
                self._first.save(self._handle, format="GIF", duration=duration, loop=0)
            elif self._pending:
                self._write_pending()
                self._handle.write(b";")
        finally:
            self._pending, self._previous, self._first = [], None, None
            if self._own:
                self._handle.close()


def _unchanged_transparent(frame: Image.Image, delta: Image.Image, info: dict):
    """The frame with the pixels ``delta`` says did not change made transparent, if
    its palette has room for a transparent colour (Pillow's optimize); else None."""
    if "transparency" not in info:
        try:
            info["transparency"] = frame.palette._new_color_index(frame)
        except ValueError:
            return None
    if delta.mode == "RGBA":  # (a pixel is unchanged only if all four bands are zero)
        from PIL import ImageChops

        r, g, b, a = delta.split()
        delta = ImageChops.lighter(ImageChops.lighter(r, g), ImageChops.lighter(b, a))
    unchanged = delta.point([255, *(0,) * 255], "1")
    diff = frame.copy()
    diff.paste(info["transparency"], mask=unchanged)
    return diff
