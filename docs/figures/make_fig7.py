"""Recreate Fig. 7 of the paper: writes docs/figures/fig7.png (and prints the ratios).

Run: ``.venv/bin/python docs/figures/make_fig7.py [--samples N]``. Paper settings: c = 1500 m/s,
f = 10 kHz, d = 0.04 m, sigma = 0.01 rad (SPEC default), z = 800 m, m = 1..4 AUVs in their
optimal formations, the shared-offset ML estimator against J_m^-1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from usblkit.figures._common import save_figure
from usblkit.figures.montecarlo import plot_fig7
from usblkit.montecarlo import TrialDesign
from usblkit.reproduce import fig7_trials
from usblkit.usbl import MeasurementNoise, UsblArray

PAPER = {"array": UsblArray(10e3, 0.04, 1500.0), "noise": MeasurementNoise(phase=0.01)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=500, help="samples per point (paper: 500)")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("fig7.png"))
    args = parser.parse_args()
    p = np.linspace(0.0, 3000.0, 13)
    results = fig7_trials(
        **PAPER,
        depth=800.0,
        horizontal_distance=p,
        design=TrialDesign(n_samples=args.samples, seed=args.seed),
    )
    for m, res in results.items():
        ratios = ", ".join(
            f"{r:.3f}±{s:.3f}" for r, s in zip(res.ratio, res.ratio_std_error, strict=True)
        )
        print(f"m = {m}: eps_p^2 / tr J_m^-1 = {ratios}")  # noqa: T201
    fig = plot_fig7(results)
    save_figure(fig, args.out)  # the package's style and 300 dpi
    print(f"wrote {args.out}")  # noqa: T201


if __name__ == "__main__":
    main()
