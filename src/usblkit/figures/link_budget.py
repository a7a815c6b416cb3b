"""Link-budget figure: echo margin vs range (Eq. 1) and the ambient-noise spectrum (Eqs. 4-8)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from usblkit import acoustics
from usblkit.figures._common import DOUBLE_COLUMN, MARKERS, OKABE_ITO, new_figure, styled

__all__ = ["REALISTIC_OVERLAYS", "plot_link_budget"]

#: EM curves drawn next to the scenario's: a realistic 190 dB source, B = 1 Hz and 1 kHz
REALISTIC_OVERLAYS: tuple[dict[str, float], ...] = (
    {"source_level": 190.0, "bandwidth": 1.0},
    {"source_level": 190.0, "bandwidth": 1e3},
)


@styled
def plot_link_budget(
    link: acoustics.LinkBudget,
    *,
    title: str = "",
    overlays: Sequence[Mapping[str, float]] | None = None,
    region: float | None = None,
) -> Figure:
    """Two panels: EM(l) with r_c marked, and the four noise components and their sum.

    Parameters
    ----------
    link : usblkit.acoustics.LinkBudget
        The sonar equation's inputs (SI units), e.g. ``Scenario.link_budget()``.
    title : str
        Figure title.
    overlays : sequence of mapping, optional
        More EM curves: each mapping overrides fields of ``link`` (e.g.
        ``{"source_level": 190.0, "bandwidth": 1e3}``); each gets its own r_c marker. Default
        :data:`REALISTIC_OVERLAYS` (a realistic 190 dB source at B = 1 Hz and 1 kHz), less any
        that equals ``link``; pass ``()`` for none.
    region : float, optional
        Size of the operating region [m], shaded on the EM panel.
    """
    if overlays is None:
        overlays = [
            o for o in REALISTIC_OVERLAYS if any(getattr(link, k) != v for k, v in o.items())
        ]
    fig = new_figure(width=DOUBLE_COLUMN, height=3.0)
    ax_em, ax_nl = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
    _plot_echo_margins(ax_em, link, overlays, region)
    _plot_noise(ax_nl, link)
    if title:
        fig.suptitle(title)
    return fig


def _curve_label(link: acoustics.LinkBudget) -> str:
    b = link.bandwidth
    band = f"{b / 1e3:g} kHz" if b >= 1e3 else f"{b:g} Hz"
    return f"SL = {link.source_level:g} dB, B = {band}"


def _plot_echo_margins(
    ax: Axes,
    link: acoustics.LinkBudget,
    overlays: Sequence[Mapping[str, float]],
    region: float | None,
) -> None:
    curves = [link, *(replace(link, **o) for o in overlays)]
    ranges = [c.detection_range() for c in curves]
    distance = np.geomspace(10.0, max(3.0 * max(ranges), 100.0), 600)
    if region is not None:
        ax.axvspan(
            distance[0],
            region,
            color="0.85",
            alpha=0.6,
            lw=0,
            label=f"region ≤ {region / 1e3:g} km",
        )
    tops = []
    colours = list(OKABE_ITO.values())
    styles = ("-", "--", "-.", ":")
    for i, (kw, rc) in enumerate(zip(curves, ranges, strict=True)):
        em = kw.echo_margin(distance)
        tops.append(float(em.max()))
        color = colours[i % 7]
        ax.semilogx(
            distance,
            em,
            color=color,
            lw=1.6 if i == 0 else 1.2,
            ls=styles[i % len(styles)],
            label=_curve_label(kw),
        )
        ax.plot([rc], [0.0], MARKERS[i % len(MARKERS)], color=color, ms=4.5, zorder=5)
        dist = f"{rc / 1000:.3g} km" if rc >= 1000 else f"{rc:.3g} m"
        text = f"$r_c$ = {dist} ({_curve_label(kw).split(', ')[1]})"  # r_c with its bandwidth
        # labels right of their marker, but left of it near the right edge
        right = np.log(rc / distance[0]) > 0.7 * np.log(distance[-1] / distance[0])
        ax.annotate(
            text,
            xy=(rc, 0.0),
            xytext=(-4 if right else 4, 6 + 10 * i),
            textcoords="offset points",
            ha="right" if right else "left",
            color=color,
            fontsize=7,
        )
    ax.axhline(0.0, color="0.3", lw=0.8)
    top = max(tops)
    ax.set_ylim(-0.25 * top, 1.08 * top)
    ax.set_xlim(distance[0], distance[-1])
    ax.set_xlabel("one-way range $l$ [m]")
    ax.set_ylabel("echo margin EM [dB]")
    ax.set_title(
        f"(a) Eq. (1), f = {link.frequency / 1e3:g} kHz, k = {link.spreading:g}; EM < 0: no fix",
        loc="left",
    )
    ax.grid(True, which="major")
    ax.legend(loc="upper right")


def _plot_noise(ax_nl: Axes, link: acoustics.LinkBudget) -> None:
    f = np.geomspace(100.0, 100e3, 400)
    comps = acoustics.noise_components(f, wind_speed=link.wind_speed, shipping=link.shipping)
    labels: dict[str, str] = {
        "turbulence": "turbulence $N_t$",
        "shipping": "shipping $N_s$",
        "waves": "wind waves $N_w$",
        "thermal": "thermal $N_{th}$",
    }
    colours = [OKABE_ITO[c] for c in ("vermillion", "green", "orange", "purple")]
    for i, (key, label) in enumerate(labels.items()):
        ax_nl.semilogx(
            f / 1e3, comps[key], lw=1.0, ls=("--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))[i],
            color=colours[i], label=label,
        )  # fmt: skip
    total = acoustics.noise_spectrum_level(f, wind_speed=link.wind_speed, shipping=link.shipping)
    ax_nl.semilogx(f / 1e3, total, color="k", lw=1.6, label="total NL, Eq. (8)")
    nl0 = link.noise_level()
    ax_nl.plot([link.frequency / 1e3], [nl0], "o", color=OKABE_ITO["blue"], ms=4.5)
    ax_nl.annotate(
        f"NL = {nl0:.2f} dB re 1 µPa²/Hz",
        xy=(link.frequency / 1e3, nl0),
        xytext=(-6, 8),
        textcoords="offset points",
        ha="right",
        color=OKABE_ITO["blue"],
        fontsize=7,
        bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 0.5},
    )
    ax_nl.set_xlim(0.1, 100.0)
    ax_nl.set_ylim(float(total.min()) - 40.0, float(total.max()) + 10.0)
    ax_nl.set_xlabel("frequency [kHz]")
    ax_nl.set_ylabel("noise spectral level [dB re 1 µPa²/Hz]")
    ax_nl.set_title(
        f"(b) Stojanovic noise, w = {link.wind_speed:g} m/s, s = {link.shipping:g}", loc="left"
    )
    ax_nl.grid(True, which="major")
    ax_nl.legend(loc="upper right")
