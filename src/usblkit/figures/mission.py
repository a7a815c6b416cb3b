"""Mission figures: tracks, estimation error with ±2σ bands, fix timeline, and a GIF animation.

Inputs are :class:`usblkit.mission.MissionResult` objects; nothing here computes a model.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from usblkit.figures._animation import BlitGifWriter
from usblkit.figures._common import new_figure
from usblkit.mission import FIX, NEGATIVE_MARGIN, OUT_OF_RANGE, MissionResult

__all__ = ["animate_mission", "plot_mission"]

_OUTCOME_STYLE = {
    FIX: ("tab:green", "fix"),
    OUT_OF_RANGE: ("0.55", "out of range"),
    NEGATIVE_MARGIN: ("tab:red", "EM < 0"),
}


def _colors(m: int) -> list[str]:
    base = ["tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]
    return [base[k % len(base)] for k in range(m)]


def plot_mission(result: MissionResult, *, title: str = "") -> Figure:
    """Three views of a mission.

    Left: the tracks in the horizontal plane (true AUV tracks, EKF estimates, the AUVs' own dead
    reckoning dotted, the USV track in black, the last task circles). Right, one row per AUV:
    the east and north estimation errors [m] with the EKF's ±2σ band (shaded) and the PCRLB's
    ±2σ (dashed). Bottom right: the TDMA timeline, one mark per interrogation coloured by its
    outcome, with the USV's re-plans as ticks.
    """
    r = result
    m = len(r.names)
    t_min = r.times / 60.0
    cols = _colors(m)
    fig = new_figure(width=13.0, height=2.0 + 1.6 * (m + 1))
    gs = fig.add_gridspec(m + 1, 2, width_ratios=[1.0, 1.35])
    ax_map = fig.add_subplot(gs[:, 0])
    ax_map.plot(r.usv_pose[:, 0], r.usv_pose[:, 1], color="k", lw=0.6, label="USV")
    for k in range(m):
        ax_map.plot(*r.true_position[:, k, :2].T, color=cols[k], lw=1.2, label=r.names[k])
        ax_map.plot(*r.estimate[:, k, :2].T, color=cols[k], lw=0.6, ls="--")
        ax_map.plot(*r.dr_position[:, k].T, color=cols[k], lw=0.8, ls=":", alpha=0.8)
        tp = r.task_point[-1, k]
        radius = float(np.max(np.hypot(*(r.true_position[-1, k, :2] - tp))))
        ax_map.add_patch(
            _circle(tp, max(radius, 1.0), color=cols[k])  # the AUV's task circle at the end
        )
    ax_map.plot(*r.usv_pose[0, :2], marker="^", color="k", ms=7, ls="none")
    span = np.ptp(
        np.concatenate([r.usv_pose[:, :2], r.true_position[:, :, :2].reshape(-1, 2)]), axis=0
    )
    if max(span) <= 3.0 * max(min(span), 1e-9):
        ax_map.set_aspect("equal", adjustable="datalim")
    else:  # a long, thin survey: equal axes would leave the panel empty
        ax_map.text(
            0.01, 0.01, "axes not to scale", transform=ax_map.transAxes, fontsize=8, color="0.4"
        )
    ax_map.set_xlabel("east x [m]")
    ax_map.set_ylabel("north y [m]")
    ax_map.set_title("tracks: true (solid), EKF (dashed), dead reckoning (dotted)")
    handles = [Line2D([], [], color="k", lw=0.8, label="USV")] + [
        Line2D([], [], color=cols[k], lw=1.5, label=r.names[k]) for k in range(m)
    ]
    ax_map.legend(handles=handles, loc="best", fontsize=8)

    err = r.position_error
    sig = np.sqrt(np.diagonal(r.covariance[..., :2, :2], axis1=-2, axis2=-1))
    bnd = np.sqrt(np.diagonal(r.pcrlb[..., :2, :2], axis1=-2, axis2=-1))
    first = None
    for k in range(m):
        ax = fig.add_subplot(gs[k, 1], sharex=first)
        first = first or ax
        for i, (lab, shade) in enumerate((("east", cols[k]), ("north", "0.3"))):
            ax.fill_between(
                t_min, -2 * sig[:, k, i], 2 * sig[:, k, i], color=shade, alpha=0.15, lw=0
            )
            ax.plot(t_min, err[:, k, i], color=shade, lw=0.7, label=f"{lab} error")
        ax.plot(t_min, 2 * bnd[:, k, 0], color="k", ls="--", lw=0.7, label="±2σ PCRLB (east)")
        ax.plot(t_min, -2 * bnd[:, k, 0], color="k", ls="--", lw=0.7)
        lim = 4.0 * float(np.percentile(sig[len(t_min) // 10 :, k, :], 99)) + 1e-9
        ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"{r.names[k]}\nerror [m]")
        ax.tick_params(labelbottom=False)
        if k == 0:
            ax.set_title("estimation error with EKF ±2σ (shaded) and PCRLB ±2σ (dashed)")
            ax.legend(loc="upper right", fontsize=7, ncols=3)
    ax_t = fig.add_subplot(gs[m, 1], sharex=first)
    for code, (color, label) in _OUTCOME_STYLE.items():
        sel = r.slot_outcome == code
        ax_t.scatter(
            r.slot_start[sel] / 60.0,
            r.slot_auv[sel],
            s=4,
            marker="|",
            color=color,
            label=f"{label} ({int(sel.sum())})",
            linewidths=0.8,
        )
    for tr in r.replan_times:
        ax_t.axvline(tr / 60.0, color="k", lw=0.5, alpha=0.4)
    ax_t.set_yticks(range(m), list(r.names))
    ax_t.set_ylim(m - 0.5, -0.5)
    ax_t.set_xlabel("time [min]")
    ax_t.set_title(f"TDMA interrogations by outcome; vertical lines: {len(r.replan_times)} plans")
    ax_t.legend(loc="upper right", fontsize=7, ncols=3, markerscale=3)
    if title:
        fig.suptitle(title)
    return fig


def _circle(centre: np.ndarray, radius: float, *, color: str) -> Circle:

    return Circle(tuple(centre), radius, fill=False, color=color, lw=0.6, alpha=0.6)


def animate_mission(
    result: MissionResult,
    path: str | os.PathLike[str],
    *,
    frames: int = 60,
    fps: int = 8,
    dpi: int = 80,
    window: float | None = None,
) -> Path:
    """Write a GIF of the mission (layout drawn once, then only what moves); returns the path.

    Left: a window that follows the formation, with the AUVs (true: dots, EKF: crosses with a
    2σ circle scaled ×10 for visibility), their task circles and the USV with its recent trail.
    Right: each AUV's horizontal error |e| [m] and the EKF's 2σ up to the frame's time.
    """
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

    fig = new_figure(width=10.0, height=4.6)
    ax, ax_e = fig.subplots(1, 2, width_ratios=[1.0, 1.1])
    ax.set_aspect("equal")
    ax.set_xlabel("east x [m]")
    ax.set_ylabel("north y [m]")
    (usv_trail,) = ax.plot([], [], color="k", lw=0.8)
    (usv_dot,) = ax.plot([], [], marker="^", color="k", ms=8, ls="none", label="USV")
    truth = ax.scatter(np.zeros(m), np.zeros(m), c=cols, s=30, zorder=3)
    (est_pts,) = ax.plot([], [], "kx", ms=6, label="EKF (2σ ×10)")
    rings = [ax.add_patch(Circle((0, 0), 1.0, fill=False, color=cols[k], lw=0.8)) for k in range(m)]
    tasks = [
        ax.add_patch(Circle((0, 0), 1.0, fill=False, color=cols[k], lw=0.5, ls=":"))
        for k in range(m)
    ]
    ax.legend(loc="upper right", fontsize=7)
    title = ax.set_title("")
    lines = [ax_e.plot([], [], color=cols[k], lw=0.8, label=r.names[k])[0] for k in range(m)]
    bands = [ax_e.plot([], [], color=cols[k], lw=0.6, ls="--")[0] for k in range(m)]
    ax_e.set_xlim(t_min[0], t_min[-1] if t_min[-1] > t_min[0] else 1.0)
    ax_e.set_ylim(0.0, 1.2 * float(max(np.max(err[len(err) // 20 :]), np.max(sig2[-1]), 1e-6)))
    ax_e.set_xlabel("time [min]")
    ax_e.set_ylabel("horizontal error |e| [m]")
    ax_e.set_title("EKF error (solid) and 2σ (dashed)")
    ax_e.legend(loc="upper right", fontsize=7)
    radius = float(
        np.max(np.hypot(*np.moveaxis(r.true_position[0, :, :2] - r.task_point[0], -1, 0)))
    )

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    legend_e = ax_e.get_legend()
    # the left panel follows the formation (its limits and ticks change): redrawn whole; on the
    # right only the growing curves move (and the legend, drawn over them as before)
    moving = [*lines, *bands, *([legend_e] if legend_e is not None else [])]
    with BlitGifWriter(fig, out, fps=fps, dpi=dpi, moving=moving, redrawn_axes=[ax]) as writer:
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
