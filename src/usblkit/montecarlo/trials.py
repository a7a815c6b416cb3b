"""The Monte Carlo driver: :func:`run_trials` as a pipeline of named stages.

validate (:class:`TrialRun`) -> nominal geometry and kernel inputs -> per block: draw
(:mod:`~usblkit.montecarlo.streams`), estimate (the kernel of
:data:`~usblkit.montecarlo.estimators.ESTIMATOR_MODELS`), reduce to power sums
(:mod:`~usblkit.montecarlo.statistics`) -> merge per point in block order -> moments, bound
and :class:`~usblkit.montecarlo.result.TrialResult`. Threads run whole chunks of blocks;
results are merged in block order, so the numbers do not depend on ``chunk_size`` or
``n_jobs``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from usblkit import _kernels
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import check_nonnegative, check_positive
from usblkit.montecarlo.bounds import bound_covariance, check_estimator
from usblkit.montecarlo.compiled import flat_geometry
from usblkit.montecarlo.estimators import ESTIMATOR_MODELS, EstimatorModel, KernelInputs
from usblkit.montecarlo.geometry import as_int, nominal_geometry, resolve_geometry
from usblkit.montecarlo.result import TrialResult
from usblkit.montecarlo.statistics import PowerSums, cell_sums, error_moments
from usblkit.montecarlo.streams import Block, block_generator, block_layout, chunk_blocks, draw
from usblkit.usbl import UsblArray
from usblkit.vocab import ENGINES, Engine, Estimator, check_choice

__all__ = [
    "COMPILED_MIN_WORK",
    "TrialRun",
    "run_trials",
    "trials_by_formation_size",
    "use_compiled",
]

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class TrialRun:
    """The validated settings and geometry of one run (SI)."""

    estimator: Estimator
    frequency: float  #: f [Hz]
    spacing: float  #: d [m]
    sound_speed: float  #: c [m/s]
    wavenumber_spacing: float  #: K = 2 pi f d / c [rad]
    phase_noise: float  #: sigma [rad]
    timing_noise: float  #: sigma_t [s]
    n_samples: int
    seed: int
    chunk_size: int
    block_size: int
    n_jobs: int
    max_iter: int
    tol: float
    auv_xyz: FloatArray  #: (P, m, 3) [m]
    usv_xy: FloatArray  #: (P, 2) [m]
    compiled: bool = False  #: run the blocks with the model's compiled twin (same numbers)

    @property
    def model(self) -> EstimatorModel:
        """The estimator's kernel and bound."""
        return ESTIMATOR_MODELS[self.estimator]

    @property
    def range_noise(self) -> float:
        """sigma_S = c sigma_t / 2 [m]."""
        return self.sound_speed * self.timing_noise / 2.0


def run_trials(
    horizontal_distance: ArrayLike | None = None,
    depth: ArrayLike | None = None,
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    estimator: Estimator = "known-depth",
    n_auv: int | None = None,
    azimuths: ArrayLike | None = None,
    auv_xyz: ArrayLike | None = None,
    usv_xy: ArrayLike | None = None,
    timing_noise: float = 0.0,
    n_samples: int = 500,
    seed: int = 0,
    chunk_size: int = 1_000_000,
    block_size: int = 16_384,
    n_jobs: int = 1,
    max_iter: int = 50,
    tol: float = 1e-4,
    progress: Progress | None = None,
    engine: Engine = "auto",
) -> TrialResult:
    # Over 80 lines only by its numpydoc of 20 parameters; the body is the 5-stage pipeline.
    r"""Monte Carlo of a USBL estimator over a batch of geometries, next to its CRLB.

    Geometry: either rings (``horizontal_distance``, ``depth``, ``n_auv`` or ``azimuths``:
    :func:`ring_geometry`, USV at the origin, as in §4.2 of [1]) or explicit ``auv_xyz``
    (with optional ``usv_xy``). Each sample draws independent phase noise N(0, sigma²) on
    both phase differences of every AUV (and, for ``"range"``, slant-range noise
    N(0, (c sigma_t/2)²)), applies the estimator and accumulates the error statistics.

    Parameters
    ----------
    horizontal_distance : array_like, shape (P,) or scalar, optional
        p [m], >= 0 (ring geometry).
    depth : array_like, shape (P,) or scalar, optional
        z [m], > 0 (ring geometry).
    frequency, spacing, sound_speed : float
        f [Hz], d [m] (< c/(2f)), c [m/s]. Paper: 10e3, 0.04, 1500.
    phase_noise : float
        sigma of each phase difference [rad], > 0 (SPEC default 0.01).
    estimator : {"known-depth", "range", "shared-offset"}
        See the module docstring.
    n_auv : int, optional
        m >= 1 AUVs per ring at ``formation.optimal_azimuths(m)`` (default 1, or the number
        of ``azimuths``).
    azimuths : array_like, shape (m,), optional
        Ring azimuths [rad] instead of the optimal ones.
    auv_xyz : array_like, shape (m, 3) or (P, m, 3), optional
        Explicit AUV positions [m] (z > 0); excludes the ring arguments.
    usv_xy : array_like, shape (2,) or (P, 2), optional
        USV positions for ``auv_xyz`` [m]; default the origin.
    timing_noise : float
        sigma_t of the round-trip time [s], >= 0; used by ``"range"`` (sigma_S = c sigma_t/2).
    n_samples : int
        Samples per point, >= 2 (the paper: 500).
    seed : int
        >= 0, root of ``numpy.random.SeedSequence``.
    chunk_size : int
        Target samples (point x sample pairs) per chunk of work, >= 1; rounded to whole
        blocks. Does not change the result.
    block_size : int
        Samples per random stream, >= 1. Part of the stream definition (changes the draws).
    n_jobs : int
        Worker threads over chunks, >= 1. Does not change the result.
    max_iter : int
        Gauss-Newton iterations (``"shared-offset"``), >= 1.
    tol : float
        Gauss-Newton convergence, > 0, relative to the bound: a sample has converged when its
        offset step is <= ``tol * sqrt(trace J_m^-1)``. Samples not converged after
        ``max_iter`` steps are counted in ``n_failed``. The default 1e-4 leaves each estimate
        within ~1e-5 bound-widths of the exact ML (the iteration contracts ~10x per step): at
        the paper's settings epsilon_p² moves by < 1e-6 relative against ``tol=1e-12``, far
        below any Monte Carlo standard error.
    progress : callable, optional
        ``progress(done, total)`` in samples, called in the calling thread after each chunk.
    engine : {"auto", "numpy", "compiled"}
        The estimator kernels: NumPy's, or their compiled twins
        (:mod:`usblkit.montecarlo.compiled`: Numba loops fusing the estimate and the power
        sums, releasing the GIL, ~1.3-4x faster); ``"auto"`` takes the compiled ones when
        Numba is installed and the run has at least :data:`COMPILED_MIN_WORK` AUV-samples or
        they are already loaded in the process. Does not change the result (bitwise;
        ``tests/test_kernels.py``). The first compiled run after an install compiles the
        kernels (seconds, then cached on disk).

    Returns
    -------
    TrialResult
        See :mod:`usblkit.montecarlo.statistics` for the point error and its standard error.
    """
    run = _validate(
        engine=engine,
        estimator=estimator,
        frequency=frequency,
        spacing=spacing,
        sound_speed=sound_speed,
        phase_noise=phase_noise,
        timing_noise=timing_noise,
        n_samples=n_samples,
        seed=seed,
        chunk_size=chunk_size,
        block_size=block_size,
        n_jobs=n_jobs,
        max_iter=max_iter,
        tol=tol,
        geometry=functools.partial(
            resolve_geometry,
            horizontal_distance,
            depth,
            n_auv=n_auv,
            azimuths=azimuths,
            auv_xyz=auv_xyz,
            usv_xy=usv_xy,
        ),
    )
    inputs = _kernel_inputs(run)
    flat = flat_geometry(inputs.geometry, inputs.step_tol) if run.compiled else None
    layout = block_layout(run.auv_xyz.shape[0], run.n_samples, run.block_size)
    sums = _accumulate(run, inputs, layout, progress, flat)
    return _summarise(run, sums)


#: AUV-samples from which ``engine="auto"`` takes the compiled kernels (or any size once they
#: are loaded in the process): below, loading them (``import numba`` and the cached machine
#: code, ~0.3 s) costs more than it saves.
COMPILED_MIN_WORK = 1 << 22


def use_compiled(engine: str, work: int) -> bool:
    """Whether a run of ``work`` AUV-samples takes the compiled kernels (see ``run_trials``)."""
    check_choice("engine", engine, ENGINES)
    if engine == "auto":
        return (work >= COMPILED_MIN_WORK or _kernels.loaded()) and _kernels.available()
    return engine == "compiled"


def _validate(
    *,
    engine: Engine,
    estimator: Estimator,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    timing_noise: float,
    n_samples: int,
    seed: int,
    chunk_size: int,
    block_size: int,
    n_jobs: int,
    max_iter: int,
    tol: float,
    geometry: Callable[[], tuple[FloatArray, FloatArray]],
) -> TrialRun:
    """Check every setting, then build the geometry (``ValueError`` names the first bad one)."""
    check_choice("engine", engine, ENGINES)
    check_estimator(estimator)
    K = UsblArray(frequency, spacing, sound_speed).wavenumber_spacing
    sigma = float(check_positive("phase_noise", phase_noise, unit="rad"))
    sigma_t = float(check_nonnegative("timing_noise", timing_noise, unit="s"))
    ints = {
        "n_samples": as_int("n_samples", n_samples, 2),
        "seed": as_int("seed", seed, 0),
        "chunk_size": as_int("chunk_size", chunk_size, 1),
        "block_size": as_int("block_size", block_size, 1),
        "n_jobs": as_int("n_jobs", n_jobs, 1),
        "max_iter": as_int("max_iter", max_iter, 1),
    }
    tol_f = float(check_positive("tol", tol))
    xyz, usv = geometry()
    return TrialRun(
        estimator=estimator,
        frequency=float(frequency),
        spacing=float(spacing),
        sound_speed=float(sound_speed),
        wavenumber_spacing=K,
        phase_noise=sigma,
        timing_noise=sigma_t,
        tol=tol_f,
        auv_xyz=xyz,
        usv_xy=usv,
        compiled=use_compiled(engine, xyz.shape[0] * xyz.shape[1] * ints["n_samples"]),
        **ints,
    )


def _kernel_inputs(run: TrialRun) -> KernelInputs:
    """The nominal geometry of every point, the noise scales and the Gauss-Newton settings."""
    geometry, crlb_width = nominal_geometry(run.auv_xyz, run.usv_xy)
    sigma, K = run.phase_noise, run.wavenumber_spacing
    bound_scale = crlb_width * sigma / K  # sqrt(trace J_m^-1) [m]
    return KernelInputs(
        geometry=geometry,
        sigma_a=sigma / K,
        sigma_S=run.sound_speed * run.timing_noise / 2.0,
        max_iter=run.max_iter,
        step_tol=(run.tol * bound_scale)[:, None],
    )


def _run_block(
    run: TrialRun,
    inputs: KernelInputs,
    layout: tuple[Block, ...],
    flat: Mapping[str, FloatArray] | None,
    j: int,
) -> PowerSums:
    """Draw, estimate and reduce block j: power sums (9, E, k).

    With ``flat`` (the compiled path) the model's compiled twin fuses estimate and reduction.
    """
    blk = layout[j]
    model = run.model
    rng = block_generator(run.seed, j)
    with_range = model.range_noise and inputs.sigma_S > 0.0
    draws = draw(rng, inputs.geometry.n_auv, blk, range_noise=with_range)
    if flat is not None and model.compiled is not None:
        args = (inputs.sigma_a, inputs.sigma_S, inputs.max_iter)
        return PowerSums(model.compiled(flat, draws, blk.p0, *args))
    return cell_sums(model.kernel(inputs.points(blk.p0, blk.p1), draws))


def _run_chunk(
    run: TrialRun,
    inputs: KernelInputs,
    layout: tuple[Block, ...],
    flat: Mapping[str, FloatArray] | None,
    blocks: range,
) -> list[PowerSums]:
    """The power sums of a chunk's blocks, in block order (the unit of work of a thread)."""
    return [_run_block(run, inputs, layout, flat, j) for j in blocks]


def _accumulate(
    run: TrialRun,
    inputs: KernelInputs,
    layout: tuple[Block, ...],
    progress: Progress | None,
    flat: Mapping[str, FloatArray] | None = None,
) -> PowerSums:
    """Run every chunk (threads if ``n_jobs`` > 1) and merge the cells per point, (9, P, E)."""
    chunks = chunk_blocks(layout, run.chunk_size)
    work = functools.partial(_run_chunk, run, inputs, layout, flat)
    results: Iterable[list[PowerSums]]
    pool = None
    if run.n_jobs == 1 or len(chunks) == 1:
        results = map(work, chunks)
    else:
        pool = ThreadPoolExecutor(max_workers=run.n_jobs)
        results = pool.map(work, chunks)
    cells: list[PowerSums] = []
    total, done = run.auv_xyz.shape[0] * run.n_samples, 0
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
    return PowerSums.merge_cells(cells, cell_point, run.auv_xyz.shape[0])


def _summarise(run: TrialRun, sums: PowerSums) -> TrialResult:
    """Moments of the errors, the bound, and their ratio with its standard error."""
    mom = error_moments(sums)
    bcov = bound_covariance(
        run.auv_xyz,
        estimator=run.estimator,
        array=UsblArray(run.frequency, run.spacing, run.sound_speed),
        phase_noise=run.phase_noise,
        timing_noise=run.timing_noise,
        usv_xy=run.usv_xy,
    )
    cov = mom.covariance
    E = cov.shape[1]
    eps2 = (cov[..., 0, 0] + cov[..., 1, 1]).mean(axis=-1)
    bnd = (bcov[..., 0, 0] + bcov[..., 1, 1]).mean(axis=-1)
    se = np.sqrt(mom.point_error_variance.sum(axis=-1)) / E
    return TrialResult(
        estimator=run.estimator,
        n_samples=run.n_samples,
        seed=run.seed,
        block_size=run.block_size,
        usv_xy=run.usv_xy,
        auv_xyz=run.auv_xyz,
        frequency=run.frequency,
        spacing=run.spacing,
        sound_speed=run.sound_speed,
        phase_noise=run.phase_noise,
        timing_noise=run.timing_noise,
        n_valid=mom.n_valid,
        bias=mom.bias,
        covariance=cov,
        bound_covariance=bcov,
        point_error_sq=eps2,
        bound=bnd,
        ratio=eps2 / bnd,
        ratio_std_error=se / bnd,
        n_failed=run.n_samples * E - mom.n_valid.sum(axis=-1),
        fourth_central_moment=mom.fourth_central_moment,
    )


def _relay(progress: Progress | None, base: int, total: int, done: int, _total: int) -> None:
    """Report one run's progress as part of several (offset ``base`` of ``total``)."""
    if progress is not None:
        progress(base + done, total)


def trials_by_formation_size(
    *,
    frequency: float,
    spacing: float,
    sound_speed: float,
    phase_noise: float,
    depth: float,
    horizontal_distance: ArrayLike,
    n_auv: tuple[int, ...],
    estimator: Estimator = "shared-offset",
    n_samples: int = 500,
    seed: int = 0,
    n_jobs: int = 1,
    progress: Progress | None = None,
) -> dict[int, TrialResult]:
    """One :func:`run_trials` per formation size m (the runs of Fig. 7 of [1]).

    Rings at ``formation.optimal_azimuths(m)``, depth z, USV at the origin; by default the
    ``"shared-offset"`` estimator, whose bound is the paper's J_m^-1. Each m uses the same
    ``seed`` (so the m curves share their random streams where their layouts coincide).
    ``progress(done, total)`` counts samples over all the runs. The paper's settings are
    :func:`usblkit.reproduce.fig7_trials`.

    Returns
    -------
    dict
        m -> :class:`TrialResult`.
    """
    p = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    sizes = [as_int("n_auv", m, 1) for m in n_auv]
    total = len(sizes) * p.size * as_int("n_samples", n_samples, 2)
    out: dict[int, TrialResult] = {}
    for i, m in enumerate(sizes):
        out[m] = run_trials(
            p,
            depth,
            frequency=frequency,
            spacing=spacing,
            sound_speed=sound_speed,
            phase_noise=phase_noise,
            estimator=estimator,
            n_auv=m,
            n_samples=n_samples,
            seed=seed,
            n_jobs=n_jobs,
            progress=functools.partial(_relay, progress, i * p.size * n_samples, total),
        )
    return out
