"""Render the Fisher-information figures (Figs. 3 and 5 of [1]) into docs/figures/.

Run: ``.venv/bin/python docs/figures/make_fim_figures.py``. Paper settings: f = 10 kHz,
d = 0.04 m, c = 1500 m/s, sigma = 0.01 rad (SPEC §8 default; the paper gives none).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from usblkit import fisher, formation  # noqa: E402
from usblkit.figures._common import new_figure, save_figure  # noqa: E402
from usblkit.figures.fim import plot_fim_map, plot_formations  # noqa: E402

HERE = Path(__file__).resolve().parent
PAPER = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0, "phase_noise": 0.01}


def main() -> None:
    p = np.linspace(0.0, 3000.0, 301)
    z = np.linspace(2.5, 1000.0, 400)  # z = 0, p = 0 is the array itself (S = 0)
    panels = [
        ("(a) m = 3, α = 60°", formation.azimuths_m3(math.radians(60.0))),
        ("(b) m = 3, α = 90°", formation.azimuths_m3(math.radians(90.0))),
        ("(c) m = 4, α13 = 45°", formation.azimuths_m4(math.radians(45.0))),
        (
            "(d) m = 4, α13 = 90° (identical to (c): F ≡ 4)",
            formation.azimuths_m4(math.radians(90.0)),
        ),
    ]
    maps = [
        fisher.log10_det(fisher.fisher_information_ring(p[:, None], z[None, :], phi, **PAPER))
        for _, phi in panels
    ]
    levels = np.arange(-5.0, 2.01, 0.5)  # one scale for all panels: lg det in [-5, 2]
    fig = new_figure(width=12.0, height=9.0)
    axes = fig.subplots(2, 2)
    for ax, (title, _), lg in zip(axes.flat, panels, maps, strict=True):
        plot_fim_map(p, z, lg, title=title, ax=ax, levels=levels)
    fig.suptitle(r"Fig. 5: $\lg\det J_m$ vs horizontal distance and depth (σ = 0.01 rad)")
    save_figure(fig, HERE / "fig5_fim_maps.png")
    print("max |(c) - (d)| =", float(np.max(np.abs(maps[2] - maps[3]))))  # noqa: T201
    save_figure(
        plot_formations(title="Fig. 3: optimal formations (horizontal projection)"),
        HERE / "fig3_formations.png",
    )


if __name__ == "__main__":
    main()
