"""Write examples/calibration_run.csv: a simulated calibration run (the records `calibrate` reads).

The run of docs/calibration.md: the paper's array (10 kHz, 4 cm), the Baltic CTD cast, a
transponder at (5, -3, 90) m, the array 3 m below the antenna with a mounting misalignment of
roll 0.5°, pitch -0.3°, yaw 2.0°, a circle of R = 100 m sailed both ways (Dubins turns of 15 m)
at 2 m/s with a ping every 2 s, the stated noise (0.01 rad phase, 20 µs travel time, attitude
and GNSS noise), seed 1. Run from the checkout:
``.venv/bin/python examples/make_calibration_run.py``; then
``usblkit calibrate examples/calibration_run.csv --solve-depth --solve-sound-speed``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from usblkit.calibration import (
    CalibrationState,
    CalibrationTruth,
    RunSetup,
    pattern_track,
    simulate_run,
)
from usblkit.calibration.records import format_records_csv
from usblkit.profiles import load_profile

#: The truth the file was simulated with (tests/test_docs_run.py checks that calibrate finds it).
TRANSPONDER_M = (5.0, -3.0, 90.0)
MISALIGNMENT_DEG = (0.5, -0.3, 2.0)
SEED = 1


def records_text() -> str:
    """The CSV text of the run (deterministic: the seed above)."""
    setup = RunSetup(
        frequency=10e3, spacing=0.04, profile=load_profile("baltic-ctd"),
        lever_arm=(0.0, 0.0, -3.0), transponder_depth=TRANSPONDER_M[2],
    )  # fmt: skip
    truth = CalibrationState(TRANSPONDER_M, tuple(np.radians(MISALIGNMENT_DEG)))
    track = pattern_track("circle", radius=100.0, turning_radius=15.0, center=TRANSPONDER_M[:2])
    records = simulate_run(
        track, truth=CalibrationTruth(truth), setup=setup, rng=np.random.default_rng(SEED)
    )
    head = (
        "# An example calibration run, simulated by examples/make_calibration_run.py (seed 1):\n"
        "# transponder at east 5 m, north -3 m, depth 90 m; misalignment roll 0.5, pitch -0.3,\n"
        "# yaw 2.0 degrees; circle R = 100 m both ways in the Baltic CTD cast.\n"
    )
    return head + format_records_csv(records, profile_spec="baltic-ctd")


if __name__ == "__main__":
    path = Path(__file__).with_name("calibration_run.csv")
    path.write_text(records_text(), encoding="utf-8")
    sys.stdout.write(f"wrote {path}\n")
