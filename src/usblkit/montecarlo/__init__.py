r"""Monte Carlo of the USBL position fix against its Cramér–Rao bound: §4.2 and Fig. 7 of [1].

The paper estimates the point error :math:`\epsilon_p^2 = \epsilon_x^2 + \epsilon_y^2` "via
repeated independent sampling of the AUV's positions" (500 repetitions) and compares it with the
Fisher information of §3. This package does that for three estimators, each next to the bound it
should meet (and, beyond the paper, for the at-sea fix with attitude, installation and
refraction: the ``"sea-ray-traced"`` and ``"sea-straight"`` models of :mod:`~.sea`, run by the
same driver):

``"known-depth"``
    Per AUV, the ML estimator of the paper's phases-only model with the depth z known:
    :math:`(x, y) = z(a, b)/\sqrt{1 - a^2 - b^2}`, :math:`a = \Delta\varphi_x/K`,
    :math:`b = \Delta\varphi_y/K` (SPEC §2). Bound: the per-AUV CRLB :math:`J_k^{-1}` (SPEC §3),
    the paper's Fisher information of one AUV.
``"range"``
    Per AUV, Eqs. (10)-(11) with the measured slant range :math:`\hat S = S + e_S`,
    :math:`e_S \sim N(0, \sigma_S^2)`, :math:`\sigma_S = c\sigma_t/2`: :math:`x = \hat S a`,
    :math:`y = \hat S b`. It does not use the depth, so its bound is the horizontal block of the
    CRLB of the model (phases + range, unknown depth):
    :math:`(\sigma S/K)^2 I + \sigma_S^2 qq^T/S^2`, trace :math:`2(\sigma S/K)^2 +
    \sigma_S^2\cos^2\gamma`. It beats the paper's :math:`\operatorname{tr} J_k^{-1} =
    (\sigma S/K)^2 (1 + \sin^{-4}\gamma)` for p > 0 because it uses a measurement (the range)
    that the paper's model does not have. That is not a bug.
``"shared-offset"``
    The ML estimate of the one 2-D unknown common to all m AUVs (the USV position, or equally
    the offset of a rigid formation of known shape) from the stacked phases of all m AUVs:
    Gauss-Newton in its chord form (Fisher scoring with the information fixed at the nominal
    geometry), started at the information-weighted mean of the per-AUV known-depth estimates
    and iterated to convergence (or reported as failed). Bound: :math:`J_m^{-1}`,
    :math:`J_m = \sum_k J_k`: the quantity of the paper's Figs 5-9.

Errors are those of the estimated AUV horizontal position (for ``"shared-offset"``: of the
formation, i.e. minus the error of the USV position). For the per-AUV estimators with m > 1,
the point error of a point is the **mean over its m AUVs** of the per-AUV point errors, the
bound the mean of their CRLB traces (with AUVs at one p and z, e.g. a ring, all the traces are
equal; every per-AUV number stays available in :class:`TrialResult`).

Finite noise. The CRLB is met only asymptotically (sigma -> 0). ``"range"`` is linear in each
noise and exactly unbiased, with variance exceeding its bound by 2 sigma² sigma_S²/K² (nothing
when sigma_t = 0). ``"known-depth"`` is nonlinear, and strongly so near the horizon: to second
order its radial bias is f' sc²/(2c) + f'' sc²/2 and its radial variance is larger by the
factor 1 + sc²[(3 + 16.5c²)/D² + 3/D + 1/(2c²)], with c = cos(gamma), D = sin²(gamma),
sc = sigma/K and f(c) = z c/sqrt(1 - c²). At the paper's settings (z = 800 m) that is +1.4 %
at p = 1600 m, +3 % at 2000 m and ~+15-20 % at 3000 m. With m >= 2 ``"shared-offset"`` is
much closer to its bound, because the other AUVs' tangential information pins the weak radial
direction. Samples where an estimator fails are dropped and counted; dropping them biases
the statistics (survivors are the well-behaved samples), so a nonzero ``n_failed`` is a
warning.

Why hand-written: each estimator is one compiled loop (:mod:`usblkit._kernels`) fusing the
estimate and the power sums, which keeps the run within a small factor of the cost of drawing
the normal variates (see benchmarks/bench_montecarlo.py); SciPy's generic least-squares solvers
work one problem at a time, whereas the Gauss-Newton step here is one closed-form 2x2 solve per
sample. The kernels are tested against :mod:`usblkit.usbl`'s inverses, SciPy's least squares
and, bit for bit, against whole-array NumPy oracles (``tests/oracles``).

Layout
------
``geometry`` (rings, :class:`TrialGeometry`, the nominal geometry the kernels read) ·
``bounds`` (the CRLB of each estimator) · ``streams`` (:class:`TrialDesign`, block layout and
one SeedSequence stream per block: the draws, hence the result, are bitwise identical for every
``chunk_size`` and ``n_jobs``) · ``setup`` (the validated run, :class:`SeaSetup`) · ``sea``
(the at-sea models: attitude, installation and refraction, beyond the paper) · ``estimators``
(the registry name -> draws, compiled kernels, bound, with the paper's estimators and the
at-sea ones) · ``statistics`` (named power sums, merged in block order, and the moments from
them) · ``result`` (:class:`TrialResult`) · ``trials`` (:func:`run_trials`, the one driver).
"""

from __future__ import annotations

from usblkit.montecarlo.bounds import BOUND_MODELS, bound_covariance
from usblkit.montecarlo.estimators import (
    ESTIMATOR_MODELS,
    EstimatorModel,
    KernelInputs,
    estimator_model,
)
from usblkit.montecarlo.geometry import TrialGeometry, ring_geometry
from usblkit.montecarlo.result import TrialResult
from usblkit.montecarlo.setup import Estimates, SeaSetup
from usblkit.montecarlo.streams import TrialDesign
from usblkit.montecarlo.trials import run_trials, trials_by_formation_size
from usblkit.vocab import ESTIMATORS, TRIAL_MODELS

__all__ = [
    "BOUND_MODELS",
    "ESTIMATORS",
    "ESTIMATOR_MODELS",
    "EstimatorModel",
    "Estimates",
    "KernelInputs",
    "SeaSetup",
    "TRIAL_MODELS",
    "TrialDesign",
    "TrialGeometry",
    "TrialResult",
    "bound_covariance",
    "estimator_model",
    "ring_geometry",
    "run_trials",
    "trials_by_formation_size",
]
