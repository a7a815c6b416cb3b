"""Route figure (Fig. 6 of [1]): AUV circles, the planned USV route, poses and contacts."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from usblkit._types import ArrayLike
from usblkit.figures._common import OKABE_ITO, SINGLE_COLUMN, new_figure, styled
from usblkit.planning import Route

__all__ = ["plot_route"]


def _label_spot(
    x: float, y: float, r: float, route: np.ndarray, circles: np.ndarray, span: float
) -> tuple[float, float, str, str]:
    """Where to write a circle's label: of eight spots around it, the farthest from the route
    and from the other circles (so the route line never crosses the label)."""
    ang = np.arange(8) * (np.pi / 4.0)
    d = r + 0.05 * span
    cand = np.column_stack([x + d * np.cos(ang), y + d * np.sin(ang)])
    # a label is ~0.2 span wide, two lines high: test points across it, on the side of the
    # circle it extends to (right of a spot on the right, left of one on the left)
    side = np.sign(np.round(np.cos(ang), 6))[:, None]
    offsets = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.1, 0.05], [0.1, -0.05]]) * span
    probe = cand[:, None, :] + np.stack(
        [
            side * offsets[None, :, 0] - (side == 0) * 0.1 * span,
            np.broadcast_to(offsets[:, 1], (8, 5)),
        ],
        axis=-1,
    )
    dist_route = np.min(
        np.hypot(*(probe[:, :, None, :] - route[None, None, :, :]).transpose(3, 0, 1, 2)),
        axis=(1, 2),
    )
    others = circles[np.hypot(circles[:, 0] - x, circles[:, 1] - y) > 1e-9]
    if others.size:
        gap = np.hypot(*(cand[:, None, :] - others[None, :, :2]).transpose(2, 0, 1)) - others[:, 2]
        dist_route = np.minimum(dist_route, np.min(gap, axis=1))
    # stay inside the data's bounding box (the title and the axes edges are outside it)
    pts = np.vstack([route, circles[:, :2] - circles[:, 2:3], circles[:, :2] + circles[:, 2:3]])
    lo, hi = pts.min(axis=0) + 0.05 * span, pts.max(axis=0) - 0.05 * span
    inside = np.all((cand >= lo) & (cand <= hi), axis=1)
    best = int(np.argmax(np.where(inside, dist_route, dist_route - 10.0 * span)))
    c, s_ = math.cos(ang[best]), math.sin(ang[best])
    ha = "left" if c > 0.3 else "right" if c < -0.3 else "center"
    va = "bottom" if s_ > 0.3 else "top" if s_ < -0.3 else "center"
    return float(cand[best, 0]), float(cand[best, 1]), ha, va


def _arrow(ax: Axes, pose: np.ndarray, length: float, color: str, label: str, marker: str) -> None:
    x, y, h = (float(v) for v in pose[:3])
    ax.annotate(
        "",
        xy=(x + length * math.cos(h), y + length * math.sin(h)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.4, "mutation_scale": 10},
        zorder=6,
    )
    ax.plot([x], [y], marker, color=color, ms=4.5, zorder=6)
    ax.plot([], [], marker=marker, ms=4.5, ls="none", color=color, label=label)


@styled
def plot_route(
    route: Route,
    circles: ArrayLike,
    start: ArrayLike,
    goal: ArrayLike,
    ax: Axes | None = None,
    *,
    title: str | None = None,
    step: float | None = None,
) -> Figure:
    """Plot a planned route like Fig. 6 of [1].

    Parameters
    ----------
    route : Route
        Result of :func:`usblkit.planning.plan_route`.
    circles : array_like, (k, 3)
        The planner's input (x, y, r̂) [m]; r̂_k is drawn dotted when smaller than the planning
        radius r_k (``route.radii``), which is drawn solid.
    start, goal : array_like, (3,)
        Poses (x [m], y [m], heading [rad]); drawn as arrows.
    ax : matplotlib Axes, optional
        Draw into this axes; a new pyplot-free Figure otherwise.
    title : str, optional
        Axes title (default: length, order and mode).
    step : float, optional
        Sampling step of the route [m] (default r_s / 20).

    Returns
    -------
    Figure
    """
    # over 80 lines (a figure): circles, labels, route, contacts and poses drawn in order
    circ = np.asarray(circles, dtype=float).reshape(-1, 3)
    s = np.asarray(start, dtype=float)
    g = np.asarray(goal, dtype=float)
    if ax is None:
        fig = new_figure(width=SINGLE_COLUMN, height=4.1)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.get_figure()  # type: ignore[assignment]
    blue, red = OKABE_ITO["blue"], OKABE_ITO["vermillion"]
    pts = route.sample(step or route.turning_radius / 20.0)
    span = float(np.ptp(np.vstack([pts[:, :2], circ[:, :2]]), axis=0).max()) if len(circ) else 1.0
    arrow = 0.08 * max(span, 1.0)
    # where the contact numbers go: just outside each contact, away from its circle's centre
    numbers = np.empty((len(route.order), 2))
    for n, (k, p) in enumerate(zip(route.order, route.contacts, strict=True)):
        cx, cy = circ[k, 0], circ[k, 1]
        d = math.hypot(p[0] - cx, p[1] - cy) or 1.0
        numbers[n] = (p[0] + 0.05 * span * (p[0] - cx) / d, p[1] + 0.05 * span * (p[1] - cy) / d)
    for k, (x, y, rh) in enumerate(circ):
        rk = float(route.radii[k])
        ax.add_patch(Circle((x, y), rk, fill=True, fc=blue, alpha=0.10, ec="none"))
        ax.add_patch(Circle((x, y), rk, fill=False, ec=blue, lw=1.0))
        if rh < rk - 1e-9:
            ax.add_patch(Circle((x, y), rh, fill=False, ec=blue, lw=0.6, ls=":"))
        ax.plot([x], [y], marker="x", color=blue, ms=5, mew=1.2, zorder=5)
        lx, ly, ha, va = _label_spot(x, y, rk, np.vstack([pts[:, :2], numbers]), circ, span)
        ax.text(
            lx,
            ly,
            f"AUV {k + 1}\n$r_{{{k + 1}}}$ = {rk:g} m",
            fontsize=7,
            color=blue,
            ha=ha,
            va=va,
            zorder=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1.0},
        )
    ax.plot(pts[:, 0], pts[:, 1], color=red, lw=1.4, ls="-", label=f"route, {route.length:.2f} m")
    # leg boundaries (contacts), numbered in visiting order
    for n, p in enumerate(route.contacts, start=1):
        ax.plot([p[0]], [p[1]], "o", mfc="white", mec=red, mew=1.2, ms=4.5, zorder=7)
        ax.text(
            float(numbers[n - 1, 0]),
            float(numbers[n - 1, 1]),
            str(n),
            fontsize=8,
            fontweight="bold",
            color=red,
            ha="center",
            va="center",
            zorder=8,
        )
    _arrow(ax, s, arrow, OKABE_ITO["green"], "start pose (arrow: heading)", "s")
    _arrow(ax, g, arrow, OKABE_ITO["orange"], "goal pose (arrow: heading)", "D")
    ax.plot([], [], "o", mfc="white", mec=red, mew=1.2, ms=4.5, ls="none",
            label="contacts (visit order)")  # fmt: skip
    ax.plot([], [], "x", color=blue, mew=1.2, ms=5, ls="none", label="AUV; circle $r_k$ (filled)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    order = " → ".join(f"AUV {k + 1}" for k in route.order)
    ax.set_title(
        title
        if title is not None
        else f"{route.mode} mode, $r_s$ = {route.turning_radius:g} m: {order}"
    )
    ax.grid(True)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2, fontsize=7)
    return fig
