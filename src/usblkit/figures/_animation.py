"""GIF frames drawn by blitting: the layout once, then only what moves.

Matplotlib's ``PillowWriter`` saves every frame with ``savefig``: with a constrained layout
that is two full draws per frame (one to lay out, one to render) plus the layout solve, ~90 %
of a mission GIF's time. :class:`BlitGifWriter` instead

1. draws the figure once with its layout engine and then freezes the layout (the axes keep
   the positions of that draw; no re-layout, no jitter between frames);
2. renders a background once: the figure without the *moving* artists and without the axes
   that are redrawn every frame (those whose limits change, so whose ticks change);
3. per frame restores that background, draws the redrawn axes and the moving artists
   (``Axes.draw``, ``Axes.draw_artist``) and copies the Agg buffer straight into a Pillow
   image: no ``savefig``, no second draw;
4. writes the GIF with Pillow as ``PillowWriter`` does (``save_all``, ``duration = 1000 /
   fps`` ms, ``loop = 0``), but quantized against one 256-colour palette taken from the last
   frame instead of an adaptive palette per frame (~20x faster; no colour flicker).

Hand-written because Matplotlib's own blitting lives in ``FuncAnimation`` (``blit=True``),
which still saves each frame through the writer's ``savefig`` and so keeps the per-frame
layout and double draw.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

__all__ = ["BlitGifWriter"]


class BlitGifWriter:
    """Collect GIF frames of ``fig`` by blitting; write them on exit.

    Parameters
    ----------
    fig : Figure
        The figure, fully built (every artist created; the moving ones may be empty).
    path : path-like
        GIF file to write (its folder must exist).
    fps : int
        Frames per second.
    dpi : float
        Resolution of the frames.
    moving : sequence of Artist
        Artists that change between frames in axes whose limits do not (drawn alone).
    redrawn_axes : sequence of Axes
        Axes drawn completely each frame (their limits, ticks or titles change).

    Use as a context manager: update the artists, call :meth:`grab_frame`, repeat.
    """

    def __init__(
        self,
        fig: Figure,
        path: str | os.PathLike[str],
        *,
        fps: int,
        dpi: float,
        moving: Sequence[Artist] = (),
        redrawn_axes: Sequence[Axes] = (),
    ) -> None:
        self.fig = fig
        self.path = Path(path)
        self.fps = int(fps)
        self.moving = list(moving)
        self.redrawn_axes = list(redrawn_axes)
        self.frames: list[Image.Image] = []
        fig.set_dpi(dpi)
        self.canvas = FigureCanvasAgg(fig)
        self._background: object | None = None

    def __enter__(self) -> BlitGifWriter:
        return self

    def _prepare(self) -> None:
        """Lay out once (with the first frame's content), freeze, render the background."""
        self.canvas.draw()  # the layout engine runs here, once
        self.fig.set_layout_engine("none")
        for a in self.moving:
            a.set_animated(True)
        for ax in self.redrawn_axes:
            ax.set_visible(False)
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        for ax in self.redrawn_axes:
            ax.set_visible(True)

    def grab_frame(self) -> None:
        """Render the current state of the figure as the next frame."""
        if self._background is None:
            self._prepare()
        renderer = self.canvas.get_renderer()
        self.canvas.restore_region(self._background)
        for ax in self.redrawn_axes:
            ax.draw(renderer)
        for a in self.moving:
            a.draw(renderer)
        rgba = np.asarray(self.canvas.buffer_rgba())
        self.frames.append(Image.fromarray(rgba[..., :3].copy(), mode="RGB"))

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None and self.frames:
            # one palette for every frame, from the last one (it holds every artist at its
            # full extent): quantizing against a given palette is ~20x faster than an adaptive
            # palette per frame, and the colours do not flicker between frames
            palette = self.frames[-1].quantize(colors=256, method=Image.Quantize.MEDIANCUT)
            frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in self.frames]
            frames[0].save(
                self.path,
                format="GIF",
                save_all=True,
                append_images=frames[1:],
                duration=int(1000 / self.fps),
                loop=0,
            )
