"""Fig. 7 of [1]: point error and Fisher information against horizontal distance.

The paper plots, for the optimal formations of m AUVs at depth z = 800 m, the point error
epsilon_p and lg det J_m against the horizontal distance p between the AUVs and the USV, with
Monte Carlo points (500 samples). Here panel (a) shows epsilon_p: the bound sqrt(trace J^-1)
as curves and the Monte Carlo epsilon_p with error bars of +-2 standard errors; panel (b)
shows lg det J: the bound's as curves and the empirical -lg det(sample covariance) as points.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from usblkit.figures._common import DOUBLE_COLUMN, MARKERS, OKABE_ITO, new_figure, styled
from usblkit.montecarlo import TrialResult, bound_covariance

__all__ = ["plot_fig7"]

# one colour, marker and line style per m (Okabe-Ito; never colour alone)
_COLORS = tuple(OKABE_ITO[c] for c in ("blue", "vermillion", "green", "orange", "purple", "sky"))
_STYLES = ("-", "--", "-.", ":", "-", "--")

_LABELS = {
    "shared-offset": "shared-offset ML vs $J_m^{-1}$",
    "known-depth": "known-depth ML vs $J_k^{-1}$",
    "range": "phases + range vs its CRLB",
}


def _curve(result: TrialResult, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bound eps_p [m] and lg det of the bound information on a dense p grid."""
    q = result.auv_xyz[-1, :, :2] - result.usv_xy[-1]
    az = np.arctan2(q[:, 1], q[:, 0])
    if np.allclose(q, 0.0):  # the last point is directly below: fall back to the first
        q = result.auv_xyz[0, :, :2] - result.usv_xy[0]
        az = np.arctan2(q[:, 1], q[:, 0])
    z = result.depth.mean()
    xyz = np.empty((p.size, az.size, 3))
    xyz[..., 0] = p[:, None] * np.cos(az)
    xyz[..., 1] = p[:, None] * np.sin(az)
    xyz[..., 2] = z
    C = bound_covariance(
        xyz,
        estimator=result.estimator,
        array=result.array,
        phase_noise=result.phase_noise,
        timing_noise=result.timing_noise,
    )
    eps = np.sqrt((C[..., 0, 0] + C[..., 1, 1]).mean(axis=-1))
    det = C[..., 0, 0] * C[..., 1, 1] - C[..., 0, 1] ** 2
    return eps, -np.log10(det).mean(axis=-1)


@styled
def plot_fig7(
    results: Mapping[int, TrialResult],
    *,
    distance_max: float | None = None,
    title: str | None = None,
) -> Figure:
    """Fig. 7 of [1]: epsilon_p and lg det J against p for formations of m AUVs.

    Parameters
    ----------
    results : mapping m -> TrialResult
        Monte Carlo runs over horizontal distance (e.g. :func:`usblkit.reproduce.fig7_trials`),
        one per formation size, all with the same estimator.
    distance_max : float, optional
        Right end of the p axis [m]; default the largest p of the runs.
    title : str, optional
        Figure title; default names the estimator, depth, sigma and n.

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: (a) epsilon_p [m] (log scale), (b) lg det J [lg(1/m^4)].
    """
    # over 80 lines (a figure): two panels drawn in step, then one shared legend
    if not results:
        raise ValueError("results must hold at least one TrialResult; got an empty mapping")
    first = next(iter(results.values()))
    pmax = distance_max or max(float(r.horizontal_distance.max()) for r in results.values())
    p = np.linspace(0.0, pmax, 301)
    fig = new_figure(width=DOUBLE_COLUMN, height=3.3)
    ax_e, ax_d = fig.subplots(1, 2)
    for i, (_m, res) in enumerate(sorted(results.items())):
        color, ls, mk = _COLORS[i % 6], _STYLES[i % 6], MARKERS[i % len(MARKERS)]
        eps, lgdet = _curve(res, p)
        x = res.horizontal_distance
        ax_e.plot(p, eps, color=color, lw=1.1, ls=ls)
        ax_e.errorbar(x, res.point_error, yerr=2 * res.point_error_std_error, fmt=mk, ms=3.5,
                      mfc="white", mew=0.9, color=color, capsize=1.8, elinewidth=0.8)  # fmt: skip
        ax_d.plot(p, lgdet, color=color, lw=1.1, ls=ls)
        ax_d.errorbar(
            x,
            res.log10_det_information.mean(axis=-1),
            yerr=2 * res.log10_det_information_std_error.mean(axis=-1),
            fmt=mk, ms=3.5, mfc="white", mew=0.9, color=color, capsize=1.8, elinewidth=0.8,
        )  # fmt: skip
    ax_e.set_yscale("log")
    ax_e.set_xlabel("horizontal distance $p$ [m]")
    ax_e.set_ylabel(r"point error $\varepsilon_p$ [m]")
    ax_e.set_title(r"(a) point error $\varepsilon_p$", loc="left")
    ax_d.set_xlabel("horizontal distance $p$ [m]")
    ax_d.set_ylabel(r"$\lg(\det J\;/\;\mathrm{m}^{-4})$")
    ax_d.set_title(r"(b) Fisher information $\lg\det J_m$", loc="left")
    handles = [
        Line2D([], [], color=_COLORS[i % 6], ls=_STYLES[i % 6], marker=MARKERS[i % len(MARKERS)],
               mfc="white", ms=3.5, lw=1.1, label=f"$m$ = {m}")
        for i, m in enumerate(sorted(results))
    ]  # fmt: skip
    for ax in (ax_e, ax_d):
        ax.set_xlim(-0.02 * pmax, 1.02 * pmax)
        ax.grid(True, which="major")
    ax_e.legend(handles=handles, ncols=2, loc="upper left",
                title="line: bound; markers: Monte Carlo ±2 SE")  # fmt: skip
    ax_d.text(
        0.98,
        0.97,
        "markers: $-\\lg\\det$ of the sample covariance",
        transform=ax_d.transAxes,
        ha="right",
        va="top",
        fontsize=7,
        color="0.3",
    )
    if title is None:
        title = (
            f"Fig. 7: {_LABELS.get(first.estimator, first.estimator)}; z = "
            f"{first.depth.mean():g} m, $\\sigma$ = {first.phase_noise:g} rad, "
            f"n = {first.n_samples} per point (error bars $\\pm$2 SE)"
        )
        if {2, 3} <= set(results):
            title += (
                "\nthe paper's Fig. 7(a) is the $m$ = 2 pair of curves, its 7(b) the $m$ = 3 pair"
            )
    fig.suptitle(title)
    return fig
