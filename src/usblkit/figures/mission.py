"""Mission figures: tracks, estimation error with ±2σ bands, fix timeline, and a GIF animation.

Inputs are :class:`usblkit.mission.MissionResult` objects; nothing here computes a model.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from usblkit._types import FloatArray
from usblkit.figures._animation import BlitGifWriter
from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, new_figure, styled
from usblkit.mission import FIX, NEGATIVE_MARGIN, OUT_OF_RANGE, MissionResult

__all__ = ["animate_mission", "formation_stop_time", "plot_mission"]

_OUTCOME_STYLE = {
    FIX: (OKABE_ITO["green"], "fix"),
    OUT_OF_RANGE: ("0.55", "out of range"),
    NEGATIVE_MARGIN: (OKABE_ITO["vermillion"], "EM < 0"),
}
#: Marker per AUV, paired with its colour (never colour alone).
_MARKERS = ("o", "s", "^", "D", "v", "P")


def _colors(m: int) -> list[str]:
    base = [OKABE_ITO[c] for c in ("blue", "orange", "purple", "green", "sky", "vermillion")]
    return [base[k % len(base)] for k in range(m)]


def formation_stop_time(result: MissionResult) -> float | None:
    """Time [s] after which no task point moves again (the formation's path ended), or None."""
    r = result
    if r.times.size < 2:
        return None
    step = np.max(np.hypot(*np.moveaxis(np.diff(r.task_point, axis=0), -1, 0)), axis=-1)  # (T-1,)
    moving = np.flatnonzero(step > 1e-9)
    if moving.size == 0 or moving[-1] + 1 >= r.times.size - 1:
        return None
    return float(r.times[moving[-1] + 1])


@styled
def plot_mission(result: MissionResult, *, title: str = "") -> Figure:
    """Three views of a mission.

    Top: the tracks in the horizontal plane, limits fitted to the data (true AUV tracks, EKF
    estimates dashed, dead reckoning dotted, the USV in black), with an inset at metre scale
    where truth and EKF can be told apart. Middle, one row per AUV: the east and north
    estimation errors [m] with the EKF's ±2σ band (shaded) and the PCRLB's ±2σ (dashed).
    Bottom: the time since each AUV's previous fix at every fix (its fix rate in the legend),
    misses marked. A vertical line marks when the formation stops.
    """
    r = result
    m = len(r.names)
    cols = _colors(m)
    stop = formation_stop_time(r)
    fig = new_figure(width=DOUBLE_COLUMN, height=3.2 + 1.0 * m + 1.5)
    gs = fig.add_gridspec(m + 2, 1, height_ratios=[3.0] + [1.0] * m + [1.4])
    top = gs[0].subgridspec(1, 2, width_ratios=[2.4, 1.0])
    _map_panel(fig.add_subplot(top[0]), r, cols)
    _truth_zoom(fig.add_subplot(top[1]), r, cols)
    first = _error_panels(fig, gs, r, cols, stop)
    ax_g = fig.add_subplot(gs[m + 1], sharex=first)
    _gap_panel(ax_g, r, cols, stop)
    if title:
        when = f"; the formation stops at t = {stop / 60.0:.1f} min" if stop is not None else ""
        fig.suptitle(title + when)
    return fig


def _map_panel(ax: Axes, r: MissionResult, cols: list[str]) -> None:
    m = len(r.names)
    ax.plot(r.usv_pose[:, 0], r.usv_pose[:, 1], color="k", lw=0.6)
    for k in range(m):
        ax.plot(*r.true_position[:, k, :2].T, color=cols[k], lw=1.0, ls="-")
        ax.plot(*r.estimate[:, k, :2].T, color=cols[k], lw=0.6, ls="--")
        ax.plot(*r.dr_position[:, k].T, color=cols[k], lw=0.7, ls=":", alpha=0.8)
        ax.plot(*r.true_position[0, k, :2], marker=_MARKERS[k % 6], color=cols[k], ms=4,
                ls="none")  # fmt: skip
    ax.plot(*r.usv_pose[0, :2], marker="^", color="k", ms=5, ls="none")
    pts = np.concatenate(
        [r.usv_pose[:, :2], r.true_position[:, :, :2].reshape(-1, 2), r.dr_position.reshape(-1, 2)]
    )
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.04 * float(np.max(hi - lo)) + 1.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    ax.set_title("tracks: true (solid), EKF (dashed), dead reckoning (dotted); ▲ USV start")
    handles = [Line2D([], [], color="k", lw=0.8, label="USV")] + [
        Line2D([], [], color=cols[k], lw=1.0, marker=_MARKERS[k % 6], ms=4, label=r.names[k])
        for k in range(m)
    ]
    ax.legend(handles=handles, loc="upper left", ncols=m + 1)


def _truth_zoom(inset: Axes, r: MissionResult, cols: list[str]) -> None:
    """The last minute of AUV 1 at metre scale: truth, EKF and the EKF's 2σ circle."""
    n = r.times.size
    lo = max(0, n - int(round(60.0 / max(float(r.times[1] - r.times[0]), 1e-9))) if n > 1 else 0)
    truth, est = r.true_position[lo:, 0, :2], r.estimate[lo:, 0, :2]
    inset.plot(*truth.T, color=cols[0], lw=1.2, ls="-", label="true")
    inset.plot(*est.T, color="k", lw=0.9, ls="--", label="EKF")
    sig2 = 2.0 * float(np.sqrt(np.trace(r.covariance[-1, 0, :2, :2])))
    inset.add_patch(Circle(tuple(est[-1]), sig2, fill=False, color="k", lw=0.6, ls=":"))
    centre = truth.mean(axis=0)
    half = 1.3 * float(max(np.max(np.abs(np.vstack([truth, est]) - centre)), sig2, 0.5))
    inset.set_xlim(centre[0] - half, centre[0] + half)
    inset.set_ylim(centre[1] - half, centre[1] + half)
    inset.set_aspect("equal")
    inset.set_xlabel("east x [m]")
    inset.set_ylabel("north y [m]")
    inset.set_title(f"zoom: {r.names[0]}, last minute\n({2 * half:.0f} m wide)")
    inset.plot([], [], color="k", lw=0.6, ls=":", label="EKF 2σ at the end")
    inset.legend(loc="best")


def _error_panels(
    fig: Figure, gs: Any, r: MissionResult, cols: list[str], stop: float | None
) -> Axes:
    m = len(r.names)
    t_min = r.times / 60.0
    err = r.position_error
    sig = np.sqrt(np.diagonal(r.covariance[..., :2, :2], axis1=-2, axis2=-1))
    bnd = np.sqrt(np.diagonal(r.pcrlb[..., :2, :2], axis1=-2, axis2=-1))
    first: Axes | None = None
    for k in range(m):
        ax = fig.add_subplot(gs[k + 1], sharex=first)
        first = first or ax
        for i, (lab, shade, ls) in enumerate((("east", cols[k], "-"), ("north", "0.3", "--"))):
            ax.fill_between(
                t_min, -2 * sig[:, k, i], 2 * sig[:, k, i], color=shade, alpha=0.15, lw=0
            )
            ax.plot(t_min, err[:, k, i], color=shade, lw=0.7, ls=ls, label=f"{lab} error")
        ax.plot(t_min, 2 * bnd[:, k, 0], color="k", ls=":", lw=0.7, label="±2σ PCRLB (east)")
        ax.plot(t_min, -2 * bnd[:, k, 0], color="k", ls=":", lw=0.7)
        lim = 4.0 * float(np.percentile(sig[len(t_min) // 10 :, k, :], 99)) + 1e-9
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{r.names[k]}\nerror [m]")
        ax.tick_params(labelbottom=False)
        if stop is not None:
            ax.axvline(stop / 60.0, color=OKABE_ITO["vermillion"], lw=0.9, ls="-.")
        if k == 0:
            ax.set_title("estimation error with EKF ±2σ (shaded) and PCRLB ±2σ (dotted)")
            ax.legend(loc="upper right", ncols=3)
    assert first is not None
    return first


def _gap_panel(ax: Axes, r: MissionResult, cols: list[str], stop: float | None) -> None:
    """Time since the previous fix of the same AUV, at each fix; misses as crosses at the top."""
    top = 0.0
    for k, name in enumerate(r.names):
        mine = r.slot_auv == k
        fix = mine & (r.slot_outcome == FIX)
        t_fix = r.slot_start[fix]
        gaps = np.diff(t_fix)
        rate = float(np.mean(r.slot_outcome[mine] == FIX)) if np.any(mine) else 0.0
        label = f"{name}: {int(fix.sum())} fixes ({100 * rate:.1f} % of {int(mine.sum())})"
        ax.plot(t_fix[1:] / 60.0, gaps, _MARKERS[k % 6], ms=2, mfc="none", mew=0.6, color=cols[k],
                ls="none", label=label)  # fmt: skip
        top = max(top, float(gaps.max()) if gaps.size else 0.0)
    for code, marker in ((OUT_OF_RANGE, "x"), (NEGATIVE_MARGIN, "+")):
        miss = r.slot_outcome == code
        if np.any(miss):
            ax.plot(
                r.slot_start[miss] / 60.0,
                np.full(int(miss.sum()), 1.1 * top),
                marker,
                color="0.3",
                ms=4,
                ls="none",
                label=f"{_OUTCOME_STYLE[code][1]} ({int(miss.sum())})",
            )
    for tr in r.replan_times:
        ax.axvline(tr / 60.0, color="k", lw=0.4, alpha=0.25)
    if stop is not None:
        ax.axvline(
            stop / 60.0,
            color=OKABE_ITO["vermillion"],
            lw=0.9,
            ls="-.",
            label=f"formation stops ({stop / 60.0:.1f} min)",
        )
    ax.set_ylim(0.0, 1.25 * top + 1e-9)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("time since\nprevious fix [s]")
    ax.set_title(
        f"TDMA: time between fixes per AUV; faint lines: {len(r.replan_times)} route plans"
    )
    # below the panel, under the time axis: an AUV's entry is ~40 characters, and with the
    # misses and the formation's stop they do not fit one row inside the panel
    handles, labels = ax.get_legend_handles_labels()
    assert ax.figure is not None
    ax.figure.legend(handles, labels, loc="outside lower center", ncols=min(len(handles), 3),
                     markerscale=2)  # fmt: skip


def _gif_legend() -> list[Line2D]:
    return [
        Line2D([], [], marker="^", color="k", ls="-", lw=0.8, ms=8, label="USV and its trail"),
        Line2D([], [], marker="o", color="0.3", ls="none", ms=7, label="AUV, true position"),
        Line2D([], [], marker="x", color="k", ls="none", ms=7, label="EKF estimate"),
        Line2D([], [], color="0.3", lw=1.0, label="EKF 2σ circle × 10"),
        Line2D([], [], color="0.3", lw=0.8, ls=":", label="task circle"),
    ]


def _scale_bar_length(window: float) -> float:
    """A round length [m] near 0.4 of the half-window."""
    target = 0.4 * window
    exp = 10.0 ** math.floor(math.log10(target))
    return float(max(v * exp for v in (1.0, 2.0, 5.0) if v * exp <= target))


def _widest_labels(ax: Axes, centres: FloatArray, window: float, renderer: Any) -> int:
    """The index of the view (``centres`` ± ``window``) whose north tick labels are the
    widest on ``renderer``'s canvas (the y axis' locator and formatter at each view, each
    label's width from the renderer's text metrics: no drawing)."""
    axis = ax.yaxis
    font = axis.get_major_ticks()[0].label1.get_fontproperties()
    best, widest = 0, -1.0
    for i, cy in enumerate(centres[:, 1]):
        lo, hi = cy - window, cy + window
        ax.set_ylim(lo, hi)
        ticks = [t for t in axis.get_major_locator()() if lo <= t <= hi]  # the drawn ones
        labels = axis.get_major_formatter().format_ticks(ticks)
        w = max((renderer.get_text_width_height_descent(t, font, ismath=False)[0]
                 for t in labels), default=0.0)  # fmt: skip
        if w > widest:
            best, widest = i, w
    return best


def animate_mission(
    result: MissionResult,
    path: str | os.PathLike[str],
    *,
    frames: int = 60,
    fps: int = 8,
    dpi: int = 100,
    window: float | None = None,
) -> Path:
    """Write a GIF of the mission (layout drawn once, then only what moves); returns the path.

    Left: a fixed-size window that follows the formation, with a scale bar; the AUVs (true:
    dots, EKF: crosses with their 2σ circle scaled ×10 for visibility), their task circles
    (dotted) and the USV with its recent trail; every symbol is in the legend. Right: each
    AUV's horizontal error ‖e‖ [m] and the EKF's 2σ up to the frame's time. 1280 px wide at
    the default dpi.
    """
    # over 80 lines (a figure): the artists are made once and updated per frame in one loop
    r = result
    m = len(r.names)
    cols = _colors(m)
    n_frames = max(2, int(frames))
    idx = np.unique(np.linspace(0, r.times.size - 1, n_frames).round().astype(int))
    centre = r.task_point.mean(axis=1)  # (T, 2)
    if window is None:
        spread = np.max(np.abs(r.true_position[..., :2] - centre[:, None, :]))
        usv_gap = np.percentile(np.abs(r.usv_pose[:, :2] - centre), 95)
        window = 1.15 * float(max(spread, usv_gap, 10.0))
    err = np.hypot(*np.moveaxis(r.position_error, -1, 0))
    sig2 = 2.0 * np.sqrt(np.trace(r.covariance[..., :2, :2], axis1=-2, axis2=-1))
    t_min = r.times / 60.0

    # 12.8 x 6.0 in at dpi 100: 1280 x 600 px, 10 pt legend text (~14 px)
    fig = new_figure(width=12.8, height=6.0)
    ax, ax_e = fig.subplots(1, 2, width_ratios=[1.0, 1.1])
    ax.set_aspect("equal")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    (usv_trail,) = ax.plot([], [], color="k", lw=0.8)
    (usv_dot,) = ax.plot([], [], marker="^", color="k", ms=9, ls="none")
    truth = ax.scatter(np.zeros(m), np.zeros(m), c=cols, s=40, zorder=3)
    (est_pts,) = ax.plot([], [], "kx", ms=7)
    rings = [ax.add_patch(Circle((0, 0), 1.0, fill=False, color=cols[k], lw=1.0)) for k in range(m)]
    tasks = [
        ax.add_patch(Circle((0, 0), 1.0, fill=False, color=cols[k], lw=0.7, ls=":"))
        for k in range(m)
    ]
    ax.legend(handles=_gif_legend(), loc="upper right", fontsize=10, framealpha=0.9)
    bar = _scale_bar_length(window)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            bar,
            f"{bar:g} m",
            "lower left",
            pad=0.5,
            frameon=False,
            size_vertical=bar / 40.0,
            fontproperties={"size": 10},
        )
    )
    title = ax.set_title("", fontsize=11)
    lines = [ax_e.plot([], [], color=cols[k], lw=1.0, label=r.names[k])[0] for k in range(m)]
    bands = [ax_e.plot([], [], color=cols[k], lw=0.8, ls="--")[0] for k in range(m)]
    ax_e.set_xlim(t_min[0], t_min[-1] if t_min[-1] > t_min[0] else 1.0)
    ax_e.set_ylim(0.0, 1.2 * float(max(np.max(err[len(err) // 20 :]), np.max(sig2[-1]), 1e-6)))
    ax_e.set_xlabel("time [min]", fontsize=11)
    ax_e.set_ylabel("horizontal error |e| [m]", fontsize=11)
    ax_e.set_title("EKF error (solid) and its 2σ (dashed)", fontsize=11)
    ax_e.legend(loc="upper right", fontsize=10)
    radius = float(
        np.max(np.hypot(*np.moveaxis(r.true_position[0, :, :2] - r.task_point[0], -1, 0)))
    )

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    # the left panel follows the formation (its ticks move with its data); on the right the
    # error and 2σ curves grow (only their new points are drawn); legends, labels, the scale
    # bar and the right panel's axes are drawn once
    moving = [ax.xaxis, ax.yaxis, usv_trail, usv_dot, truth, est_pts, *rings, *tasks, title]
    growing = [*lines, *bands]
    with BlitGifWriter(fig, out, fps=fps, dpi=dpi, moving=moving, growing=growing) as writer:
        # laid out once, for the view with the widest north tick labels of the mission (on
        # the first frame's two-digit labels, a later frame's three-digit ones pushed the
        # axis label off the canvas)
        k = _widest_labels(ax, centre[idx], window, writer.canvas.get_renderer())
        cx, cy = centre[idx[k]]
        ax.set_xlim(cx - window, cx + window)
        ax.set_ylim(cy - window, cy + window)
        writer.lay_out()
        for n in idx:
            cx, cy = centre[n]
            ax.set_xlim(cx - window, cx + window)
            ax.set_ylim(cy - window, cy + window)
            lo = max(0, n - 120)
            usv_trail.set_data(r.usv_pose[lo : n + 1, 0], r.usv_pose[lo : n + 1, 1])
            usv_dot.set_data([r.usv_pose[n, 0]], [r.usv_pose[n, 1]])
            truth.set_offsets(r.true_position[n, :, :2])
            est_pts.set_data(r.estimate[n, :, 0], r.estimate[n, :, 1])
            for k in range(m):
                rings[k].set_center(tuple(r.estimate[n, k, :2]))
                rings[k].set_radius(10.0 * float(sig2[n, k]))
                tasks[k].set_center(tuple(r.task_point[n, k]))
                tasks[k].set_radius(max(radius, 0.5))
                lines[k].set_data(t_min[: n + 1], err[: n + 1, k])
                bands[k].set_data(t_min[: n + 1], sig2[: n + 1, k])
            fixes = int(np.sum(r.slot_outcome[r.slot_step <= n] == FIX))
            title.set_text(f"t = {r.times[n] / 60.0:5.1f} min   fixes so far: {fixes}")
            writer.grab_frame()
    return out
