"""Tests of usblkit.figures._animation.BlitGifWriter.

Oracle: a full Agg draw of the same figure state (what ``PillowWriter`` would save, every
artist drawn by ``Figure.draw`` in its order) and Pillow as the independent GIF reader.
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pytest
from matplotlib.lines import Line2D
from PIL import Image, ImageSequence

from usblkit.figures._animation import BlitGifWriter
from usblkit.figures._common import new_figure


def full_draw(writer: BlitGifWriter) -> np.ndarray:
    """The oracle: the figure drawn whole in its current state (RGB, int)."""
    animated = [a for a in writer.fig.findobj() if a.get_animated()]
    for a in animated:
        a.set_animated(False)
    writer.canvas.draw()
    full = np.asarray(writer.canvas.buffer_rgba())[..., :3].astype(int)
    for a in animated:
        a.set_animated(True)
    return full


def scene():
    """Left: a point followed by the axes (new ticks every frame) under a legend, a line
    crossing the frame; right: a curve that grows in fixed limits, under a legend."""
    fig = new_figure(width=6.0, height=3.0)
    ax, ax_r = fig.subplots(1, 2)
    (dot,) = ax.plot([], [], "o", color="C1", ms=12, label="point")
    (sweep,) = ax.plot([], [], color="C2", lw=3)
    ax.legend(loc="upper right", framealpha=0.9)
    (curve,) = ax_r.plot([], [], color="C0", label="error")
    (dashed,) = ax_r.plot([], [], color="C3", ls="--", label="bound")
    ax_r.set_xlim(0.0, 10.0)
    ax_r.set_ylim(-1.5, 1.5)
    ax_r.legend(loc="upper right")
    title = ax.set_title("")
    return fig, ax, dict(dot=dot, sweep=sweep, curve=curve, dashed=dashed, title=title)


def update(ax, a, t, n):
    ax.set_xlim(t[n] - 2.0, t[n] + 2.0)  # the left axes follow the point: new ticks
    ax.set_ylim(-2.0, 2.0)
    a["dot"].set_data([t[n]], [np.sin(t[n])])
    a["sweep"].set_data([t[n] - 3.0, t[n] + 3.0], [1.5, -1.5])  # under the legend
    a["curve"].set_data(t[: n + 1], np.sin(t[: n + 1]))
    a["dashed"].set_data(t[: n + 1], 0.5 * np.cos(t[: n + 1]))
    a["title"].set_text(f"t = {t[n]:.2f}")


def test_frames_are_the_full_draws_and_the_gif_reads_back(tmp_path):
    fig, ax, a = scene()
    t = np.linspace(0.0, 10.0, 200)
    path = tmp_path / "a.gif"
    moving = [ax.xaxis, ax.yaxis, a["dot"], a["sweep"], a["curve"], a["dashed"], a["title"]]
    with BlitGifWriter(fig, path, fps=5, dpi=60, moving=moving) as writer:
        for n in (10, 80, 150, 199):
            update(ax, a, t, n)
            writer.grab_frame()
            blitted = np.asarray(writer.frames[-1]).astype(int)
            full = full_draw(writer)
            assert blitted.shape == full.shape
            # the overlays (legends over the moving line, spines) are blended as Agg blends,
            # to rounding: every pixel within 2 levels of 255 of the full draw
            assert np.abs(blitted - full).max() <= 2
            # the moving curve is there: its colour appears in the right half
            c0 = np.array([31, 119, 180])
            assert np.any(np.all(np.abs(blitted[:, blitted.shape[1] // 2 :] - c0) < 40, -1))
    with Image.open(path) as gif:
        frames = [f.copy() for f in ImageSequence.Iterator(gif)]
        assert gif.info["duration"] == 200
        assert gif.info["loop"] == 0
    assert len(frames) == 4
    assert frames[0].size == (360, 180)
    assert not np.array_equal(
        np.asarray(frames[0].convert("RGB")), np.asarray(frames[-1].convert("RGB"))
    )


def grown_and_full(tmp_path, *, simplify: bool):
    """The last frame with the right curve growing over 4 frames, the full draw, the points
    the curve was drawn with each time."""
    with mpl.rc_context({"path.simplify": simplify}):
        fig, ax, a = scene()
        t = np.linspace(0.0, 10.0, 2000)
        moving = [ax.xaxis, ax.yaxis, a["dot"], a["sweep"], a["dashed"], a["title"]]
        drawn = []
        original = Line2D.draw

        def counting_draw(self, renderer):  # the points the growing curve is drawn with
            if self is a["curve"]:
                drawn.append(len(self.get_xdata()))
            return original(self, renderer)

        Line2D.draw = counting_draw  # type: ignore[method-assign]
        try:
            with BlitGifWriter(
                fig, tmp_path / "g.gif", fps=5, dpi=60, moving=moving, growing=[a["curve"]]
            ) as writer:
                for n in (100, 700, 1300, 1999):
                    update(ax, a, t, n)
                    writer.grab_frame()
                blitted = np.asarray(writer.frames[-1]).astype(int)
                full = full_draw(writer)
        finally:
            Line2D.draw = original  # type: ignore[method-assign]
        assert len(a["curve"].get_xdata()) == 2000  # its data is left whole
    return blitted, full, drawn


def test_growing_lines_draw_their_new_points_only(tmp_path):
    blitted, full, drawn = grown_and_full(tmp_path, simplify=False)
    # each frame from the last drawn point on (the layout is computed without drawing), then
    # the oracle
    assert drawn == [101, 601, 601, 700, 2000]
    d = np.abs(blitted - full).max(-1)
    half = d.shape[1] // 2
    assert d[:, :half].max() <= 2  # the left panel as before
    # right: the same pixels but at the 3 joints between frames (blended twice there)
    assert (d[:, half:] > 2).sum() <= 3 * 8


def test_growing_lines_simplified_differ_below_a_pixel(tmp_path):
    # Agg simplifies a path within 1/9 px: the pieces are simplified as the whole is not, so
    # antialiased edge pixels of the curve differ (never a pixel away from the curve)
    blitted, full, _ = grown_and_full(tmp_path, simplify=True)
    d = np.abs(blitted - full).max(-1)
    half = d.shape[1] // 2
    assert d[:, :half].max() <= 2
    ink = np.any(full[:, half:] < 250, axis=-1)
    near = ink.copy()
    for axis in (0, 1):  # within one pixel of the drawn curve
        near |= np.roll(ink, 1, axis) | np.roll(ink, -1, axis)
    assert not np.any((d[:, half:] > 2) & ~near)
    assert d[:, half:].max() <= 128


def test_growing_lines_may_only_get_longer(tmp_path):
    fig, ax, a = scene()
    t = np.linspace(0.0, 10.0, 200)

    def shrinking() -> None:
        with BlitGifWriter(fig, tmp_path / "s.gif", fps=5, dpi=50, growing=[a["curve"]]) as w:
            for n in (100, 50):
                update(ax, a, t, n)
                w.grab_frame()

    with pytest.raises(ValueError, match="only get longer"):
        shrinking()
    assert not (tmp_path / "s.gif").exists()
    a["dashed"].set_drawstyle("steps-post")
    with pytest.raises(ValueError, match="default drawstyle"):
        BlitGifWriter(fig, tmp_path / "d.gif", fps=5, dpi=50, growing=[a["dashed"]])
    a["dashed"].set_marker("o")
    with pytest.raises(ValueError, match="without markers"):
        BlitGifWriter(fig, tmp_path / "d.gif", fps=5, dpi=50, growing=[a["dashed"]])
    with pytest.raises(ValueError, match="belong to an axes"):
        BlitGifWriter(fig, tmp_path / "f.gif", fps=5, dpi=50, moving=[fig.suptitle("x")])


def test_a_growing_line_above_a_moving_artist_is_refused(tmp_path):
    fig, ax, a = scene()
    a["curve"].set_zorder(5)  # over the dashed curve, which moves
    w = BlitGifWriter(
        fig, tmp_path / "z.gif", fps=5, dpi=50, moving=[a["dashed"]], growing=[a["curve"]]
    )
    with pytest.raises(ValueError, match="below every moving artist"):
        w.grab_frame()


def test_nothing_is_written_when_the_frames_fail(tmp_path):
    fig = new_figure()
    fig.subplots()
    path = tmp_path / "b.gif"
    try:
        with BlitGifWriter(fig, path, fps=5, dpi=50) as writer:
            writer.grab_frame()
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert not path.exists()


def test_a_moving_axis_is_drawn_again_only_when_its_limits_change(tmp_path):
    # the left axes follow the point in x only, then in y too: the y axis is drawn on the
    # first frame, rendered once as a layer on the second, reused while its limits hold, and
    # drawn anew when they change; every frame is the full draw to rounding
    fig, ax, a = scene()
    t = np.linspace(0.0, 10.0, 200)
    moving = [ax.xaxis, ax.yaxis, a["dot"], a["sweep"], a["curve"], a["dashed"], a["title"]]
    drawn = {"x": 0, "y": 0}
    original = type(ax.yaxis).draw, type(ax.xaxis).draw

    def counting(axis_draw):
        def draw(self, renderer):
            if self.axes is ax:
                drawn[self.axis_name] += 1
            return axis_draw(self, renderer)

        return draw

    type(ax.yaxis).draw, type(ax.xaxis).draw = counting(original[0]), counting(original[1])
    try:
        with BlitGifWriter(fig, tmp_path / "y.gif", fps=5, dpi=60, moving=moving) as writer:
            for i, n in enumerate((10, 40, 80, 120, 150, 199)):
                update(ax, a, t, n)
                if i >= 4:  # the y limits change: the y axis' ticks and labels with them
                    ax.set_ylim(-2.0 + i, 2.0 + i)
                writer.grab_frame()
                counts = dict(drawn)
                full = full_draw(writer)
                drawn.update(counts)  # the oracle's draws are not the writer's
                assert np.abs(np.asarray(writer.frames[-1]).astype(int) - full).max() <= 2
    finally:
        type(ax.yaxis).draw, type(ax.xaxis).draw = original
    # x: new limits every frame, drawn each time; y: frame 1 drawn, frame 2 rendered as the
    # layer (its limits held), frames 3-4 reused, frames 5 and 6 new limits (drawn)
    assert drawn == {"x": 6, "y": 4}


def dashed_grown_and_full(tmp_path, *, simplify: bool):
    """A dashed curve grown over 5 frames, through a NaN gap and an excursion far off the
    canvas (Agg restarts the dash pattern after each): the last frame, the full draw, and
    the joints' columns [px]."""
    with mpl.rc_context({"path.simplify": simplify}):
        fig = new_figure(width=6.0, height=3.0)
        ax = fig.subplots()
        (dashed,) = ax.plot([], [], color="C3", ls="--", lw=1.5)
        ax.set_xlim(0.0, 10.0)
        ax.set_ylim(-1.5, 1.5)
        t = np.linspace(0.0, 10.0, 2000)
        y = 0.5 * np.cos(3 * t) + 0.3 * np.sin(17 * t)
        y[(t > 4.0) & (t < 4.5)] = 1e3  # off the canvas and back, inside the 4th piece
        y[(t > 6.0) & (t < 6.3)] = np.nan  # a gap, inside the 4th piece
        joints = []
        with BlitGifWriter(fig, tmp_path / "d.gif", fps=5, dpi=80, growing=[dashed]) as writer:
            for n in (100, 700, 1000, 1300, 1999):
                dashed.set_data(t[: n + 1], y[: n + 1])
                writer.grab_frame()
                joints.append(ax.transData.transform((t[n], 0.0))[0])
            blitted = np.asarray(writer.frames[-1]).astype(int)
            full = full_draw(writer)
            dashed.set_linestyle("-")
            solid = full_draw(writer)
            dashed.set_visible(False)
            bare = full_draw(writer)
    ink = [int((np.any(im < 128, axis=-1) & ~np.any(bare < 250, axis=-1)).sum())
           for im in (blitted, solid)]  # fmt: skip
    return blitted, full, ink, np.array(joints[:-1])


def test_a_dashed_growing_line_continues_its_pattern(tmp_path):
    blitted, full, ink, joints = dashed_grown_and_full(tmp_path, simplify=False)
    d = np.abs(blitted - full).max(-1)
    # the dashes where the whole line has them (restarted after the gap and the excursion as
    # Agg restarts them): the pixels differ only at the joints (blended twice there)
    cols = np.nonzero(d > 2)[1]
    assert np.all(np.min(np.abs(cols[:, None] - joints[None, :]), axis=1) <= 2.5)
    assert cols.size <= 4 * 8
    # and they are dashes: Matplotlib's "--" is 3.7 on, 1.6 off (x the line width), 70 % of
    # the line's length inked (its strong pixels, against the same line drawn solid)
    assert 0.6 < ink[0] / ink[1] < 0.8


def test_a_dashed_growing_line_simplified_differs_below_a_pixel(tmp_path):
    blitted, full, _, _ = dashed_grown_and_full(tmp_path, simplify=True)
    d = np.abs(blitted - full).max(-1)
    ink = np.any(full < 250, axis=-1) | np.any(blitted < 250, axis=-1)
    near = ink.copy()
    for axis in (0, 1):  # within one pixel of the drawn curve
        near |= np.roll(ink, 1, axis) | np.roll(ink, -1, axis)
    assert not np.any((d > 2) & ~near)
    assert d.max() <= 128


def test_the_frozen_layout_fits_the_widest_north_labels_of_the_mission(tmp_path):
    """The mission GIF lays out once (:meth:`BlitGifWriter.lay_out`), for the view whose north
    tick labels are the widest, so the axis label stays on the canvas in every frame (laid
    out on the first frame's two-digit labels, the three-digit ones of a later frame pushed it
    off: x0 = -4.8 px)."""
    from usblkit.figures.mission import _widest_labels

    centres = np.array([[0.0, 24.0], [0.0, 60.0], [0.0, 430.0], [0.0, 40.0]])
    window = 30.0
    fig = new_figure(width=12.8, height=6.0)
    ax, _ = fig.subplots(1, 2, width_ratios=[1.0, 1.1])
    ax.set_aspect("equal")
    ax.set_ylabel("north y [m]")
    ax.set_xlim(-window, window)
    (dot,) = ax.plot([0.0], [0.0], "o")
    writer = BlitGifWriter(fig, tmp_path / "a.gif", fps=4, dpi=100, moving=[ax.yaxis, dot])
    with writer:
        i = _widest_labels(ax, centres, window, writer.canvas.get_renderer())
        assert i == 2  # three-digit labels: wider than the two-digit ones of the other views
        ax.set_ylim(centres[i, 1] - window, centres[i, 1] + window)
        writer.lay_out()
        for cy in centres[:, 1]:
            ax.set_ylim(cy - window, cy + window)
            dot.set_data([0.0], [cy])
            writer.grab_frame()
            assert ax.yaxis.label.get_window_extent().x0 >= 0.0, cy
        with pytest.raises(RuntimeError, match="before the first frame"):
            writer.lay_out()
