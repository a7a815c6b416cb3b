"""Ray figures: a sound-speed profile, its fan of rays, the eigenrays to the AUVs and what a
straight ray gets wrong (beyond the paper).

The picture an acoustician looks at first (as Bellhop's ray plots): the numbers come from
:func:`usblkit.analysis.ray_picture`, i.e. from :mod:`usblkit.ocean`'s closed-form tracer;
nothing here computes a ray.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from usblkit.analysis import RayPicture
from usblkit.figures._common import DOUBLE_COLUMN, MARKERS, OKABE_ITO, new_figure, styled

__all__ = ["plot_rays"]

_COLORS = tuple(OKABE_ITO[c] for c in ("blue", "vermillion", "green", "orange", "purple", "sky"))


def _km_label(x: float) -> str:
    return f"{x / 1000:g} km" if x >= 1000.0 else f"{x:g} m"


def _profile_panel(ax: Axes, pic: RayPicture) -> None:
    prof = pic.profile
    keep = prof.depth <= pic.max_depth
    z = np.append(prof.depth[keep], pic.max_depth)
    c = np.append(prof.speed[keep], float(prof.speed_at(pic.max_depth)))
    ax.plot(c, z, color="k", lw=1.2, ls="-", marker="o", ms=2.2, markevery=max(1, z.size // 12))
    ax.axhline(pic.array_depth, color=OKABE_ITO["vermillion"], lw=0.7, ls="--")
    ax.axhline(pic.auv_depth, color=OKABE_ITO["blue"], lw=0.7, ls=":")
    ax.set_xlabel("sound speed $c$ [m/s]")
    ax.set_ylabel("depth $z$ [m]")
    ax.set_title("(a) profile", loc="left")
    ax.grid(True)
    ax.tick_params(axis="x", labelrotation=45)


def _fan_panel(ax: Axes, pic: RayPicture) -> None:
    for path in pic.fan_path:
        ok = np.isfinite(path[:, 0])
        ax.plot(path[ok, 0], path[ok, 1], color="0.7", lw=0.5, ls="-", zorder=1)
    for k, X in enumerate(pic.auv_horizontal_distance):
        col, mk = _COLORS[k % 6], MARKERS[k % len(MARKERS)]
        path = pic.eigenray_path[k]
        if np.all(np.isnan(path)):  # a shadow zone: no direct ray reaches the AUV
            ax.plot([X], [pic.auv_depth], marker=mk, color=col, ms=4.5, ls="none", zorder=4)
            ax.annotate(f"{_km_label(float(X))}: shadow zone", (X, pic.auv_depth), xytext=(0, 5),
                        fontsize=7, color=col, textcoords="offset points", ha="center",
                        va="bottom")  # fmt: skip
            continue
        ax.plot(path[:, 0], path[:, 1], color=col, lw=1.3, ls="-", zorder=3)
        ax.plot([0.0, X], [pic.array_depth, pic.auv_depth], color=col, lw=0.8, ls=":", zorder=2)
        ax.plot([X], [pic.auv_depth], marker=mk, color=col, ms=4.5, ls="none", zorder=4)
        fx, fz = pic.straight_fix[k]
        ax.plot([fx], [fz], marker=mk, color=col, mfc="white", mew=1.0, ms=4.5, ls="none", zorder=4)
        ax.annotate(_km_label(float(X)), (X, pic.auv_depth), xytext=(0, -5), fontsize=7,
                    color=col, textcoords="offset points", ha="center", va="top")  # fmt: skip
    ax.plot([0.0], [pic.array_depth], marker="v", color=OKABE_ITO["vermillion"], ms=5, ls="none",
            clip_on=False, zorder=5)  # fmt: skip
    ax.set_xlim(0.0, pic.max_range)
    ax.set_ylim(pic.max_depth, 0.0)
    ax.set_xlabel("horizontal distance $x$ [m]")
    ax.set_title(f"(b) rays from the array at {pic.array_depth:g} m (fan every 5°)", loc="left")
    ax.tick_params(labelleft=False)
    ax.grid(True)
    handles = [
        Line2D([], [], color="0.7", lw=0.8, ls="-", label="fan of rays"),
        Line2D([], [], color="0.2", lw=1.3, ls="-", label="eigenray to the AUV"),
        Line2D([], [], color="0.2", lw=0.8, ls=":", label="straight line it replaces"),
        Line2D([], [], color="0.2", marker="o", ms=4.5, ls="none", label="AUV"),
        Line2D([], [], color="0.2", marker="o", mfc="white", ms=4.5, ls="none",
               label="straight-ray fix: c(array)·T along the eigenray"),
        Line2D([], [], color=OKABE_ITO["vermillion"], marker="v", ms=5, ls="none", label="array"),
    ]  # fmt: skip
    ax.figure.legend(handles=handles, loc="outside lower center", ncols=3)


def _error_panels(ax_t: Axes, ax_a: Axes, pic: RayPicture) -> None:
    x = pic.range_grid
    ax_t.plot(x, 1e3 * pic.travel_time_error, color="k", lw=1.2, ls="-")
    ax_a.plot(x, np.degrees(pic.angle_error), color="k", lw=1.2, ls="--")
    S = np.hypot(pic.auv_horizontal_distance, pic.auv_depth - pic.array_depth)
    dt = 1e3 * (pic.eigenray_travel_time - S / pic.array_speed)
    da = np.degrees(pic.eigenray_launch_angle - pic.line_of_sight_angle)
    for k, X in enumerate(pic.auv_horizontal_distance):
        col, mk = _COLORS[k % 6], MARKERS[k % len(MARKERS)]
        ax_t.plot([X], [dt[k]], marker=mk, color=col, ms=4.5, ls="none")
        ax_a.plot([X], [da[k]], marker=mk, color=col, ms=4.5, ls="none")
    ax_t.set_ylabel("$T$ − straight $S/c$(array) [ms]")
    ax_t.set_title(f"(c) travel-time error at $z$ = {pic.auv_depth:g} m", loc="left")
    ax_a.set_ylabel("launch − line-of-sight angle [°]")
    ax_a.set_title(f"(d) angle error at $z$ = {pic.auv_depth:g} m", loc="left")
    for ax in (ax_t, ax_a):
        ax.set_xlim(0.0, pic.max_range)
        ax.set_xlabel("horizontal distance $x$ [m]")
        ax.axhline(0.0, color="0.5", lw=0.6, ls="-")
        ax.grid(True)


@styled
def plot_rays(picture: RayPicture, *, title: str = "") -> Figure:
    """Four panels of a :class:`usblkit.analysis.RayPicture` (7.0 in wide).

    Panel (a): the sound-speed profile c(z) (dashed: the array's depth, dotted: the AUVs');
    panel (b): the fan of rays from the array, and per AUV (one colour and marker each) its
    eigenray (solid), the straight line of sight it replaces (dotted) and where a straight-ray
    processor puts it (open marker); panels (c) and (d): the travel-time error and the angle
    error of the straight line against horizontal distance at the AUVs' depth, AUVs marked.
    """
    fig = new_figure(width=DOUBLE_COLUMN, height=4.9)
    gs = fig.add_gridspec(2, 4, height_ratios=[1.6, 1.0], width_ratios=[0.75, 1.0, 1.0, 1.0])
    ax_c = fig.add_subplot(gs[0, 0])
    ax_f = fig.add_subplot(gs[0, 1:], sharey=ax_c)
    ax_t = fig.add_subplot(gs[1, :2])
    ax_a = fig.add_subplot(gs[1, 2:])
    _fan_panel(ax_f, picture)
    _profile_panel(ax_c, picture)
    _error_panels(ax_t, ax_a, picture)
    if title:
        fig.suptitle(title)
    return fig
