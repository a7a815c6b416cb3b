"""Test helper: :func:`usblkit.montecarlo.run_trials` called with flat keywords."""

from __future__ import annotations

from usblkit import usbl
from usblkit.montecarlo import TrialDesign, TrialGeometry, TrialResult, run_trials
from usblkit.montecarlo.geometry import resolve_geometry

SIGMA = 0.01  # rad, SPEC default


def call_trials(
    array: usbl.UsblArray,
    horizontal_distance=None,
    depth=None,
    *,
    phase_noise: float = SIGMA,
    timing_noise: float = 0.0,
    estimator: str = "known-depth",
    n_auv=None,
    azimuths=None,
    auv_xyz=None,
    usv_xy=None,
    progress=None,
    **design,
) -> TrialResult:
    """run_trials with its objects built from flat keywords (geometry, noise, design)."""
    xyz, usv = resolve_geometry(
        horizontal_distance, depth, n_auv=n_auv, azimuths=azimuths, auv_xyz=auv_xyz, usv_xy=usv_xy
    )
    geo = TrialGeometry(xyz, usv)
    return run_trials(
        geo,
        array=array,
        noise=usbl.MeasurementNoise(phase=phase_noise, timing=timing_noise),
        estimator=estimator,  # type: ignore[arg-type]
        design=TrialDesign(**design),
        progress=progress,
    )
