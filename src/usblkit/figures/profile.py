"""Figures of sound-speed profiles and of the eigenrays between two depths (beyond the paper).

:func:`plot_profile` is ``usblkit profile show --plot``'s figure: c(z) as read, with the nodes;
:func:`plot_eigenrays` draws every eigenray of :func:`usblkit.ocean.eigenrays` (direct, turned,
reflected) by following each launch direction for its travel time
(:func:`usblkit.ocean.ray_endpoint_at_time`), labelled with its arrival time.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from usblkit import ocean
from usblkit.figures._common import new_figure

__all__ = ["draw_eigenrays", "plot_eigenrays", "plot_profile"]


def plot_profile(profile: ocean.SoundSpeedProfile, *, title: str = "") -> Figure:
    """c(z) [m/s] against depth [m] (down), the table's nodes marked when there are few."""
    fig = new_figure(width=4.2, height=5.0)
    ax = fig.add_subplot()
    z, c = profile.depth, profile.speed
    ax.plot(c, z, color="C0", lw=1.2, marker="." if z.size <= 60 else None, ms=4)
    if profile.bottom_depth is not None:
        ax.axhline(profile.bottom_depth, color="0.4", lw=1.0, ls="--", label="bottom")
        ax.legend(loc="lower left", frameon=False)
    ax.set_ylim(float(z[-1]), float(z[0]))
    ax.set_xlabel("sound speed c [m/s]")
    ax.set_ylabel("depth [m]")
    ax.set_title(title or profile.name or "sound-speed profile", fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.5)
    return fig


def _family(rays: ocean.Eigenrays, k: int) -> str:
    if rays.direct[k]:
        return "direct"
    parts = []
    for n, word in ((rays.turning_points[k], "turning point"),
                    (rays.surface_reflections[k], "surface"),
                    (rays.bottom_reflections[k], "bottom")):  # fmt: skip
        if n > 0:
            parts.append(f"{n} {word}" + ("s" if n > 1 and word == "turning point" else ""))
    return ", ".join(parts)


def draw_eigenrays(
    ax: Axes,
    profile: ocean.SoundSpeedProfile,
    *,
    source_depth: float,
    receiver_depth: float,
    horizontal_distance: float,
    max_events: int = 4,
    samples: int = 400,
) -> ocean.Eigenrays:
    """Draw every eigenray on ``ax`` (x [m] right, depth [m] down); returns the rays."""
    rays = ocean.eigenrays(
        profile, source_depth=source_depth, receiver_depth=receiver_depth,
        horizontal_distance=horizontal_distance, max_events=max_events,
    )  # fmt: skip
    n = int(rays.count)
    for k in range(n):
        T = float(rays.travel_time[k])
        t = np.linspace(0.0, T, samples)
        end = ocean.ray_endpoint_at_time(
            profile, source_depth=np.full(t.shape, source_depth),
            launch_angle=np.full(t.shape, float(rays.launch_angle[k])), travel_time=t,
            follow_turns=True,
        )  # fmt: skip
        label = f"{T:.6f} s: {_family(rays, k)}" + (" (first)" if k == 0 else "")
        ax.plot(end.horizontal_distance, end.depth, lw=1.6 if k == 0 else 1.0,
                color=f"C{k % 10}", label=label)  # fmt: skip
    ax.plot([0.0], [source_depth], "k^", ms=6)
    ax.plot([horizontal_distance], [receiver_depth], "ko", ms=5)
    ax.set_xlabel("horizontal distance [m]")
    ax.set_ylabel("depth [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="best", fontsize=7, frameon=False, title="arrival", title_fontsize=7)
    return rays


def plot_eigenrays(
    cases: list[tuple[str, ocean.SoundSpeedProfile, float, float, float, float]],
) -> Figure:
    """One row per case (title, profile, source depth, receiver depth, distance, max depth
    shown): the profile c(z) and every eigenray of the case."""
    fig = new_figure(width=8.0, height=3.0 * len(cases))
    grid = fig.add_gridspec(len(cases), 2, width_ratios=(1, 4))
    for row, (title, profile, zs, zr, X, zmax) in enumerate(cases):
        ax_c = fig.add_subplot(grid[row, 0])
        keep = profile.depth <= zmax
        z = np.r_[profile.depth[keep], zmax]
        ax_c.plot(profile.speed_at(z), z, color="0.2", lw=1.2)
        ax_c.set_ylim(zmax, float(profile.depth[0]))
        ax_c.set_xlabel("c [m/s]")
        ax_c.set_ylabel("depth [m]")
        ax_c.grid(True, lw=0.3, alpha=0.5)
        ax_r = fig.add_subplot(grid[row, 1], sharey=ax_c)
        draw_eigenrays(ax_r, profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
        ax_r.set_ylabel("")
        ax_r.set_title(title, fontsize=9)
    return fig
