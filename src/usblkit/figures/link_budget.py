"""Link-budget figure: echo margin vs range (Eq. 1) and the ambient-noise spectrum (Eqs. 4-8)."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from usblkit import acoustics
from usblkit.figures._common import new_figure

__all__ = ["plot_link_budget"]


def plot_link_budget(link: dict[str, Any], *, title: str = "") -> Figure:
    """Two panels: EM(l) with r_c marked, and the four noise components and their sum.

    Parameters
    ----------
    link : dict
        Keyword arguments of :func:`usblkit.acoustics.echo_margin` (SI units), e.g.
        ``Scenario.link_budget_kwargs()``.
    title : str
        Figure title.
    """
    rc = float(acoustics.detection_range(**link))
    fig = new_figure(width=11.0, height=4.4)
    ax_em, ax_nl = fig.subplots(1, 2)

    distance = np.geomspace(1.0, max(3.0 * rc, 10.0), 600)
    em = acoustics.echo_margin(distance, **link)
    ax_em.semilogx(distance, em, color="C0", lw=2, label="echo margin EM(l)")
    ax_em.axhline(0.0, color="0.3", lw=0.8)
    ax_em.axvline(rc, color="C3", ls="--", lw=1.2)
    ax_em.plot([rc], [0.0], "o", color="C3")
    ax_em.annotate(
        f"$r_c$ = {rc / 1000:.3g} km" if rc >= 1000 else f"$r_c$ = {rc:.3g} m",
        xy=(rc, 0.0),
        xytext=(0.45, 0.25),
        textcoords="axes fraction",
        arrowprops={"arrowstyle": "->", "color": "C3"},
        color="C3",
    )
    ax_em.fill_between(
        distance, em, 0.0, where=em >= 0, color="C0", alpha=0.12, label="link closes"
    )
    top = float(em.max())
    ax_em.set_ylim(-0.6 * top, 1.08 * top)
    ax_em.set_xlabel("one-way range $l$ [m]")
    ax_em.set_ylabel("echo margin EM [dB]")
    ax_em.set_title(
        f"Eq. (1): SL = {link['source_level']:g} dB, f = {link['frequency'] / 1e3:g} kHz, "
        f"k = {link['spreading']:g}",
        fontsize=10,
    )
    ax_em.grid(True, which="both", alpha=0.3)
    ax_em.legend(loc="lower left", fontsize=9)

    f = np.geomspace(100.0, 100e3, 400)
    comps = acoustics.noise_components(f, wind_speed=link["wind_speed"], shipping=link["shipping"])
    labels: dict[str, str] = {
        "turbulence": "turbulence $N_t$",
        "shipping": "shipping $N_s$",
        "waves": "wind waves $N_w$",
        "thermal": "thermal $N_{th}$",
    }
    for i, (key, label) in enumerate(labels.items()):
        ax_nl.semilogx(f / 1e3, comps[key], lw=1.2, ls="--", color=f"C{i + 1}", label=label)
    total = acoustics.noise_spectrum_level(
        f, wind_speed=link["wind_speed"], shipping=link["shipping"]
    )
    ax_nl.semilogx(f / 1e3, total, color="k", lw=2, label="total NL, Eq. (8)")
    nl0 = float(
        acoustics.noise_spectrum_level(
            link["frequency"], wind_speed=link["wind_speed"], shipping=link["shipping"]
        )
    )
    ax_nl.plot([link["frequency"] / 1e3], [nl0], "o", color="C3")
    ax_nl.annotate(
        f"NL = {nl0:.2f} dB",
        xy=(link["frequency"] / 1e3, nl0),
        xytext=(8, 10),
        textcoords="offset points",
        color="C3",
    )
    ax_nl.set_xlim(0.1, 100.0)
    ax_nl.set_ylim(float(total.min()) - 40.0, float(total.max()) + 10.0)
    ax_nl.set_xlabel("frequency [kHz]")
    ax_nl.set_ylabel("noise spectral level [dB re 1 µPa²/Hz]")
    ax_nl.set_title(
        f"Stojanovic noise, w = {link['wind_speed']:g} m/s, s = {link['shipping']:g}",
        fontsize=10,
    )
    ax_nl.grid(True, which="both", alpha=0.3)
    ax_nl.legend(fontsize=8, loc="upper right")
    if title:
        fig.suptitle(title)
    return fig
