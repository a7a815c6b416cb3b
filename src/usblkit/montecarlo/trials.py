"""The Monte Carlo driver: :func:`run_trials` as a pipeline of named stages.

validate (:func:`~usblkit.montecarlo.setup.trial`) -> the model's inputs (``prepare``) -> per
block: draw
(:mod:`~usblkit.montecarlo.streams`), estimate and reduce to power sums (the compiled ``sums``
of the run's model in :data:`usblkit.vocab.ESTIMATOR_MODELS`, see
:mod:`~usblkit.montecarlo.statistics`) -> merge per point in block order -> moments, bound
and :class:`~usblkit.montecarlo.result.TrialResult`. Threads run whole chunks of blocks;
results are merged in block order, so the numbers do not depend on ``chunk_size`` or
``n_jobs``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative
from usblkit.montecarlo.estimators import EstimatorModel, estimator_model
from usblkit.montecarlo.geometry import TrialGeometry, as_int
from usblkit.montecarlo.result import TrialResult
from usblkit.montecarlo.setup import SeaSetup, Trial, trial
from usblkit.montecarlo.statistics import PowerSums, error_moments
from usblkit.montecarlo.streams import (
    Block,
    TrialDesign,
    block_generator,
    block_layout,
    chunk_blocks,
)
from usblkit.usbl import MeasurementNoise, UsblArray
from usblkit.vocab import Estimator, TrialModel

__all__ = ["run_trials", "trials_by_formation_size"]

Progress = Callable[[int, int], None]

_DESIGN = TrialDesign()


def run_trials(
    geometry: TrialGeometry,
    *,
    array: UsblArray,
    noise: MeasurementNoise,
    estimator: TrialModel = "known-depth",
    design: TrialDesign = _DESIGN,
    sea: SeaSetup | None = None,
    progress: Progress | None = None,
) -> TrialResult:
    r"""Monte Carlo of a USBL estimator over a batch of geometries, next to its bound.

    Each sample draws independent phase noise N(0, sigma²) on both phase differences of every
    AUV (and, for ``"range"``, slant-range noise N(0, (c sigma_t/2)²); for the ``"sea-*"``
    models also the timing, attitude, misalignment and sound-speed errors,
    :mod:`usblkit.montecarlo.sea`), applies the estimator and accumulates the error
    statistics; see :mod:`usblkit.montecarlo` for the estimators and their bounds.

    Parameters
    ----------
    geometry : TrialGeometry
        The P points: :meth:`TrialGeometry.ring` (§4.2 of [1]: m AUVs at distance p and depth
        z around the USV at the origin) or :meth:`TrialGeometry.of` (explicit positions).
    array : usblkit.usbl.UsblArray
        f, d, c (paper: 10 kHz, 0.04 m, 1500 m/s).
    noise : usblkit.usbl.MeasurementNoise
        ``phase`` sigma [rad] > 0 (SPEC default 0.01) and ``timing`` sigma_t [s] (used by
        ``"range"``, sigma_S = c sigma_t/2, and the ``"sea-*"`` models, where it must be
        > 0); the at-sea nuisances (``roll_pitch``, ``heading``, ``misalignment``,
        ``sound_speed``) for the ``"sea-*"`` models only.
    estimator : str
        The model: ``"known-depth"``, ``"range"``, ``"shared-offset"`` (the paper's
        estimators), ``"sea-ray-traced"``, ``"sea-straight"`` (at sea) or any other name of
        :data:`usblkit.vocab.ESTIMATOR_MODELS`.
    design : TrialDesign
        Samples per point, seed, block and chunk sizes, threads, Gauss-Newton settings, and the
        largest estimated time it starts (``max_seconds``, default 2 min; ``None``: no limit).
    sea : SeaSetup, optional
        Water, attitude, installation and antenna depth of the ``"sea-*"`` models (default:
        isovelocity water at the array's sound speed, level vessel, no installation error).
    progress : callable, optional
        ``progress(done, total)`` in samples, called in the calling thread after each chunk.

    Returns
    -------
    TrialResult
        See :mod:`usblkit.montecarlo.statistics` for the point error and its standard error.
    """
    t = trial(estimator, geometry, array=array, noise=noise, design=design, sea=sea)
    design.check_cost(auvs=geometry.auv_xyz.shape[0] * geometry.auv_xyz.shape[1],
                      estimator=t.model)  # fmt: skip
    model = estimator_model(t.model)
    inputs = model.prepare(t)
    layout = block_layout(geometry.auv_xyz.shape[0], design.n_samples, design.block_size)
    sums = _accumulate(t, model, inputs, layout, progress)
    return _summarise(t, model, sums)


def _run_block(
    t: Trial, model: EstimatorModel, inputs: Any, layout: tuple[Block, ...], j: int
) -> PowerSums:
    """Draw, estimate and reduce block j: power sums (F, E, k)."""
    blk = layout[j]
    draws = model.draw(block_generator(t.design.seed, j), inputs, blk)
    return PowerSums(model.sums(inputs, draws, blk.p0))


def _run_chunk(
    t: Trial, model: EstimatorModel, inputs: Any, layout: tuple[Block, ...], blocks: range
) -> list[PowerSums]:
    """The power sums of a chunk's blocks, in block order (the unit of work of a thread)."""
    return [_run_block(t, model, inputs, layout, j) for j in blocks]


def _accumulate(
    t: Trial,
    model: EstimatorModel,
    inputs: Any,
    layout: tuple[Block, ...],
    progress: Progress | None,
) -> PowerSums:
    """Run every chunk (threads if ``n_jobs`` > 1) and merge the cells per point, (F, P, E)."""
    design = t.design
    chunks = chunk_blocks(layout, design.chunk_size)
    work = functools.partial(_run_chunk, t, model, inputs, layout)
    results: Iterable[list[PowerSums]]
    pool = None
    if design.n_jobs == 1 or len(chunks) == 1:
        results = map(work, chunks)
    else:
        pool = ThreadPoolExecutor(max_workers=design.n_jobs)
        results = pool.map(work, chunks)
    cells: list[PowerSums] = []
    P = t.geometry.auv_xyz.shape[0]
    total, done = P * design.n_samples, 0
    try:
        for blocks, res in zip(chunks, results, strict=True):  # in chunk order
            cells.extend(res)
            done += sum(layout[j].size for j in blocks)
            if progress is not None:
                progress(done, total)
    finally:
        if pool is not None:
            pool.shutdown()
    cell_point = np.concatenate([np.arange(b.p0, b.p1) for b in layout])
    return PowerSums.merge_cells(cells, cell_point, P)


def _trace(c: FloatArray) -> FloatArray:
    """Trace of (..., D, D), summed in component order."""
    tr = c[..., 0, 0]
    for i in range(1, c.shape[-1]):
        tr = tr + c[..., i, i]
    return tr


def _summarise(t: Trial, model: EstimatorModel, sums: PowerSums) -> TrialResult:
    """Moments of the errors, the bound, and their ratio with its standard error."""
    mom = error_moments(sums)
    bcov = model.bound(t)
    cov = mom.covariance
    E = cov.shape[1]
    eps2 = _trace(cov).mean(axis=-1)
    bnd = _trace(bcov).mean(axis=-1)
    se = np.sqrt(mom.point_error_variance.sum(axis=-1)) / E
    g = t.geometry
    return TrialResult(
        estimator=t.model,
        n_samples=t.design.n_samples,
        seed=t.design.seed,
        block_size=t.design.block_size,
        usv_xy=g.usv_xy,
        auv_xyz=g.auv_xyz,
        array=t.array,
        phase_noise=t.noise.phase,
        timing_noise=t.noise.timing,
        n_valid=mom.n_valid,
        bias=mom.bias,
        covariance=cov,
        bound_covariance=bcov,
        point_error_sq=eps2,
        bound=bnd,
        ratio=eps2 / bnd,
        ratio_std_error=se / bnd,
        n_failed=t.design.n_samples * E - mom.n_valid.sum(axis=-1),
        fourth_central_moment=mom.fourth_central_moment,
    )


def _relay(progress: Progress | None, base: int, total: int, done: int, _total: int) -> None:
    """Report one run's progress as part of several (offset ``base`` of ``total``)."""
    if progress is not None:
        progress(base + done, total)


def trials_by_formation_size(
    *,
    array: UsblArray,
    noise: MeasurementNoise,
    depth: float,
    horizontal_distance: ArrayLike,
    n_auv: tuple[int, ...],
    estimator: Estimator = "shared-offset",
    design: TrialDesign = _DESIGN,
    progress: Progress | None = None,
) -> dict[int, TrialResult]:
    """One :func:`run_trials` per formation size m (the runs of Fig. 7 of [1]).

    Rings at ``formation.optimal_azimuths(m)``, depth z [m], horizontal distances p [m], USV
    at the origin; by default the ``"shared-offset"`` estimator, whose bound is the paper's
    J_m^-1. Each m uses the same ``design`` (so the m curves share their random streams where
    their layouts coincide). ``progress(done, total)`` counts samples over all the runs. The
    paper's settings are :func:`usblkit.reproduce.fig7_trials`.

    Returns
    -------
    dict
        m -> :class:`TrialResult`.
    """
    p = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    sizes = [as_int("n_auv", m, 1) for m in n_auv]
    design.check_cost(auvs=sum(sizes) * p.size, estimator=estimator)  # all the runs together
    n = design.n_samples
    total = len(sizes) * p.size * n
    out: dict[int, TrialResult] = {}
    for i, m in enumerate(sizes):
        out[m] = run_trials(
            TrialGeometry.ring(p, depth, n_auv=m),
            array=array,
            noise=noise,
            estimator=estimator,
            design=design,
            progress=functools.partial(_relay, progress, i * p.size * n, total),
        )
    return out
