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
from usblkit.analysis import FimMap
from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, SINGLE_COLUMN, new_figure, styled

__all__ = [
    "default_formation_panels",
    "fim_levels",
    "plot_fim_map",
    "plot_fim_maps",
    "plot_formations",
]


def fim_levels(values: ArrayLike | Sequence[ArrayLike], *, step: float = 0.5) -> np.ndarray:
    """Contour levels for lg det J_m maps: every ``step`` over the whole finite range.

    One rule for Fig. 5 of the report and ``usblkit fim-map``, so the same map gets the same
    colours: from ``floor(min/step)·step`` to ``ceil(max/step)·step``; no percentile clipping,
    so the high-information region next to the USV is not one flat block.

    Parameters
    ----------
    values : array_like or sequence of array_like
        lg det J_m values [lg m⁻⁴] (NaN and ±inf ignored); several maps share one scale.
    step : float
        Level spacing [lg m⁻⁴].
    """
    if not step > 0.0:
        raise ValueError(f"step must be > 0; got {step!r}")
    arrays = [
        np.asarray(v, dtype=float).ravel()
        for v in (values if isinstance(values, list | tuple) else [values])
    ]
    flat = np.concatenate(arrays) if arrays else np.empty(0)
    finite = flat[np.isfinite(flat)]
    if finite.size == 0:
        raise ValueError("lg_det must contain finite values; got none")
    lo = math.floor(float(finite.min()) / step) * step
    hi = math.ceil(float(finite.max()) / step) * step
    if hi <= lo:
        hi = lo + step
    return np.arange(lo, hi + 0.5 * step, step)


@styled
def plot_fim_map(
    p: ArrayLike,
    z: ArrayLike,
    lg_det: ArrayLike,
    *,
    title: str,
    ax: Axes | None = None,
    levels: int | Sequence[float] | np.ndarray | None = None,
    colorbar: bool = True,
) -> Axes:
    """Contour map of lg det J_m over horizontal distance p and depth z (Fig. 5 of [1]).

    Filled colour map, contour lines (integer levels labelled, away from the crowded corner
    next to the USV) and a colour bar; the depth axis is inverted so the USV sits at the
    top-left origin, as in the paper.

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
    levels : int or sequence of float, optional
        Contour levels (count or values); default :func:`fim_levels` of the data.
    colorbar : bool
        Draw a colour bar.

    Returns
    -------
    matplotlib.axes.Axes
    """
    # over 80 lines with its docstring (a figure); the body is ~40
    p_arr = np.asarray(p, dtype=float)
    z_arr = np.asarray(z, dtype=float)
    val = np.asarray(lg_det, dtype=float)
    if val.shape != (p_arr.size, z_arr.size):
        raise ValueError(
            f"lg_det must have shape (len(p), len(z)) = ({p_arr.size}, {z_arr.size}); "
            f"got {val.shape}"
        )
    if ax is None:
        ax = new_figure(width=SINGLE_COLUMN, height=2.9).subplots()
    P, Z = np.meshgrid(p_arr, z_arr, indexing="ij")
    if not np.isfinite(val).any():
        raise ValueError("lg_det must contain finite values; got none")
    if levels is None:
        lv = fim_levels(val)
    elif isinstance(levels, int):
        lv = np.asarray(MaxNLocator(levels).tick_values(*_finite_range(val)), dtype=float)
    else:
        lv = np.asarray(levels, dtype=float)
    filled = ax.contourf(P, Z, val, levels=lv, cmap="viridis", extend="both")
    lines = ax.contour(P, Z, val, levels=lv, colors="k", linewidths=0.4, linestyles="solid")
    _label_contours(ax, lines, p_arr, z_arr, val)
    _mark_usv(ax, float(p_arr.min()), float(z_arr.min()))
    if colorbar:
        cb = ax.figure.colorbar(filled, ax=ax)
        cb.set_label(_CBAR_LABEL)
    ax.set_xlim(float(p_arr.min()), float(p_arr.max()))
    ax.set_ylim(float(z_arr.max()), float(z_arr.min()))  # depth down, USV top-left
    ax.xaxis.set_ticks_position("top")
    ax.xaxis.set_label_position("top")
    ax.set_xlabel("horizontal distance $p$ [m]")
    ax.set_ylabel("depth $z$ [m]")
    ax.set_title(title, pad=6)
    return ax


def _mark_usv(ax: Axes, p0: float, z0: float) -> None:
    """The USV's triangle and label at the map's top-left corner."""
    red = OKABE_ITO["vermillion"]
    ax.plot([p0], [z0], marker="v", ms=6, color=red, clip_on=False, zorder=6)
    ax.annotate("USV", (p0, z0), xytext=(5, -4), textcoords="offset points", color=red,
                fontsize=7, ha="left", va="top", annotation_clip=False,
                bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 0.6})  # fmt: skip


_CBAR_LABEL = r"$\lg(\det J_m\;/\;\mathrm{m}^{-4})$"


def _finite_range(val: np.ndarray) -> tuple[float, float]:
    finite = val[np.isfinite(val)]
    return float(finite.min()), float(finite.max())


def _label_contours(ax: Axes, lines: object, p: np.ndarray, z: np.ndarray, val: np.ndarray) -> None:
    """Label the integer levels whose line passes outside the corner next to the USV.

    Levels above the map's value at 12 % of both extents crowd into the corner; they are
    drawn but not labelled.
    """
    i = int(np.searchsorted(p, p.min() + 0.12 * np.ptp(p)))
    j = int(np.searchsorted(z, z.min() + 0.12 * np.ptp(z)))
    corner = float(val[min(i, p.size - 1), min(j, z.size - 1)])
    levels = [lv for lv in lines.levels if abs(lv - round(lv)) < 1e-9 and lv <= corner]  # type: ignore[attr-defined]
    if levels:
        ax.clabel(lines, levels=levels, fmt="%.0f", fontsize=7, inline=True)  # type: ignore[arg-type]


@styled
def plot_fim_maps(
    titles: Sequence[str],
    maps: Sequence[FimMap],
    *,
    pairs: Sequence[tuple[int, int]] = ((0, 1), (2, 3)),
    levels: Sequence[float] | np.ndarray | None = None,
    title: str = "",
) -> Figure:
    """Fig. 5 of [1]: per row, two formations' maps and their difference.

    Row ``r`` shows ``maps[i]``, ``maps[j]`` for ``(i, j) = pairs[r]`` on one colour scale
    (``levels``, default :func:`fim_levels` of all maps) and the difference lg det J(j) -
    lg det J(i) on a second scale (cividis, shared by the rows), where the two formations
    differ; a difference that is zero everywhere (below 1e-12) is drawn as such and labelled.
    """
    if len(titles) != len(maps):
        raise ValueError("titles and maps must have the same length")
    lv = fim_levels([m.lg_det for m in maps]) if levels is None else levels
    diffs = [maps[j].lg_det - maps[i].lg_det for i, j in pairs]
    span = max(float(np.nanmax(np.abs(d))) for d in diffs)
    d_lv = MaxNLocator(8, symmetric=False).tick_values(
        min(0.0, *(float(np.nanmin(d)) for d in diffs)),
        max(0.0, *(float(np.nanmax(d)) for d in diffs)) if span > 1e-12 else 1e-3,
    )
    fig = new_figure(width=DOUBLE_COLUMN, height=2.35 * len(pairs) + 0.8)
    axes = np.atleast_2d(fig.subplots(len(pairs), 3, squeeze=False))
    d_fill = None
    for r, ((i, j), d) in enumerate(zip(pairs, diffs, strict=True)):
        for c, k in enumerate((i, j)):
            mp = maps[k]
            plot_fim_map(
                mp.horizontal_distance, mp.depth, mp.lg_det, ax=axes[r, c],
                title=f"{titles[k]} ($F$ = {mp.spread:.3g})", levels=lv, colorbar=False,
            )  # fmt: skip
        ax = axes[r, 2]
        mp = maps[j]
        P, Z = np.meshgrid(mp.horizontal_distance, mp.depth, indexing="ij")
        peak = float(np.nanmax(np.abs(d)))
        if peak > 1e-12:
            d_fill = ax.contourf(P, Z, d, levels=d_lv, cmap="cividis", extend="both")
            ax.contour(P, Z, d, levels=d_lv, colors="k", linewidths=0.4, linestyles="solid")
        else:
            flat = ax.contourf(P, Z, np.zeros_like(P), levels=d_lv, cmap="cividis")
            d_fill = d_fill or flat
        note = f"identical: max |Δ| = {peak:.2g}" if peak <= 1e-12 else f"max |Δ| = {peak:.3g}"
        ax.text(0.97, 0.05, note, transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1.0})  # fmt: skip
        _mark_usv(ax, float(mp.horizontal_distance.min()), float(mp.depth.min()))
        ax.set_xlim(float(P.min()), float(P.max()))
        ax.set_ylim(float(Z.max()), float(Z.min()))
        ax.xaxis.set_ticks_position("top")
        ax.xaxis.set_label_position("top")
        ax.set_xlabel("horizontal distance $p$ [m]")
        ax.set_title(f"{titles[j][:3]} − {titles[i][:3]}", pad=6)
    for ax in axes[:, 1:].flat:
        ax.set_ylabel("")
        ax.tick_params(labelleft=False)
    for ax in axes[1:, :].flat:
        ax.set_xlabel("")
    mappable = axes[0, 0].collections[0]
    fig.colorbar(mappable, ax=axes[:, :2].ravel().tolist(), label=_CBAR_LABEL, shrink=0.8,
                 pad=0.02, aspect=40, location="bottom")  # fmt: skip
    if d_fill is not None:
        cb = fig.colorbar(
            d_fill,
            ax=axes[:, 2].tolist(),
            shrink=0.9,
            pad=0.02,
            aspect=20,
            label=r"$\Delta\lg\det J_m$ (second − first)",
            location="bottom",
        )
        cb.locator = MaxNLocator(3)
        cb.update_ticks()
    if title:
        fig.suptitle(title)
    return fig


def default_formation_panels() -> list[tuple[str, np.ndarray]]:
    """The four panels of Fig. 3 of [1]: m = 2, m = 3 (both optima), m = 4 (45° spacing; 90°
    reaches the same F = 4, which the m = 4 panel's note says)."""
    return [
        ("(a) m = 2", formation.optimal_azimuths(2)),
        ("(b) m = 3, first optimum", formation.azimuths_m3(math.radians(60.0))),
        ("(c) m = 3, second optimum", formation.azimuths_m3(math.radians(120.0))),
        ("(d) m = 4", formation.optimal_azimuths(4)),
    ]


def _draw_formation(ax: Axes, azimuths: np.ndarray, title: str, note: str = "") -> None:
    phi = np.asarray(azimuths, dtype=float)
    ax.add_patch(Circle((0.0, 0.0), 1.0, fill=False, ls=":", color="0.6"))
    ax.plot([0.0], [0.0], marker="s", ms=6, color=OKABE_ITO["vermillion"], zorder=5)
    # the USV label goes into the widest gap between the bearings (never on a ray or an arc)
    srt = np.sort(np.mod(phi, 2 * math.pi))
    gaps = np.diff(np.append(srt, srt[0] + 2 * math.pi))
    mid = float(srt[int(np.argmax(gaps))] + 0.5 * gaps.max())
    ax.text(
        0.24 * math.cos(mid),
        0.24 * math.sin(mid),
        "USV",
        color=OKABE_ITO["vermillion"],
        ha="center",
        va="center",
        fontsize=7,
        zorder=6,
    )
    for k, a in enumerate(phi):
        x, y = math.cos(a), math.sin(a)
        ax.plot([0.0, x], [0.0, y], color="0.4", lw=0.8, ls="-")
        ax.plot([x], [y], "o", ms=6, color=OKABE_ITO["blue"], zorder=5)
        # the label beyond the marker, on the side away from the centre
        ha = "left" if x > 0.3 else "right" if x < -0.3 else "center"
        va = "bottom" if y > 0.3 else "top" if y < -0.3 else "center"
        ax.text(1.13 * x, 1.13 * y, f"AUV{k + 1}", ha=ha, va=va, fontsize=7)
    _draw_gaps(ax, phi)
    F = float(formation.spread(phi))
    m = phi.size
    ax.set_title(f"{title}\n$F$ = {F:.3g} (max $m^2/4$ = {m * m / 4:.3g})", fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    ax.set_xticks([])
    ax.set_yticks([])
    if note:
        ax.text(0.0, -1.52, note, ha="center", va="bottom", fontsize=7, color="0.2")


def _draw_gaps(ax: Axes, phi: np.ndarray) -> None:
    """Arcs and labels of the angles between neighbouring bearings (closing gap if < 180°)."""
    srt = np.sort(np.mod(phi, 2 * math.pi))
    gaps = [(srt[i], srt[i + 1]) for i in range(len(srt) - 1)]
    if len(srt) > 1:
        closing = (srt[-1], srt[0] + 2 * math.pi)
        if closing[1] - closing[0] < math.pi - 1e-9:
            gaps.append(closing)
    for i, (a0, a1) in enumerate(gaps):
        if a1 - a0 <= 1e-9:
            continue
        r = 0.55 + 0.07 * (i % 2)
        ax.add_patch(
            Arc(
                (0.0, 0.0),
                2 * r,
                2 * r,
                theta1=math.degrees(a0),
                theta2=math.degrees(a1),
                color=OKABE_ITO["green"],
                lw=1.0,
            )
        )
        mid = 0.5 * (a0 + a1)
        ax.text(
            (r + 0.16) * math.cos(mid),
            (r + 0.16) * math.sin(mid),
            f"{math.degrees(a1 - a0):.0f}°",
            ha="center",
            va="center",
            fontsize=7,
            color=OKABE_ITO["green"],
        )


@styled
def plot_formations(
    panels: Sequence[tuple[str, ArrayLike]] | None = None,
    *,
    title: str = "",
    horizontal_distance: float | None = None,
    depth: float | None = None,
    notes: Sequence[str] | None = None,
) -> Figure:
    """Horizontal projections of optimal formations (Fig. 3 of [1]).

    The USV at the centre, AUVs on a circle of radius p at their bearings (drawn as a unit
    circle: only the angles matter when every AUV has the same p and z), the angles between
    neighbouring bearings annotated, and each panel's spread F = sum sin² alpha_ij.

    Parameters
    ----------
    panels : sequence of (title, azimuths [rad]), optional
        Default: :func:`default_formation_panels` (m = 2, both m = 3 optima, m = 4).
    title : str
        Figure title.
    horizontal_distance, depth : float, optional
        The common p and z [m], stated under the title.
    notes : sequence of str, optional
        One line under each panel; by default a panel with m = 4 says that 45° and 90°
        spacing both reach F = 4.

    Returns
    -------
    matplotlib.figure.Figure
    """
    items = list(default_formation_panels() if panels is None else panels)
    if not items:
        raise ValueError("panels must contain at least one (title, azimuths) pair; got none")
    if notes is None:
        notes = [
            "45° or 90° spacing:\nboth $F$ = 4 (not unique)" if np.size(phi) == 4 else ""
            for _, phi in items
        ]
    fig = new_figure(width=DOUBLE_COLUMN, height=2.45 if len(items) > 2 else 3.2)
    axes = np.atleast_1d(fig.subplots(1, len(items)))
    for ax, (name, phi), note in zip(axes, items, notes, strict=True):
        _draw_formation(ax, np.asarray(phi, dtype=float), name, note)
    sub = []
    if horizontal_distance is not None:
        sub.append(f"every AUV at horizontal distance $p$ = {horizontal_distance:g} m")
    if depth is not None:
        sub.append(f"depth $z$ = {depth:g} m")
    if title:
        fig.suptitle(title)
    if sub:
        fig.supxlabel(", ".join(sub) + " (circle radius = $p$, not to scale)", fontsize=7)
    return fig
