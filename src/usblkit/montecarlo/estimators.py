"""Models of the Monte Carlo: what each draws, its compiled kernels and its bound.

Each estimator is one compiled kernel (:mod:`usblkit._kernels`, Numba, loaded on the first
call) with two outputs: ``sums(inputs, draws, p0)``, the power sums of a block's errors (9, E, k)
that the driver (:mod:`usblkit.montecarlo.trials`) merges, estimate and reduction fused in one
loop; and ``kernel(inputs, draws, p0)``, the errors estimate - truth of every sample and which
samples are valid (:class:`Estimates`), for tests and for looking at single samples. Both read
the run's whole nominal geometry (:class:`KernelInputs`, (m, P) per AUV and (P,) per point) at
the block's points ``p0 .. p0 + k - 1`` and a block's standard normal draws
(:class:`usblkit.montecarlo.streams.Draws`, laid out (component, AUV, point, sample)); they never
write their inputs.

Each model is an :class:`EstimatorModel` registered by name in
:data:`usblkit.vocab.ESTIMATOR_MODELS` (the built-in ones by reference to the constants here,
so that the vocabulary and the CLI read the names without importing NumPy); the driver finds
a run's model with :func:`estimator_model`. The at-sea models (``"sea-ray-traced"``,
``"sea-straight"``: attitude, installation and refraction, beyond the paper) are entries of the
same registry, with their own draws and 3-D errors (:mod:`usblkit.montecarlo.sea`). A new model
is its functions (``prepare``, ``draw``, ``sums``, ``kernel``, ``bound``) and one
``ESTIMATOR_MODELS.add`` call (docs/architecture.md, "How to add an estimator").
``tests/oracles/montecarlo_numpy.py`` holds NumPy versions of the three paper estimators that
the tests compare with the compiled ones, bit for bit.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from usblkit import _kernels
from usblkit._types import FloatArray
from usblkit.montecarlo import sea
from usblkit.montecarlo.bounds import bound_covariance
from usblkit.montecarlo.geometry import NominalGeometry, nominal_geometry
from usblkit.montecarlo.setup import Estimates, Trial
from usblkit.montecarlo.streams import Block, Draws, draw
from usblkit.registry import load
from usblkit.vocab import ESTIMATOR_MODELS, Estimator, TrialModel

__all__ = [
    "ESTIMATOR_MODELS",
    "KNOWN_DEPTH",
    "RANGE",
    "SEA_RAY_TRACED",
    "SEA_STRAIGHT",
    "SHARED_OFFSET",
    "EstimatorModel",
    "Estimates",
    "Kernel",
    "KernelInputs",
    "Sums",
    "draw_phases",
    "draw_phases_and_ranges",
    "estimator_model",
    "kernel_arrays",
    "paper_bound",
    "prepare",
]

BoolArray = npt.NDArray[np.bool_]


def kernel_arrays(g: NominalGeometry, step_tol: FloatArray) -> Mapping[str, FloatArray]:
    """The kernels' view of the geometry: (m, P) per AUV, (P,) per point (views; tol squared).

    Keys (:mod:`usblkit._kernels`): ``qx, qy`` offsets AUV - USV [m], ``z`` depths [m], ``S``
    slant ranges [m], ``gx, gy`` direction cosines, ``jxx, jxy, jyy`` per-AUV information in
    units of K²/sigma² [1/m²]; ``ixx, ixy, iyy`` the inverse of its sum [m²] and ``tol2`` the
    squared Gauss-Newton step tolerance [m²] (``step_tol`` (P, 1) [m]).
    """
    per_auv = {
        "qx": g.offset_x,
        "qy": g.offset_y,
        "z": g.depth,
        "S": g.slant_range,
        "gx": g.cos_x,
        "gy": g.cos_y,
        "jxx": g.info_xx,
        "jxy": g.info_xy,
        "jyy": g.info_yy,
    }
    out = {key: a[..., 0] for key, a in per_auv.items()}  # (m, P, 1) -> (m, P), contiguous
    out |= {"ixx": g.inv_xx[:, 0], "ixy": g.inv_xy[:, 0], "iyy": g.inv_yy[:, 0]}
    out["tol2"] = step_tol[:, 0] ** 2
    return MappingProxyType(out)


@dataclass(frozen=True)
class KernelInputs:
    """What a kernel knows of a run besides the draws (the whole run's points)."""

    arrays: Mapping[str, FloatArray]  #: the nominal geometry, :func:`kernel_arrays`
    sigma_a: float  #: phase noise in direction-cosine units, sigma / K
    sigma_S: float  #: slant-range noise c sigma_t / 2 [m]
    max_iter: int  #: Gauss-Newton iterations (``"shared-offset"``)


#: ``kernel(inputs, draws, p0) -> Estimates`` of a block whose first point is ``p0``.
Kernel = Callable[[KernelInputs, Draws, int], Estimates]
#: ``sums(inputs, draws, p0) -> (9, E, k)`` power sums of a block (``statistics.FIELDS``).
Sums = Callable[[KernelInputs, Draws, int], FloatArray]


def _estimates(ex: FloatArray, ey: FloatArray, valid: BoolArray) -> Estimates:
    return Estimates(ex, ey, None if valid.all() else valid)


def _per_auv(inputs: KernelInputs, draws: Draws, p0: int, estimator: int) -> _kernels.PerAuvBlock:
    """The block of a per-AUV estimator (``RANGE`` reads the range draws)."""
    return _kernels.PerAuvBlock(
        draws.phase, draws.range if estimator == _kernels.RANGE else None, estimator=estimator,
        sigma_a=inputs.sigma_a, sigma_S=inputs.sigma_S, geometry=inputs.arrays, p0=p0,
    )  # fmt: skip


def _shared(inputs: KernelInputs, draws: Draws, p0: int) -> _kernels.SharedOffsetBlock:
    """The block of the shared-offset estimator."""
    return _kernels.SharedOffsetBlock(
        draws.phase, inputs.sigma_a, inputs.arrays, max_iter=inputs.max_iter, p0=p0
    )


def known_depth_kernel(inputs: KernelInputs, draws: Draws, p0: int) -> Estimates:
    """(x, y) = z (a, b)/sqrt(1 - a² - b²) per AUV (SPEC §2); invalid where a² + b² >= 1."""
    return _estimates(*_kernels.per_auv_errors(_per_auv(inputs, draws, p0, _kernels.KNOWN_DEPTH)))


def known_depth_sums(inputs: KernelInputs, draws: Draws, p0: int) -> FloatArray:
    """Power sums (9, m, k) of the known-depth estimator over one block."""
    return _kernels.per_auv_sums(_per_auv(inputs, draws, p0, _kernels.KNOWN_DEPTH))


def range_kernel(inputs: KernelInputs, draws: Draws, p0: int) -> Estimates:
    """x = S_hat a, y = S_hat b with S_hat = S + sigma_S w (Eqs 10-11); never invalid."""
    return _estimates(*_kernels.per_auv_errors(_per_auv(inputs, draws, p0, _kernels.RANGE)))


def range_sums(inputs: KernelInputs, draws: Draws, p0: int) -> FloatArray:
    """Power sums (9, m, k) of the range estimator (Eqs 10-11) over one block."""
    return _kernels.per_auv_sums(_per_auv(inputs, draws, p0, _kernels.RANGE))


def shared_offset_kernel(inputs: KernelInputs, draws: Draws, p0: int) -> Estimates:
    r"""ML of the offset shared by all m AUVs: errors (1, k, s), invalid where not converged.

    Model: :math:`\Delta\varphi_k = K (q_k + \delta)/|(q_k + \delta, z_k)| + n`. Chord
    Gauss-Newton (Fisher scoring with the information fixed at the nominal geometry),
    :math:`\delta \leftarrow \delta + A_0^{-1}\sum_k H_k^T r_k`, :math:`H_k = (I - g g^T)/S`,
    in direction-cosine units; its fixed points are the stationary points of the likelihood.
    Started at the information-weighted mean of the per-AUV known-depth estimates (first-order
    efficient), each sample iterated until its step is within ``sqrt(tol2)`` (valid) or for
    ``max_iter`` steps (invalid). Errors of invalid samples are zeroed.
    """
    dx, dy, ok = _kernels.shared_offset_errors(_shared(inputs, draws, p0))
    dx[~ok] = 0.0
    dy[~ok] = 0.0
    return _estimates(dx[None], dy[None], ok[None])


def shared_offset_sums(inputs: KernelInputs, draws: Draws, p0: int) -> FloatArray:
    """Power sums (9, 1, k) of the shared-offset ML (chord Gauss-Newton) over one block."""
    return _kernels.shared_offset_sums(_shared(inputs, draws, p0))


def prepare(trial: Trial) -> KernelInputs:
    """The nominal geometry of every point, the noise scales and the Gauss-Newton settings."""
    g = trial.geometry
    geometry, crlb_width = nominal_geometry(g.auv_xyz, g.usv_xy)
    sigma, K = trial.noise.phase, trial.array.wavenumber_spacing
    bound_scale = crlb_width * sigma / K  # sqrt(trace J_m^-1) [m]
    return KernelInputs(
        arrays=kernel_arrays(geometry, (trial.design.tol * bound_scale)[:, None]),
        sigma_a=sigma / K,
        sigma_S=trial.range_noise,
        max_iter=trial.design.max_iter,
    )


def draw_phases(rng: np.random.Generator, inputs: KernelInputs, block: Block) -> Draws:
    """The phase noise of a block (:func:`usblkit.montecarlo.streams.draw`)."""
    return draw(rng, inputs.arrays["z"].shape[0], block, range_noise=False)


def draw_phases_and_ranges(rng: np.random.Generator, inputs: KernelInputs, block: Block) -> Draws:
    """The phase noise of a block, then its range noise when sigma_S > 0."""
    return draw(rng, inputs.arrays["z"].shape[0], block, range_noise=inputs.sigma_S > 0.0)


def paper_bound(trial: Trial) -> FloatArray:
    """The CRLB of the paper's estimator ``trial.model`` (:func:`bounds.bound_covariance`)."""
    return bound_covariance(
        trial.geometry.auv_xyz,
        estimator=trial.model,
        array=trial.array,
        phase_noise=trial.noise.phase,
        timing_noise=trial.noise.timing,
        usv_xy=trial.geometry.usv_xy,
    )


@dataclass(frozen=True)
class EstimatorModel:
    """One model of the Monte Carlo: what it draws, its kernels and its bound.

    The driver (:func:`usblkit.montecarlo.run_trials`) calls ``prepare(trial)`` once per run,
    then per block ``draw(rng, inputs, block)`` and ``sums(inputs, draws, p0)`` (power sums
    (F, E, k) of the errors, :mod:`~usblkit.montecarlo.statistics`), and ``bound(trial)``
    ((P, E, D, D) [m²]) for the result. ``kernel(inputs, draws, p0)`` returns the errors of
    every sample of a block (:class:`Estimates`).
    """

    prepare: Callable[[Trial], Any]  #: the kernels' inputs of a run
    draw: Callable[[np.random.Generator, Any, Block], Any]  #: a block's draws
    sums: Callable[[Any, Any, int], FloatArray]  #: power sums of a block (what the driver runs)
    kernel: Callable[[Any, Any, int], Estimates]  #: errors and validity of a block's samples
    bound: Callable[[Trial], FloatArray]  #: the bound covariance (P, E, D, D) [m²]
    per_auv: bool  #: one estimate per AUV (E = m), else one per sample (E = 1)
    dims: int = 2  #: D, components of the errors (2: horizontal, 3: horizontal and depth)

    def n_estimates(self, n_auv: int) -> int:
        """E, estimates per sample."""
        return n_auv if self.per_auv else 1


def _paper(name: Estimator, kernel: Kernel, sums: Sums, per_auv: bool) -> EstimatorModel:
    drawer = draw_phases_and_ranges if name == "range" else draw_phases
    return EstimatorModel(prepare, drawer, sums, kernel, paper_bound, per_auv)


def _sea(*, straight: bool) -> EstimatorModel:
    return EstimatorModel(
        functools.partial(sea.prepare, straight=straight),
        sea.draw,
        sea.sums,
        sea.kernel,
        sea.bound,
        per_auv=True,
        dims=3,
    )


# The built-in models, registered by reference in :data:`usblkit.vocab.ESTIMATOR_MODELS`.
KNOWN_DEPTH = _paper("known-depth", known_depth_kernel, known_depth_sums, True)
RANGE = _paper("range", range_kernel, range_sums, True)
SHARED_OFFSET = _paper("shared-offset", shared_offset_kernel, shared_offset_sums, False)
SEA_RAY_TRACED = _sea(straight=False)
SEA_STRAIGHT = _sea(straight=True)


def estimator_model(name: TrialModel) -> EstimatorModel:
    """The model registered as ``name`` in :data:`usblkit.vocab.ESTIMATOR_MODELS` (imported on
    first use); a ``ValueError`` naming the choices if there is none."""
    return cast(EstimatorModel, load(ESTIMATOR_MODELS.get(name).model))
