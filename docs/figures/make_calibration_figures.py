"""Figures of docs/calibration.md: residuals, Monte Carlo vs CRLB, pattern comparison.

Run: ``.venv/bin/python docs/figures/make_calibration_figures.py [--trials N]``. Writes
``calibration_residuals.png``, ``calibration_quality.png``, ``calibration_mc.png`` and
``calibration_patterns.png`` next to this script and prints the Monte Carlo numbers (JSON). The run: the Baltic CTD cast, a seabed
transponder at 90 m, a circle of R = 100 m sailed both ways (Dubins turns of 15 m), the
paper's array (10 kHz, 4 cm, σ = 0.01 rad), installation misalignment (0.5°, -0.3°, 2.0°).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from usblkit.beyond import stage_calibration_patterns
from usblkit.calibration import (
    CalibrationState,
    CalibrationTruth,
    RunSetup,
    Unknowns,
    calibrate,
    calibration_quality,
    pattern_track,
    run_calibration_trials,
    simulate_run,
)
from usblkit.figures._common import save_figure
from usblkit.figures.calibration import plot_mc_consistency, plot_quality, plot_residuals
from usblkit.profiles import load_profile
from usblkit.reproduce import Context
from usblkit.scenario import load_scenario

HERE = Path(__file__).parent
TRUTH = CalibrationState((5.0, -3.0, 90.0), tuple(np.radians([0.5, -0.3, 2.0])))  # type: ignore[arg-type]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--seed", type=int, default=16)
    args = parser.parse_args()
    setup = RunSetup(
        frequency=10e3, spacing=0.04, profile=load_profile("baltic-ctd"),
        lever_arm=(0.4, 0.1, -3.0), transponder_depth=90.0,
    )  # fmt: skip
    track = pattern_track("circle", radius=100.0, turning_radius=15.0, center=(5.0, -3.0))
    unk = Unknowns(depth=True, sound_speed=True)
    rng = np.random.default_rng(args.seed)
    rec = simulate_run(track, truth=CalibrationTruth(TRUTH), setup=setup, rng=rng)
    res = calibrate(rec, unk)
    save_figure(plot_residuals(res, title="Circle calibration run (Baltic cast, 90 m): residuals"),
                HERE / "calibration_residuals.png")  # fmt: skip
    save_figure(plot_quality(calibration_quality(rec, res),
                             title="Circle calibration run (Baltic cast, 90 m): quality"),
                HERE / "calibration_quality.png")  # fmt: skip
    trials = run_calibration_trials(
        track, truth=TRUTH, setup=setup, unknowns=unk, n_trials=args.trials, rng=rng
    )
    s = trials.summary()
    fig = plot_mc_consistency(
        trials.names,
        trials.variance_ratio,
        np.full(len(trials.names), trials.variance_ratio_se),
        title=f"{trials.n} simulated circle runs: variance / CRLB per parameter; mean NEES "
        f"{s['nees_mean']:.2f} (expected {s['nees_expected']} ± {s['nees_se']:.2f})",
    )
    save_figure(fig, HERE / "calibration_mc.png")
    stage_calibration_patterns(Context(load_scenario("paper"), HERE / "_tmp_patterns", 1, False))
    (HERE / "_tmp_patterns" / "beyond_calibration_patterns.png").replace(
        HERE / "calibration_patterns.png"
    )
    for f in (HERE / "_tmp_patterns").iterdir():
        f.unlink()
    (HERE / "_tmp_patterns").rmdir()
    one = {n: {"estimate": v, "sigma": sd, "crlb": b} for n, v, sd, b in
           zip(res.names, res.estimate, res.sigma, res.crlb_sigma, strict=True)}  # fmt: skip
    one_deg = {n: {k: math.degrees(x) for k, x in d.items()} for n, d in one.items()
               if n in ("roll", "pitch", "yaw")}  # fmt: skip
    text = json.dumps(
        {"single_run": one, "single_run_deg": one_deg, "chi2": res.chi2_reduced, "monte_carlo": s},
        indent=1,
    )
    print(text)  # noqa: T201


if __name__ == "__main__":
    main()
