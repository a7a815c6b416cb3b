"""GIF frames drawn by blitting: the layout once, the static artists once, then only what moves.

Matplotlib's ``PillowWriter`` saves every frame with ``savefig``: with a constrained layout
that is two full draws per frame (one to lay out, one to render) plus the layout solve, ~90 %
of a mission GIF's time. :class:`BlitGifWriter` instead

1. runs the figure's layout engine once and then freezes the layout (the axes keep the
   positions of the first frame, or of the state :meth:`BlitGifWriter.lay_out` was called in;
   no re-layout, no jitter between frames);
2. walks each axes' artists in the order ``Axes.draw`` draws them (by zorder, the axes patch
   first) and sorts them into three kinds. *Moving* artists (lines, patches, texts, and the
   ``Axis`` objects of axes whose limits change: their ticks move) are drawn every frame.
   *Growing* lines (a curve whose data only gets longer, in fixed limits) draw only their new
   points each frame, onto the background, which keeps them (simplified as the whole line
   would be; a dashed line's pattern continued from where the last piece ended, measured
   along the path Agg strokes). *Static* artists are drawn once:
   into the background if nothing drawn before them can reach them, else (a legend or a scale
   bar over moving data, the spines over clipped lines) into a transparent *overlay layer*,
   one per run of consecutive static artists, composited each frame where ``Axes.draw``
   would draw it (only its non-transparent pixels, "over" with its alpha as Agg blends, to
   one level of 255);
3. per frame restores the background, adds the growing lines' new points (and keeps them in
   the background), draws the moving artists and composites the layers in drawing order (a
   moving ``Axis`` whose view limits and axes box are those of its last draw is composited
   from a rendering of that draw instead: its ticks, tick labels and label follow from those
   and the frozen layout; a panel that follows the formation along x keeps its y axis), and
   copies the Agg buffer into a Pillow image: no ``savefig``, no second draw, no legend or
   static text laid out again, no curve drawn again;
4. writes the GIF with Pillow as ``PillowWriter`` does (``save_all``, ``duration = 1000 /
   fps`` ms, ``loop = 0``), but quantized against one 256-colour palette taken from the last
   frame instead of an adaptive palette per frame (~20x faster; no colour flicker).

A frame is the full draw of the same state to rounding (the growing lines' joints between
frames are blended twice: a slightly darker edge pixel; with path simplification, the pieces
are simplified from other starting points than the whole, below a pixel);
tests/test_figures_animation.py compares them. Axes must not overlap (each axes' artists are
ordered within it). Hand-written because Matplotlib's own blitting lives in ``FuncAnimation``
(``blit=True``), which still
saves each frame through the writer's ``savefig`` (per-frame layout, double draw) and redraws
its artists over a static background only (a legend over moving data would be covered).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from types import TracebackType

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.path import Path as MplPath
from matplotlib.transforms import Bbox, BboxBase, TransformedPath
from PIL import Image

__all__ = ["BlitGifWriter"]


@dataclass(frozen=True)
class _Layer:
    """Static artists rendered once: their opaque pixels and their partly transparent ones."""

    opaque: np.ndarray  # (P,) flat pixel indices into the (H * W) buffer, alpha = 1
    opaque_rgb: np.ndarray  # (P, 3) uint8
    blended: np.ndarray  # (Q,) flat pixel indices, 0 < alpha < 1
    blended_rgb: np.ndarray  # (Q, 3) float, premultiplied: 0..255 times alpha
    blended_alpha: np.ndarray  # (Q, 1) float

    @classmethod
    def of(cls, rgba: np.ndarray) -> _Layer:
        """The layer of an RGBA image (H, W, 4) uint8 drawn on a transparent canvas."""
        flat = rgba.reshape(-1, 4)
        a = flat[:, 3]
        opaque, blended = np.flatnonzero(a == 255), np.flatnonzero((a > 0) & (a < 255))
        alpha = flat[blended, 3:4].astype(float) / 255.0
        return cls(opaque, flat[opaque, :3].copy(), blended, flat[blended, :3] * alpha, alpha)

    def composite(self, buffer: np.ndarray) -> None:
        """Blend the layer over the RGBA ``buffer`` (H, W, 4) uint8 in place ("over")."""
        flat = buffer.reshape(-1, 4)
        flat[self.opaque, :3] = self.opaque_rgb
        dst = flat[self.blended, :3]
        out = self.blended_rgb + dst * (1.0 - self.blended_alpha)
        flat[self.blended, :3] = np.rint(out).astype(np.uint8)


class _Growing:
    """A line whose data only gets longer: draws the points added since the last frame.

    A dashed line's pattern continues across the pieces: each piece starts its dashes at the
    phase where the previous piece's ended, measured along the path Agg strokes (the piece
    in pixels, NaNs removed, clipped to the canvas, simplified as Matplotlib simplifies it:
    ``Path.cleaned`` runs the same converters); Agg restarts the pattern after a NaN gap or
    where the path re-enters the canvas, and so does the phase.
    """

    def __init__(self, line: Line2D) -> None:
        if line.get_marker() not in ("None", "none", "", " ", None):
            raise ValueError("a growing line must be without markers")
        # (offset [pt], on-off sequence [pt]) as Line2D.draw passes it to the renderer, the
        # sequence None for a solid line; Matplotlib keeps it in a private attribute only
        self.dashes: tuple[float, Sequence[float] | None] = line._dash_pattern  # type: ignore[attr-defined]
        if self.dashes[1] is not None and (
            line.get_drawstyle() != "default" or line.get_sketch_params() is not None
        ):  # the stroked path is then not the data's polyline: the phase would be wrong
            raise ValueError("a dashed growing line must have the default drawstyle, no sketch")
        self.line = line
        self.drawn = 0  # points drawn so far
        self.last: tuple[float, float] | None = None
        self.phase = 0.0  # [px] along the stroked path since its last (re)start, at `last`

    def draw_new(self, renderer: RendererBase) -> None:
        """Draw from the last drawn point to the end (the segment joining them included)."""
        x = np.asarray(self.line.get_xdata(orig=True))
        y = np.asarray(self.line.get_ydata(orig=True))
        n = x.size
        if n < self.drawn or (self.last is not None and (x[self.drawn - 1], y[self.drawn - 1])
                              != self.last):  # fmt: skip
            raise ValueError("a growing line may only get longer (its drawn points changed)")
        start = max(self.drawn - 1, 0)
        if n - start >= 2:
            # the pieces simplified (or not) as Agg would simplify the whole line
            simplify = self.line.get_path().should_simplify
            try:
                if self.dashes[1] is None:
                    self._set_piece(x[start:], y[start:], simplify)
                    self.line.draw(renderer)
                else:
                    self._draw_dashed(x[start:], y[start:], renderer, simplify)
            finally:
                self.line._dash_pattern = self.dashes  # type: ignore[attr-defined]
                self.line.set_data(x, y)
        if n:
            self.drawn, self.last = n, (float(x[-1]), float(y[-1]))

    def _set_piece(self, x: np.ndarray, y: np.ndarray, simplify: bool) -> None:
        self.line.set_data(x, y)
        self.line.get_path().should_simplify = simplify  # get_path makes the piece's path

    def _draw_dashed(
        self, x: np.ndarray, y: np.ndarray, renderer: RendererBase, simplify: bool
    ) -> None:
        """Draw the piece ``x, y`` of a dashed line, its pattern continued from ``phase``.

        Agg starts the pattern at the given offset on every subpath (after a NaN gap, where the
        path re-enters the canvas): the piece is drawn in parts split there, the first from
        ``phase`` (from the line's own offset if the piece begins off the canvas), the others
        from the line's offset, as the whole line is.
        """
        offset, seq = self.dashes
        assert seq is not None
        px = self.line.get_transform().transform(np.column_stack([x, y]))
        w, h = renderer.get_canvas_width_height()
        splits = _restarts(px, (-1.0, -1.0, w + 1.0, h + 1.0))  # as PathClipper pads
        bounds = [0, *splits.tolist(), px.shape[0]]
        px_per_pt = float(renderer.points_to_pixels(1.0))  # type: ignore[arg-type]
        period = float(np.sum(seq))
        phase = self.phase if _inside(px[:1], w, h)[0] else 0.0
        for i, (lo, hi) in enumerate(itertools.pairwise(bounds)):
            if i:
                phase = 0.0  # a subpath begins: the pattern restarts at the line's offset
            # to the next part's first point: off the canvas (the segment entering it) or NaN
            end = hi + 1 if hi < px.shape[0] and np.all(np.isfinite(px[hi - 1])) else hi
            if end - lo < 2:
                continue
            self._set_piece(x[lo:end], y[lo:end], simplify)
            self.line._dash_pattern = ((offset + phase / px_per_pt) % period, seq)  # type: ignore[attr-defined]
            self.line.draw(renderer)
            phase = _stroked(px[lo:end], phase, w, h, simplify=simplify)
        self.phase = phase


def _inside(px: np.ndarray, w: float, h: float) -> np.ndarray:
    """Which pixel points are finite and within PathClipper's rectangle (the canvas + 1 px)."""
    with np.errstate(invalid="ignore"):
        x, y = px[:, 0], px[:, 1]
        return np.isfinite(x) & np.isfinite(y) & (x >= -1) & (x <= w + 1) & (y >= -1) & (y <= h + 1)


def _restarts(px: np.ndarray, rect: tuple[float, float, float, float]) -> np.ndarray:
    """Indices into the pixel polyline ``px`` (K, 2) where Agg begins a new subpath after the
    first: a finite point after a non-finite one, or the (outside) start of a segment that
    enters the clip rectangle ``rect`` (x0, y0, x1, y1) (Liang-Barsky, as Agg clips)."""
    x0, y0, x1, y1 = rect
    finite = np.all(np.isfinite(px), axis=1)
    inside = _inside(px, x1 - 1.0, y1 - 1.0)
    after_gap = np.flatnonzero(finite[1:] & ~finite[:-1]) + 1
    a, b = px[:-1], px[1:]
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        # parametric interval [t0, t1] of each segment inside the rectangle
        p = np.stack([-d[:, 0], d[:, 0], -d[:, 1], d[:, 1]], axis=1)
        q = np.stack([a[:, 0] - x0, x1 - a[:, 0], a[:, 1] - y0, y1 - a[:, 1]], axis=1)
        r = q / p
        t0 = np.max(np.where(p < 0, r, 0.0), axis=1, initial=0.0)
        t1 = np.min(np.where(p > 0, r, 1.0), axis=1, initial=1.0)
        parallel_out = np.any((p == 0) & (q < 0), axis=1)
    enters = finite[:-1] & finite[1:] & ~inside[:-1] & (t0 <= t1) & ~parallel_out
    return np.union1d(after_gap, np.flatnonzero(enters))


def _stroked(px: np.ndarray, phase: float, w: float, h: float, *, simplify: bool) -> float:
    """The pattern's phase [px] at the end of the pixel polyline ``px`` drawn from ``phase``:
    the length Agg strokes (``Path.cleaned`` runs its converters: NaNs removed, clipped to
    the canvas, simplified if ``simplify``) since the last subpath's start, plus ``phase``
    if the polyline is one subpath from its first point."""
    path = MplPath(px)
    clean = path.cleaned(remove_nans=True, clip=(0.0, 0.0, w, h), simplify=simplify)
    codes = np.asarray(clean.codes)
    keep = codes != MplPath.STOP
    v, codes = np.asarray(clean.vertices)[keep], codes[keep]
    if v.shape[0] == 0:
        return phase
    moves = np.flatnonzero(codes == MplPath.MOVETO)
    first = int(moves[-1]) if moves.size else 0
    length = float(np.sum(np.hypot(*np.diff(v[first:], axis=0).T)))
    continued = first == 0 and np.array_equal(v[0], px[0])
    return length + (phase if continued else 0.0)


def _draw_order(ax: Axes) -> list[Artist]:
    """The artists of ``ax`` in the order ``Axes.draw`` draws them (patch first, by zorder)."""
    artists = ax.get_children()
    artists.remove(ax.patch)
    if not (ax.axison and ax.get_frame_on()):
        for spine in ax.spines.values():
            artists.remove(spine)
    if not ax.axison:
        for axis in (ax.xaxis, ax.yaxis):
            artists.remove(axis)
    artists = sorted(artists, key=attrgetter("zorder"))
    if ax.axison and ax.get_frame_on():
        artists = [ax.patch, *artists]
    return artists


def _reach(a: Artist, figure_box: BboxBase) -> BboxBase:
    """Where a moving artist may draw: inside its clip box and clip path, else anywhere."""
    if not a.get_clip_on():
        return figure_box
    boxes: list[BboxBase] = [figure_box]
    clip_box = a.get_clip_box()
    if clip_box is not None:
        boxes.append(clip_box)
    clip_path = a.get_clip_path()
    if isinstance(clip_path, TransformedPath):  # Artist.set_clip_path stores one
        path, transform = clip_path.get_transformed_path_and_affine()
        boxes.append(path.get_extents(transform))
    box: BboxBase | None = boxes[0]
    for b in boxes[1:]:
        box = Bbox.intersection(box, b) if box is not None else None
    return box if box is not None else Bbox.null()


def _extent(a: Artist, renderer: RendererBase, dpi: float) -> BboxBase | None:
    """Where a static artist draws (None: nothing): its extent grown by its line width and
    the antialiasing (a line's extent has no width; a horizontal spine's has no height)."""
    if not a.get_visible():
        return None
    box = a.get_tightbbox(renderer)
    if box is None:
        return None
    width = getattr(a, "get_linewidth", lambda: 0.0)()
    pad = float(np.max(width, initial=0.0)) * dpi / 72.0 + 2.0  # points to pixels
    return box.padded(pad)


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
        Artists of axes of ``fig`` that change between frames: lines, collections, patches,
        texts (a title), and ``ax.xaxis`` / ``ax.yaxis`` of axes whose limits change (their
        ticks do). Such an ``Axis`` is drawn anew when its view limits or its axes' box
        changed since its last draw, else composited from a rendering of that draw (change
        its tick parameters or label only together with its limits).
    growing : sequence of Line2D
        Lines without markers whose data only gets longer between frames, in axes whose
        limits do not change, drawn below every moving artist and overlay of their axes: each
        frame draws only their new points (a dashed line's pattern continued from the last
        frame's end).

    Everything else is drawn once (the static artists over moving ones, such as a legend over
    moving data, as overlay layers composited each frame). Use as a context manager: update
    the artists, call :meth:`grab_frame`, repeat.
    """

    def __init__(
        self,
        fig: Figure,
        path: str | os.PathLike[str],
        *,
        fps: int,
        dpi: float,
        moving: Sequence[Artist] = (),
        growing: Sequence[Line2D] = (),
    ) -> None:
        self.fig = fig
        self.path = Path(path)
        self.fps = int(fps)
        self.moving = list(moving)
        self.growing = [_Growing(line) for line in growing]
        dynamic = [*self.moving, *growing]
        if any(a.axes is None or a.axes.get_figure(root=True) is not fig for a in dynamic):
            raise ValueError("every moving or growing artist must belong to an axes of the figure")
        self.frames: list[Image.Image] = []
        fig.set_dpi(dpi)
        self.canvas = FigureCanvasAgg(fig)
        self._background: object | None = None
        self._grown: object | None = None  # the growing lines' region, with the lines so far
        self._grown_box: BboxBase | None = None
        # per axes with moving artists: the artists drawn and the overlay layers composited
        # each frame after the background, in drawing order
        self._steps: list[tuple[Axes, list[Artist | _Layer]]] = []
        self._animated: list[Artist] = []  # set animated here, reset on exit
        # per moving Axis: the view and axes box it was last drawn for, and its rendering on a
        # transparent canvas (made on the second frame with the same view, then reused)
        self._axes_drawn: dict[int, tuple[tuple[float, ...], _Layer | None]] = {}
        self._scratch: RendererAgg | None = None  # the transparent canvas for those

    def __enter__(self) -> BlitGifWriter:
        return self

    def _plan(self, renderer: RendererBase) -> list[tuple[Axes, list[Artist | list[Artist]]]]:
        """Per axes with moving or growing artists: those and the runs of static artists that
        must be drawn over the background (the others stay in it), in drawing order."""
        moving = {id(a) for a in self.moving}
        growing = {id(g.line) for g in self.growing}
        dynamic = moving | growing
        plan: list[tuple[Axes, list[Artist | list[Artist]]]] = []
        for ax in self.fig.axes:
            order = _draw_order(ax)
            first = next((i for i, a in enumerate(order) if id(a) in dynamic), None)
            if first is None:
                continue
            covered: list[BboxBase] = []  # where the dynamic artists or layers so far may draw
            steps: list[Artist | list[Artist]] = []
            for a in order[first:]:
                if id(a) in dynamic:
                    if id(a) in growing and any(id(s) not in growing for s in steps):
                        raise ValueError(
                            "growing lines must be drawn below every moving artist and overlay "
                            "of their axes (a lower zorder)"
                        )
                    covered.append(_reach(a, self.fig.bbox))
                    steps.append(a)
                    continue
                box = _extent(a, renderer, self.fig.dpi)
                if box is None or not any(box.overlaps(c) for c in covered):
                    continue  # in the background: nothing drawn before it reaches it
                covered.append(box)
                if steps and isinstance(steps[-1], list):
                    steps[-1].append(a)
                else:
                    steps.append([a])
            plan.append((ax, steps))
        return plan

    def lay_out(self) -> None:
        """Run the figure's layout engine now, for the figure's current state, and freeze the
        layout (before the first frame; without this call the first frame's content is laid
        out). For a state the frames pass through that needs the most room, such as the
        widest tick labels of an axis that follows the data."""
        if self._background is not None:
            raise RuntimeError("lay_out() must come before the first frame")
        engine = self.fig.get_layout_engine()
        if engine is not None:
            # once, as Figure.draw would run it (draw_without_rendering would also walk every
            # artist with drawing disabled: a third of its time, for nothing here)
            engine.execute(self.fig)
        self.fig.set_layout_engine("none")

    def _prepare(self) -> None:
        """Lay out once (unless :meth:`lay_out` did), freeze, render background and layers."""
        renderer = self.canvas.get_renderer()
        self.lay_out()
        plan = self._plan(renderer)
        drawn = [a for _, steps in plan for s in steps for a in (s if isinstance(s, list) else [s])]
        self._animated = [a for a in drawn if not a.get_animated()]
        for a in self._animated:
            a.set_animated(True)  # Axes.draw skips animated artists: not in the background
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        if self.growing:
            reach = Bbox.union([_reach(g.line, self.fig.bbox) for g in self.growing])
            x0, y0, x1, y1 = reach.extents
            # whole pixels, one more on every side for the antialiased edges
            self._grown_box = Bbox.from_extents(
                max(np.floor(x0) - 1, 0), max(np.floor(y0) - 1, 0),
                min(np.ceil(x1) + 1, self.fig.bbox.x1), min(np.ceil(y1) + 1, self.fig.bbox.y1),
            )  # fmt: skip
            self._grown = self.canvas.copy_from_bbox(self._grown_box)
        buffer = np.asarray(self.canvas.buffer_rgba())
        growing = {id(g.line) for g in self.growing}
        for ax, steps in plan:
            out: list[Artist | _Layer] = []
            for s in steps:
                if not isinstance(s, list):
                    if id(s) not in growing:
                        out.append(s)
                    continue
                renderer.clear()  # transparent
                for a in s:
                    a.draw(renderer)
                out.append(_Layer.of(buffer))
            self._steps.append((ax, out))

    def grab_frame(self) -> None:
        """Render the current state of the figure as the next frame."""
        if self._background is None:
            self._prepare()
        renderer = self.canvas.get_renderer()
        self.canvas.restore_region(self._background)
        if self._grown is not None:
            self.canvas.restore_region(self._grown)
            for g in self.growing:
                g.draw_new(renderer)
            self._grown = self.canvas.copy_from_bbox(self._grown_box)  # keeps the lines
        buffer = np.asarray(self.canvas.buffer_rgba())
        for ax, steps in self._steps:
            ax.apply_aspect()
            for s in steps:
                if isinstance(s, _Layer):
                    s.composite(buffer)
                elif isinstance(s, Axis):
                    self._draw_axis(s, renderer, buffer)
                else:
                    s.draw(renderer)
        h, w = buffer.shape[:2]
        frame = Image.frombuffer("RGBA", (w, h), buffer, "raw", "RGBA", 0, 1).convert("RGB")
        self.frames.append(frame)

    def _draw_axis(self, axis: Axis, renderer: RendererBase, buffer: np.ndarray) -> None:
        """Draw a moving ``Axis``, or composite its last rendering if its view limits and its
        axes' box are those it was drawn for (its ticks, tick labels and label are then the
        same: they follow from the limits, the box and the fixed layout)."""
        assert axis.axes is not None
        key = (*axis.get_view_interval(), *axis.axes.bbox.bounds)
        last = self._axes_drawn.get(id(axis))
        if last is None or last[0] != key:
            axis.draw(renderer)  # a new view: drawn as Axes.draw would
            self._axes_drawn[id(axis)] = (key, None)
            return
        layer = last[1]
        if layer is None:  # the same view a second time: render it once, reuse it from now on
            h, w = buffer.shape[:2]
            if self._scratch is None:
                self._scratch = RendererAgg(w, h, self.fig.dpi)
            self._scratch.clear()
            axis.draw(self._scratch)
            layer = _Layer.of(np.asarray(self._scratch.buffer_rgba()))
            self._axes_drawn[id(axis)] = (key, layer)
        layer.composite(buffer)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        for a in self._animated:
            a.set_animated(False)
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
