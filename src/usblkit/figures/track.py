"""The post-processed USBL tracks of ``usblkit track``: raw fixes, filtered, smoothed, 2σ."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from usblkit._types import FloatArray
from usblkit.figures._common import DOUBLE_COLUMN, OKABE_ITO, new_figure, styled
from usblkit.formats.features import ellipse_ring
from usblkit.tracking import Track

__all__ = ["plot_tracks"]

_COLORS = [OKABE_ITO[c] for c in ("blue", "orange", "purple", "green", "sky", "vermillion")]


@styled
def plot_tracks(
    tracks: Sequence[Track],
    *,
    usv_east_north: FloatArray | None = None,
    truth: Sequence[FloatArray | None] | None = None,
    title: str = "",
    max_ellipses: int = 25,
) -> Figure:
    """Map of every target (left) and, per target, the position error or the σ over time.

    Left: raw fixes (dots), the filter (thin) and the smoother (thick), the smoother's 2σ
    ellipses at up to ``max_ellipses`` fixes per target, the USV's GNSS track in grey. Right,
    one row per target: the 2σ radius of the filter and of the smoother over time [m]
    (σ = sqrt of the covariance's largest eigenvalue), and with ``truth`` (per target, (N, 2)
    true positions at the fix times) the position error of fixes, filter and smoother.
    """
    n = len(tracks)
    fig = new_figure(width=DOUBLE_COLUMN, height=max(3.0, 1.5 * n + 0.6))
    gs = fig.add_gridspec(max(n, 1), 2, width_ratios=[1.2, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    if usv_east_north is not None and len(usv_east_north):
        ax.plot(*np.asarray(usv_east_north).T, color="0.6", lw=0.7, label="USV (GNSS)")
    for k, tr in enumerate(tracks):
        c = _COLORS[k % len(_COLORS)]
        ax.plot(*tr.fixes.T, ls="none", marker=".", ms=2.5, color=c, alpha=0.5)
        ax.plot(*tr.filtered[:, :2].T, color=c, lw=0.6, alpha=0.8)
        ax.plot(*tr.smoothed[:, :2].T, color=c, lw=1.6, label=f"target {tr.target}")
        idx = np.unique(np.linspace(0, len(tr.time) - 1, max_ellipses).astype(int))
        rings = ellipse_ring(tr.smoothed[idx, :2], tr.smoothed_covariance[idx, :2, :2])
        for ring in rings:
            ax.add_patch(Polygon(ring, closed=True, fill=False, ec=c, lw=0.5, alpha=0.7))
        axr = fig.add_subplot(gs[k, 1])
        t_min = (tr.time - tr.time[0]) / 60.0
        for cov, label, lw in (
            (tr.filtered_covariance, "filter 2σ", 0.8),
            (tr.smoothed_covariance, "smoother 2σ", 1.4),
        ):
            s = 2.0 * np.sqrt(np.linalg.eigvalsh(cov[:, :2, :2])[:, -1])
            axr.plot(t_min, s, lw=lw, ls=":" if lw < 1 else "-", label=label, color=c,
                     alpha=0.6 if lw < 1 else 1.0)  # fmt: skip
        if truth is not None and truth[k] is not None:
            tk = np.asarray(truth[k])
            for est, label, style in (
                (tr.fixes, "fix error", dict(ls="none", marker=".", ms=2, color="0.5")),
                (tr.filtered[:, :2], "filter error", dict(lw=0.6, color="k")),
                (
                    tr.smoothed[:, :2],
                    "smoother error",
                    dict(lw=1.2, ls="--", color=OKABE_ITO["vermillion"]),
                ),
            ):
                axr.plot(t_min, np.hypot(*(est - tk).T), label=label, **style)  # type: ignore[arg-type]
        axr.set_ylabel(f"{tr.target} [m]")
        axr.set_ylim(bottom=0.0)
        axr.grid(True, lw=0.3)
        if k == 0:
            axr.legend(ncols=2, loc="upper right")
        if k == n - 1:
            axr.set_xlabel("time since the target's first fix [min]")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best")
    ax.set_title(title or "USBL tracks: fixes (dots), filter (thin), smoother (thick), 2σ")
    return fig
