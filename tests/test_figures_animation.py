"""Tests of usblkit.figures._animation.BlitGifWriter.

Oracle: a full Agg draw of the same figure state (what ``PillowWriter`` would save) and
Pillow as the independent GIF reader.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageSequence

from usblkit.figures._animation import BlitGifWriter
from usblkit.figures._common import new_figure


def test_blitted_frames_match_full_draws_and_the_gif_reads_back(tmp_path):
    fig = new_figure(width=6.0, height=3.0)
    ax, ax_r = fig.subplots(1, 2)
    (dot,) = ax.plot([], [], "o", color="C1")
    (curve,) = ax_r.plot([], [], color="C0", label="error")
    ax_r.set_xlim(0.0, 10.0)
    ax_r.set_ylim(-1.5, 1.5)
    legend = ax_r.legend(loc="upper right")
    t = np.linspace(0.0, 10.0, 200)
    path = tmp_path / "a.gif"
    mismatch = []
    with BlitGifWriter(
        fig, path, fps=5, dpi=60, moving=[curve, legend], redrawn_axes=[ax]
    ) as writer:
        for n in (10, 80, 150, 199):
            ax.set_xlim(t[n] - 2.0, t[n] + 2.0)  # the left axes follow the point: new ticks
            ax.set_ylim(-2.0, 2.0)
            dot.set_data([t[n]], [np.sin(t[n])])
            curve.set_data(t[: n + 1], np.sin(t[: n + 1]))
            writer.grab_frame()
            blitted = np.asarray(writer.frames[-1])
            for a in (curve, legend):
                a.set_animated(False)
            writer.canvas.draw()  # the oracle: a full draw of the same state
            full = np.asarray(writer.canvas.buffer_rgba())[..., :3]
            for a in (curve, legend):
                a.set_animated(True)
            assert blitted.shape == full.shape
            mismatch.append(np.mean(np.any(blitted != full, axis=-1)))
            # the moving curve is there: its colour appears in the right half
            c0 = np.array([31, 119, 180])
            assert np.any(np.all(np.abs(blitted[:, blitted.shape[1] // 2 :] - c0) < 40, -1))
    # identical but where the curve crosses the frame and ticks (drawn after them here)
    assert max(mismatch) < 0.01
    with Image.open(path) as gif:
        frames = [f.copy() for f in ImageSequence.Iterator(gif)]
        assert gif.info["duration"] == 200
        assert gif.info["loop"] == 0
    assert len(frames) == 4
    assert frames[0].size == (360, 180)
    assert not np.array_equal(
        np.asarray(frames[0].convert("RGB")), np.asarray(frames[-1].convert("RGB"))
    )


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
