"""Monte Carlo of the calibration: many simulated runs of one pattern against its CRLB.

Each trial draws a run's sensor noise (:func:`usblkit.calibration.patterns.simulate_run`) and
solves the full nonlinear least squares (:func:`usblkit.calibration.solve.calibrate`): a loop
over trials (each a SciPy solve of a few hundred pings), not over pings. The statistics of the
errors are compared with the CRLB of the noise-free pattern at the truth: bias / sigma with its
standard error 1/sqrt(n), the variance ratio with SE sqrt(2/(n-1)), and the mean normalised
estimation error squared (NEES, mean p, SE sqrt(2p/n)) which also checks the correlations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usblkit._types import FloatArray
from usblkit.calibration.model import CalibrationState, Unknowns, fisher_information
from usblkit.calibration.patterns import CalibrationTruth, PatternTrack, VesselMotion, simulate_run
from usblkit.calibration.records import RunSetup
from usblkit.calibration.solve import calibrate

__all__ = ["CalibrationTrials", "run_calibration_trials"]


@dataclass(frozen=True)
class CalibrationTrials:
    """Errors of n calibrations of one pattern and the pattern's CRLB.

    Attributes
    ----------
    names : tuple of str
        The unknowns (p).
    errors : ndarray, (n, p)
        Estimate minus truth per trial (units of :data:`~usblkit.calibration.PARAMETER_UNITS`).
    crlb : ndarray, (p, p)
        Inverse Fisher information of the noise-free pattern at the truth.
    """

    names: tuple[str, ...]
    errors: FloatArray
    crlb: FloatArray

    @property
    def n(self) -> int:
        """Number of trials."""
        return int(self.errors.shape[0])

    @property
    def crlb_sigma(self) -> FloatArray:
        """CRLB 1σ per parameter, (p,)."""
        return np.sqrt(np.diag(self.crlb))

    @property
    def bias_over_sigma(self) -> FloatArray:
        """Mean error / CRLB σ per parameter (SE 1/sqrt(n)), (p,)."""
        return self.errors.mean(axis=0) / self.crlb_sigma

    @property
    def variance_ratio(self) -> FloatArray:
        """Sample variance / CRLB per parameter (SE :attr:`variance_ratio_se`), (p,)."""
        return self.errors.var(axis=0, ddof=1) / self.crlb_sigma**2

    @property
    def variance_ratio_se(self) -> float:
        """Standard error of a sample variance ratio of Gaussian errors, sqrt(2 / (n - 1))."""
        return math.sqrt(2.0 / (self.n - 1))

    @property
    def nees(self) -> FloatArray:
        """Normalised estimation error squared per trial, e^T CRLB^-1 e, (n,)."""
        return np.einsum("ni,ij,nj->n", self.errors, np.linalg.inv(self.crlb), self.errors)

    def summary(self) -> dict[str, object]:
        """JSON-ready numbers."""
        p = len(self.names)
        return {
            "n_trials": self.n,
            "names": list(self.names),
            "crlb_sigma": self.crlb_sigma.tolist(),
            "bias_over_sigma": self.bias_over_sigma.tolist(),
            "bias_se": 1.0 / math.sqrt(self.n),
            "variance_ratio": self.variance_ratio.tolist(),
            "variance_ratio_se": self.variance_ratio_se,
            "nees_mean": float(self.nees.mean()),
            "nees_expected": p,
            "nees_se": math.sqrt(2.0 * p / self.n),
        }


def run_calibration_trials(
    track: PatternTrack,
    *,
    truth: CalibrationState,
    setup: RunSetup,
    unknowns: Unknowns,
    n_trials: int,
    rng: np.random.Generator,
    motion: VesselMotion | None = None,
    ship_time: float | None = None,
) -> CalibrationTrials:
    """Simulate and calibrate ``n_trials`` runs of ``track``; errors against the CRLB.

    Parameters
    ----------
    track : PatternTrack
    truth : CalibrationState
        True transponder and installation (the water is the set-up's profile times its scale).
    setup : RunSetup
        The processor's knowledge and the noise levels drawn.
    unknowns : Unknowns
    n_trials : int
        >= 2.
    rng : numpy.random.Generator
    motion : VesselMotion, optional
    ship_time : float, optional
        [s] (default one cycle).
    """
    if int(n_trials) < 2:
        raise ValueError(f"n_trials must be in [2, inf); got {n_trials}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    tr = CalibrationTruth(truth)
    kw = {"truth": tr, "setup": setup, "motion": motion, "ship_time": ship_time}
    est = np.empty((int(n_trials), int(unknowns.mask.sum())))
    for i in range(est.shape[0]):  # one nonlinear least squares per simulated run
        est[i] = calibrate(simulate_run(track, rng=rng, **kw), unknowns).estimate  # type: ignore[arg-type]
    crlb = np.linalg.inv(fisher_information(simulate_run(track, **kw), truth, unknowns))  # type: ignore[arg-type]
    return CalibrationTrials(unknowns.names, est - truth.vector()[unknowns.mask], crlb)
