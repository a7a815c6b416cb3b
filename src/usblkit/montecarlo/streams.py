"""Random streams of a Monte Carlo run: block layout, one seeded stream per block, the draws.

The P points x n samples of a run are cut into blocks fixed by (P, n, ``block_size``) alone
(:func:`block_layout`); block j draws from
``Generator(PCG64(SeedSequence(seed).spawn(n_blocks)[j]))`` (:func:`block_generator`, built on
demand as ``SeedSequence(seed, spawn_key=(j,))``, the same child), first the phase noise
(2, m, k, s) in C order, then, if asked for, the range noise (m, k, s) (:func:`draw`). A chunk
of work is a run of whole blocks (:func:`chunk_blocks`), so a block's draws never depend on the
chunking or on the thread that runs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit import budget
from usblkit._types import FloatArray
from usblkit._validation import check_positive
from usblkit.montecarlo.geometry import as_int

__all__ = [
    "Block",
    "Draws",
    "TrialDesign",
    "block_generator",
    "block_layout",
    "chunk_blocks",
    "draw",
]


@dataclass(frozen=True)
class TrialDesign:
    """How a Monte Carlo run samples: sample count, random streams, work split, solver.

    Attributes
    ----------
    n_samples : int
        Samples per point, >= 2 (the paper: 500).
    seed : int
        >= 0, root of ``numpy.random.SeedSequence``.
    block_size : int
        Samples per random stream, >= 1. Part of the stream definition (changes the draws).
    chunk_size : int
        Target samples (point x sample pairs) per chunk of work, >= 1; rounded to whole
        blocks. Does not change the result.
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
    max_seconds : float or None
        Largest estimated time [s] of a run (:func:`usblkit.budget.montecarlo_cost`: samples x
        points x AUVs on a 2-core laptop) that :func:`~usblkit.montecarlo.run_trials` starts;
        above it the call is refused with a :class:`usblkit.budget.BudgetError` before any
        work. ``None``: no limit.
    """

    n_samples: int = 500
    seed: int = 0
    block_size: int = 16_384
    chunk_size: int = 1_000_000
    n_jobs: int = 1
    max_iter: int = 50
    tol: float = 1e-4
    max_seconds: float | None = budget.DEFAULT_LIMIT_S

    def __post_init__(self) -> None:
        lows = {"n_samples": 2, "seed": 0, "block_size": 1, "chunk_size": 1, "n_jobs": 1}
        lows["max_iter"] = 1
        for name, lo in lows.items():
            object.__setattr__(self, name, as_int(name, getattr(self, name), lo))
        object.__setattr__(self, "tol", float(check_positive("tol", self.tol)))
        object.__setattr__(self, "max_seconds", budget.check_limit("max_seconds", self.max_seconds))

    def check_cost(self, *, auvs: int, estimator: str) -> None:
        """Refuse runs over ``auvs`` AUV positions in all (points x AUVs) above
        :attr:`max_seconds` (:class:`usblkit.budget.BudgetError`, one line naming the estimate
        and the limit)."""
        cost = budget.montecarlo_cost(
            samples=self.n_samples, m_values=(int(auvs),), n_distances=1,
            estimator=estimator, knob=f"n_samples = {self.n_samples:.3g}",
        )  # fmt: skip
        budget.check(
            cost, limit=self.max_seconds,
            advice="lower n_samples or the points, or set TrialDesign(max_seconds=None) to run "
            "it anyway",
        )  # fmt: skip


@dataclass(frozen=True)
class Block:
    """Points [p0, p1) with ``samples`` samples each, drawn from one stream."""

    p0: int
    p1: int
    samples: int

    @property
    def n_points(self) -> int:
        """k = p1 - p0."""
        return self.p1 - self.p0

    @property
    def size(self) -> int:
        """Point x sample pairs, k s."""
        return self.n_points * self.samples


@dataclass(frozen=True)
class Draws:
    """Standard normal draws of one block."""

    phase: FloatArray  #: (2, m, k, s): component (x, y), AUV, point, sample
    range: FloatArray | None  #: (m, k, s), or None when the estimator has no range noise


def block_layout(n_points: int, n_samples: int, block_size: int) -> tuple[Block, ...]:
    """The blocks of a run: whole points when n <= block, else parts of one point.

    ``block_size // n`` whole consecutive points per block when n <= ``block_size``; else each
    point split into runs of ``block_size`` samples (the last one shorter).
    """
    P, n, block = n_points, n_samples, block_size
    if n <= block:
        kp = block // n
        return tuple(Block(p, min(p + kp, P), n) for p in range(0, P, kp))
    sizes = [min(block, n - s0) for s0 in range(0, n, block)]
    return tuple(Block(p, p + 1, s) for p in range(P) for s in sizes)


def block_generator(seed: int, j: int) -> np.random.Generator:
    """The generator of block j: child j of ``SeedSequence(seed).spawn(n_blocks)``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(j,))))


def draw(rng: np.random.Generator, n_auv: int, block: Block, *, range_noise: bool) -> Draws:
    """Draw a block's phase noise, then (if ``range_noise``) its range noise."""
    shape = (n_auv, block.n_points, block.samples)
    phase = rng.standard_normal((2, *shape))
    return Draws(phase=phase, range=rng.standard_normal(shape) if range_noise else None)


def chunk_blocks(layout: tuple[Block, ...], chunk_size: int) -> list[range]:
    """Consecutive runs of whole blocks of about ``chunk_size`` samples (>= one block)."""
    per_chunk = max(1, chunk_size // layout[0].size)
    return [range(j, min(j + per_chunk, len(layout))) for j in range(0, len(layout), per_chunk)]
