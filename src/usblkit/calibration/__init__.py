"""Calibration of a USBL installation from a calibration run (beyond the paper).

A vessel sails a pattern around a seabed transponder; from the pings (GNSS antenna, attitude,
array phases, travel time) this package estimates the transponder position, the mounting
misalignment of the array and, optionally, a sound-speed scale and a lever-arm correction, with
the covariance of the estimate and the Cramér-Rao bound of the pattern (docs/calibration.md).

Modules, bottom up:

* :mod:`~usblkit.calibration.records` — :class:`CalibrationRecords`, :class:`RunSetup`,
  :class:`CalibrationNoise` and the CSV format (reader and writer).
* :mod:`~usblkit.calibration.model` — the at-sea measurement model of :mod:`usblkit.usbl` as a
  function of the calibration parameters, its exact Jacobian, the per-ping noise covariance
  (attitude and GNSS noise propagated), the Fisher information and its rank.
* :mod:`~usblkit.calibration.solve` — :func:`calibrate`: weighted nonlinear least squares with
  :func:`scipy.optimize.least_squares`.
* :mod:`~usblkit.calibration.patterns` — the patterns of the registry
  :data:`usblkit.vocab.CALIBRATION_PATTERNS` (circle-both-ways, circle-one-way,
  box-both-ways, cross, star, line-one-way, cloverleaf, box-and-cross, spin) as tracks of
  Dubins paths and turns on the spot, simulated runs (ray-traced truth, wave motion, sensor
  noise) and the bound of a pattern (what it observes:
  :func:`~usblkit.calibration.model.observable_bounds`).
* :mod:`~usblkit.calibration.quality` — quality by heading cluster, the residual scatter and
  the vendors' site warnings (lines within ½ the water depth, no calibration shallower than
  50 m).
* :mod:`~usblkit.calibration.trials` — Monte Carlo of many simulated runs against the CRLB.
"""

from __future__ import annotations

from usblkit.calibration.model import (
    PARAMETER_LABELS,
    PARAMETER_NAMES,
    PARAMETER_UNITS,
    CalibrationState,
    Observability,
    ObservableBounds,
    Unknowns,
    UnobservableError,
    fisher_information,
    jacobian,
    measurement_covariance,
    observability,
    observable_bounds,
    predict,
)
from usblkit.calibration.patterns import (
    PATTERN_ALIASES,
    PATTERNS,
    CalibrationTruth,
    PatternBound,
    PatternTrack,
    Spin,
    VesselMotion,
    compare_patterns,
    pattern_bound,
    pattern_name,
    pattern_track,
    simulate_run,
)
from usblkit.calibration.quality import (
    CalibrationQuality,
    HeadingCluster,
    ResidualReport,
    calibration_quality,
    farthest_distance,
    site_warnings,
)
from usblkit.calibration.records import (
    MIN_PINGS,
    CalibrationNoise,
    CalibrationRecords,
    RunSetup,
    format_records_csv,
    parse_records_csv,
    read_records_csv,
)
from usblkit.calibration.solve import CalibrationResult, calibrate, check_observable, initial_state
from usblkit.calibration.trials import CalibrationTrials, run_calibration_trials

__all__ = [
    "MIN_PINGS",
    "PARAMETER_LABELS",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "PATTERNS",
    "PATTERN_ALIASES",
    "CalibrationNoise",
    "CalibrationQuality",
    "CalibrationRecords",
    "CalibrationResult",
    "CalibrationState",
    "CalibrationTrials",
    "CalibrationTruth",
    "HeadingCluster",
    "ObservableBounds",
    "Observability",
    "PatternBound",
    "PatternTrack",
    "ResidualReport",
    "RunSetup",
    "Spin",
    "UnobservableError",
    "Unknowns",
    "VesselMotion",
    "calibrate",
    "calibration_quality",
    "check_observable",
    "compare_patterns",
    "farthest_distance",
    "fisher_information",
    "format_records_csv",
    "initial_state",
    "jacobian",
    "measurement_covariance",
    "observability",
    "observable_bounds",
    "parse_records_csv",
    "pattern_bound",
    "pattern_name",
    "pattern_track",
    "predict",
    "read_records_csv",
    "run_calibration_trials",
    "simulate_run",
    "site_warnings",
]
