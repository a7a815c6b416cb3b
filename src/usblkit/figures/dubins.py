"""Dubins figure: the six words between one pose pair, the shortest highlighted.

The paths come from :func:`usblkit.dubins.path`; this module only draws them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from usblkit import dubins
from usblkit.figures._common import DOUBLE_COLUMN, new_figure, styled

__all__ = ["plot_dubins_words"]

#: One colour per word (Okabe-Ito, colour-blind safe), in :data:`usblkit.dubins.WORDS` order.
WORD_COLOURS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9")
#: And a line style per word (the shortest is drawn solid and thick), so none is told apart
#: by colour alone.
_WORD_STYLES = ("--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1)), (0, (1, 1)))


def _pose_arrow(ax: Axes, pose: Sequence[float], rho: float, colour: str, label: str) -> None:
    x, y, h = pose
    ax.annotate(
        "",
        xy=(x + 0.8 * rho * math.cos(h), y + 0.8 * rho * math.sin(h)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.5},
        zorder=5,
    )
    ax.plot([x], [y], "o", color=colour, ms=4.5, zorder=6)
    ax.annotate(label, (x, y), textcoords="offset points", xytext=(-6, -14), color=colour)


@styled
def plot_dubins_words(
    start: Sequence[float],
    goal: Sequence[float],
    turning_radius: float,
    ax: Axes | None = None,
    *,
    step: float | None = None,
) -> Figure:
    """Draw every feasible Dubins word from ``start`` to ``goal``, the shortest highlighted.

    Parameters
    ----------
    start, goal : sequence of 3 float
        Poses (x [m], y [m], yaw [rad], counter-clockwise from +x).
    turning_radius : float
        rho [m], > 0.
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made when omitted.
    step : float, optional
        Sampling step along the paths [m]; default ``turning_radius / 50``.

    Returns
    -------
    Figure
        The figure holding ``ax``. Each drawn path is a ``Line2D`` with ``gid="dubins-<WORD>"``
        and a legend entry with its length; the shortest is drawn thick and solid, the others
        thin and dashed. Infeasible words are listed in the legend as such, not drawn. The four
        turning circles at the start and goal are drawn faintly.
    """
    rho = float(turning_radius)
    best = dubins.shortest_path(start, goal, turning_radius=rho)
    if ax is None:
        fig = new_figure(width=DOUBLE_COLUMN, height=4.2)
        ax = fig.add_subplot()
    else:
        fig = ax.get_figure()  # type: ignore[assignment]
    step = rho / 50.0 if step is None else float(step)

    for pose in (start, goal):  # turning circles
        x, y, h = map(float, pose)
        for side in (1.0, -1.0):
            centre = (x - side * rho * math.sin(h), y + side * rho * math.cos(h))
            ax.add_patch(Circle(centre, rho, fill=False, color="0.8", lw=0.8, zorder=1))

    _, total = dubins.all_word_lengths(start, goal, turning_radius=rho)
    for code, word in enumerate(dubins.WORDS):
        colour = WORD_COLOURS[code]
        if not np.isfinite(total[code]):
            ax.plot([], [], color=colour, lw=0, label=f"{word}: infeasible")
            continue
        p = dubins.path(start, goal, turning_radius=rho, word=word)
        pts = p.sample(step)
        shortest = word == best.word
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color=colour,
            lw=2.4 if shortest else 1.0,
            ls="-" if shortest else _WORD_STYLES[code],
            zorder=4 if shortest else 3,
            gid=f"dubins-{word}",
            label=f"{word}: {p.length:.2f} m" + ("  (shortest)" if shortest else ""),
        )

    _pose_arrow(ax, tuple(map(float, start)), rho, "black", "start")
    _pose_arrow(ax, tuple(map(float, goal)), rho, "0.35", "goal")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Dubins words, turning radius ρ = {rho:g} m")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)
    return fig
