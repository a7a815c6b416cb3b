"""Fisher-information figures: the (p, z) maps of lg det J_m (Fig. 5 of [1]) and the optimal
formations (Fig. 3 of [1]).

The numbers come from :mod:`usblkit.fisher` and :mod:`usblkit.formation`; these functions only
draw them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Arc, Circle
from matplotlib.ticker import MaxNLocator

from usblkit import formation
from usblkit._types import ArrayLike
from usblkit.figures._common import new_figure

__all__ = ["default_formation_panels", "plot_fim_map", "plot_formations"]


def plot_fim_map(
    p: ArrayLike,
    z: ArrayLike,
    lg_det: ArrayLike,
    *,
    title: str,
    ax: Axes | None = None,
    levels: int | Sequence[float] | np.ndarray = 12,
    colorbar: bool = True,
) -> Axes:
    """Contour map of lg det J_m over horizontal distance p and depth z (Fig. 5 of [1]).

    Filled colour map, labelled contour lines and a colour bar; the depth axis is inverted so
    the USV sits at the top-left origin, as in the paper.

    Parameters
    ----------
    p : array_like, shape (n_p,)
        Horizontal USV-AUV distances [m] (x axis).
    z : array_like, shape (n_z,)
        AUV depths [m] (y axis, increasing downwards).
    lg_det : array_like, shape (n_p, n_z)
        lg det J_m [lg(1/m⁴)] at each (p, z) (e.g. ``log10_det(fisher_information_ring(...))``
        with ``p[:, None]`` and ``z[None, :]``).
    title : str
        Panel title.
    ax : matplotlib.axes.Axes, optional
        Axes to draw in; a new figure is made if omitted (reach it with ``ax.figure``).
    levels : int or sequence of float
        Contour levels (count or values).
    colorbar : bool
        Draw a colour bar.

    Returns
    -------
    matplotlib.axes.Axes
    """
    p_arr = np.asarray(p, dtype=float)
    z_arr = np.asarray(z, dtype=float)
    val = np.asarray(lg_det, dtype=float)
    if val.shape != (p_arr.size, z_arr.size):
        raise ValueError(
            f"lg_det must have shape (len(p), len(z)) = ({p_arr.size}, {z_arr.size}); "
            f"got {val.shape}"
        )
    if ax is None:
        ax = new_figure(width=6.0, height=4.6).subplots()
    P, Z = np.meshgrid(p_arr, z_arr, indexing="ij")
    finite = val[np.isfinite(val)]
    if finite.size == 0:
        raise ValueError("lg_det must contain finite values; got none")
    if isinstance(levels, int):
        # the map spans many decades near the USV: spread the levels over the 2-98 % range
        lo, hi = np.percentile(finite, [2.0, 98.0])
        lv = np.asarray(MaxNLocator(levels).tick_values(float(lo), float(hi)), dtype=float)
    else:
        lv = np.asarray(levels, dtype=float)
    filled = ax.contourf(P, Z, val, levels=lv, cmap="viridis", extend="both")
    lines = ax.contour(P, Z, val, levels=lv, colors="k", linewidths=0.6, linestyles="solid")
    ax.clabel(lines, fmt="%.1f", fontsize=7, inline=True)
    ax.plot([p_arr.min()], [z_arr.min()], marker="v", ms=10, color="C3", clip_on=False, zorder=6)
    ax.annotate(
        "USV",
        (float(p_arr.min()), float(z_arr.min())),
        xytext=(-22, 8),
        textcoords="offset points",
        color="C3",
        fontsize=8,
        annotation_clip=False,
    )
    if colorbar:
        cb = ax.figure.colorbar(filled, ax=ax)
        cb.set_label(r"$\lg\det J_m$")
    ax.set_xlim(float(p_arr.min()), float(p_arr.max()))
    ax.set_ylim(float(z_arr.max()), float(z_arr.min()))  # depth down, USV top-left
    ax.xaxis.set_ticks_position("top")
    ax.xaxis.set_label_position("top")
    ax.set_xlabel("horizontal distance $p$ [m]")
    ax.set_ylabel("depth $z$ [m]")
    ax.set_title(title, fontsize=10, pad=8)
    return ax


def default_formation_panels() -> list[tuple[str, np.ndarray]]:
    """The four panels of Fig. 3 of [1]: m = 2, m = 3 (both optima), m = 4."""
    return [
        ("(a) m = 2", formation.optimal_azimuths(2)),
        ("(b) m = 3, first optimum (α = 60°)", formation.azimuths_m3(math.radians(60.0))),
        ("(c) m = 3, second optimum (α = 120°)", formation.azimuths_m3(math.radians(120.0))),
        ("(d) m = 4, α = 90° (F ≡ 4 for any α13)", formation.azimuths_m4(math.pi)),
    ]


def _draw_formation(ax: Axes, azimuths: np.ndarray, title: str) -> None:
    phi = np.asarray(azimuths, dtype=float)
    ax.add_patch(Circle((0.0, 0.0), 1.0, fill=False, ls=":", color="0.6"))
    ax.plot([0.0], [0.0], marker="s", ms=9, color="C3", zorder=5)
    ax.annotate("USV", (0.0, 0.0), xytext=(6, -14), textcoords="offset points", color="C3")
    for k, a in enumerate(phi):
        x, y = math.cos(a), math.sin(a)
        ax.plot([0.0, x], [0.0, y], color="0.4", lw=0.9)
        ax.plot([x], [y], "o", ms=9, color="C0", zorder=5)
        ax.annotate(
            f"AUV{k + 1}", (x, y), xytext=(1.18 * x, 1.18 * y), ha="center", va="center", fontsize=8
        )
    # angles between neighbouring bearings, as arcs (the cyclic closing gap only if < 180°)
    srt = np.sort(np.mod(phi, 2 * math.pi))
    gaps = [(srt[i], srt[i + 1]) for i in range(len(srt) - 1)]
    if len(srt) > 1:
        closing = (srt[-1], srt[0] + 2 * math.pi)
        if closing[1] - closing[0] < math.pi - 1e-9:
            gaps.append(closing)
    for i, (a0, a1) in enumerate(gaps):
        if a1 - a0 <= 1e-9:
            continue
        r = 0.32 + 0.06 * (i % 2)
        ax.add_patch(
            Arc(
                (0.0, 0.0),
                2 * r,
                2 * r,
                theta1=math.degrees(a0),
                theta2=math.degrees(a1),
                color="C2",
                lw=1.2,
            )
        )
        mid = 0.5 * (a0 + a1)
        ax.annotate(
            f"{math.degrees(a1 - a0):.0f}°",
            (0, 0),
            xytext=((r + 0.15) * math.cos(mid), (r + 0.15) * math.sin(mid)),
            textcoords="data",
            ha="center",
            va="center",
            fontsize=8,
            color="C2",
        )
    F = float(formation.spread(phi))
    m = phi.size
    ax.set_title(f"{title}\nF = {F:.3g} (max m²/4 = {m * m / 4:.3g})", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-1.45, 1.45)
    ax.set_ylim(-1.45, 1.45)
    ax.set_xticks([])
    ax.set_yticks([])


def plot_formations(
    panels: Sequence[tuple[str, ArrayLike]] | None = None, *, title: str = ""
) -> Figure:
    """Horizontal projections of optimal formations (Fig. 3 of [1]).

    The USV at the centre, AUVs on a unit circle at their bearings, the angles between
    neighbouring bearings annotated, and each panel's spread F = sum sin² alpha_ij.

    Parameters
    ----------
    panels : sequence of (title, azimuths [rad]), optional
        Default: :func:`default_formation_panels` (m = 2, both m = 3 optima, m = 4).
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    items = list(default_formation_panels() if panels is None else panels)
    if not items:
        raise ValueError("panels must contain at least one (title, azimuths) pair; got none")
    fig = new_figure(width=3.0 * len(items), height=3.6)
    axes = np.atleast_1d(fig.subplots(1, len(items)))
    for ax, (name, phi) in zip(axes, items, strict=True):
        _draw_formation(ax, np.asarray(phi, dtype=float), name)
    if title:
        fig.suptitle(title)
    return fig
