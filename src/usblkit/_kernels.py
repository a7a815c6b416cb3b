r"""Compiled kernels: the Monte Carlo estimators and the route planner's clearance checks.

Planner: :func:`leg_distances` (the exact minimum distance from points to Dubins legs, behind
``planning.leg_clearance``) and :func:`shortest_clear_words` (per leg, the shortest Dubins word
clear of every circle, behind ``planning.leg_lengths`` in avoid mode) are the planner's only
implementation of its clearance checks. Why compiled: in NumPy a leg's checks are ~30 array
operations per word and segment kind, on the legs still pending after each shorter word, so a
plan made thousands of calls on arrays of a few hundred elements (call overhead, not
arithmetic: the §4.1 avoid plan took 44 ms CPU, 25 ms with this loop, docs/performance.md).
The NumPy version is a test oracle (``tests/oracles/planning_clearance.py``); the loop follows
its order of operations (tests/test_planning_compiled.py: the same words and routes).

Monte Carlo: pure functions of (setup arrays, noise draws) -> estimates.

The estimators of :mod:`usblkit.montecarlo` (§4.2 of [1]) as fused loops compiled by Numba
(:mod:`usblkit._compiled`, imported on the first call so that ``import usblkit`` and the CLI's
start-up never pay for ``import numba``). Each function takes one block of standard normal
draws, as :func:`usblkit.montecarlo.run_trials` draws them (``(2, m, k, s)``: component x/y,
AUV, point, sample), and the per-point geometry, and returns either the errors and their
validity or the per-(estimate, point) power sums that the Monte Carlo statistics merge.

These are the Monte Carlo's only implementation of its estimators. Why compiled: whole-array
NumPy code makes ~20 passes over block-sized arrays per Gauss-Newton iteration and iterates
whole groups until their slowest sample converges; the compiled ``"shared-offset"`` kernel
iterates each sample only until it converges (the compaction of unconverged samples, with no
gather) and keeps every intermediate in registers. The kernels release the GIL
(``nogil=True``), so ``run_trials(n_jobs=2)`` and threaded sweeps scale. Numba is a dependency
of usblkit (imported on the first call, never at start-up).

Exactness: the arithmetic is NumPy's (no ``fastmath``, no FMA) and the sums over samples use
NumPy's pairwise summation, so whole-array NumPy versions written in the same order of
operations (the test oracles, ``tests/oracles/montecarlo_numpy.py``) give the same bits
(``tests/test_kernels.py``).

Geometry arrays are ``(m, P)`` float64, C-contiguous, indexed at points ``p0 .. p0 + k - 1``
(``p0`` = the block's first point), so a run passes its whole setup without copies:

``gx, gy``  true direction cosines q/S of each AUV; ``qx, qy`` true horizontal offsets AUV -
USV [m]; ``z`` depths [m]; ``S`` slant ranges [m]; ``jxx, jxy, jyy`` per-AUV Fisher
information in units of K²/sigma² [1/m²]; ``ixx, ixy, iyy`` (P,) the inverse of their sum
[m²]; ``tol2`` (P,) the squared Gauss-Newton step tolerance [m²].
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from usblkit._types import FloatArray

#: Estimator codes of the per-AUV kernels.
KNOWN_DEPTH, RANGE = 0, 1

_MODULE: ModuleType | None = None


def loaded() -> bool:
    """Whether the compiled kernels are already loaded in this process (then they cost nothing
    more to use, whatever the size of the work)."""
    return _MODULE is not None


def _jit() -> ModuleType:
    """The compiled module, imported (and its cache loaded or compiled) on first use."""
    global _MODULE
    if _MODULE is None:
        from usblkit import _compiled

        _MODULE = _compiled
    return _MODULE


def _block_shape(W: FloatArray) -> tuple[int, int, int]:
    if W.ndim != 4 or W.shape[0] != 2 or W.dtype != np.float64 or not W.flags.c_contiguous:
        raise ValueError(
            f"noise must be a C-contiguous float64 array (2, m, k, s); got {W.dtype} {W.shape}"
        )
    return W.shape[1], W.shape[2], W.shape[3]


@dataclass(frozen=True)
class PerAuvBlock:
    r"""One block of draws of the per-AUV estimators and what they read.

    ``estimator`` ``KNOWN_DEPTH``: :math:`(x, y) = z(a, b)/\sqrt{1 - a^2 - b^2}` (SPEC §2), a
    sample with :math:`a^2 + b^2 \ge 1` invalid; ``RANGE``: :math:`x = \hat S a,\ y = \hat S b`
    (Eqs. (10)-(11) of [1]) with :math:`\hat S = S + \sigma_S w_S`. ``a = g_x + \sigma_a w``,
    :math:`\sigma_a = \sigma/K` [-].

    Attributes
    ----------
    noise : ndarray, shape (2, m, k, s)
        Standard normal phase draws.
    range_noise : ndarray, shape (m, k, s), optional
        Standard normal range draws (``RANGE`` with sigma_S > 0).
    estimator : int
        ``KNOWN_DEPTH`` or ``RANGE``.
    sigma_a, sigma_S : float
        Phase noise in direction-cosine units [-], slant-range noise [m].
    geometry : dict
        ``gx, gy, qx, qy, z, S`` (m, P), see the module docstring.
    p0 : int
        Index of the block's first point in the geometry arrays.
    """

    noise: FloatArray
    range_noise: FloatArray | None
    estimator: int
    sigma_a: float
    sigma_S: float
    geometry: Mapping[str, FloatArray]
    p0: int = 0

    def args(self) -> tuple[Any, ...]:
        """The leading arguments of the compiled per-AUV kernels (all but the outputs)."""
        g, w = self.geometry, self.noise
        ws = w[0] if self.range_noise is None else self.range_noise
        return (
            w, ws, self.range_noise is not None, self.estimator, self.sigma_a, self.sigma_S,
            g["gx"], g["gy"], g["qx"], g["qy"], g["z"], g["S"], self.p0,
        )  # fmt: skip


def per_auv_sums(block: PerAuvBlock) -> FloatArray:
    """Power sums (9, m, k) of the per-AUV estimators over one block of draws.

    Returns
    -------
    ndarray, shape (9, m, k)
        Per (AUV, point): count of valid samples, sum e_x, sum e_y, sum e_x², sum e_x e_y,
        sum e_y², sum r e_x, sum r e_y, sum r² (r = |e|², errors in m).
    """
    m, k, _ = _block_shape(block.noise)
    out = np.empty((9, m, k))
    _jit().per_auv_sums(*block.args(), out)
    return out


def per_auv_errors(block: PerAuvBlock) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Errors e_x, e_y (m, k, s) [m] and validity (m, k, s) of the per-AUV estimators.

    The same estimators as :func:`per_auv_sums`; invalid samples (known depth, direction at or
    above the horizon) hold zero errors.
    """
    m, k, s = _block_shape(block.noise)
    ex, ey = np.empty((m, k, s)), np.empty((m, k, s))
    _jit().per_auv_errors(*block.args(), ex, ey)
    g, p0 = block.geometry, block.p0
    if block.estimator == KNOWN_DEPTH:
        a = block.noise * block.sigma_a + np.stack([g["gx"], g["gy"]])[:, :, p0 : p0 + k, None]
        valid = a[0] * a[0] + a[1] * a[1] < 1.0
    else:
        valid = np.ones((m, k, s), dtype=bool)
    return ex, ey, valid


@dataclass(frozen=True)
class SharedOffsetBlock:
    r"""One block of draws of the shared-offset ML estimator and what it reads.

    Chord Gauss-Newton (Fisher scoring with the information fixed at the nominal geometry,
    :math:`\delta \leftarrow \delta + A_0^{-1}\sum_k H_k^T r_k`, :math:`H_k = (I - g g^T)/S`),
    started at the information-weighted mean of the per-AUV known-depth estimates, each sample
    iterated until its step is within ``sqrt(tol2)`` (valid) or for ``max_iter`` steps
    (invalid); see :mod:`usblkit.montecarlo`.

    Attributes
    ----------
    noise : ndarray, shape (2, m, k, s)
        Standard normal phase draws.
    sigma_a : float
        Phase noise in direction-cosine units [-].
    geometry : dict
        ``gx, gy, qx, qy, z, jxx, jxy, jyy`` (m, P) and ``ixx, ixy, iyy, tol2`` (P,).
    max_iter : int
        Gauss-Newton iterations, >= 1.
    p0 : int
        Index of the block's first point in the geometry arrays.
    """

    noise: FloatArray
    sigma_a: float
    geometry: Mapping[str, FloatArray]
    max_iter: int
    p0: int = 0

    def args(self) -> tuple[Any, ...]:
        """The leading arguments of the compiled shared-offset kernels (all but the outputs)."""
        g = self.geometry
        return (
            self.noise, float(self.sigma_a), g["gx"], g["gy"], g["qx"], g["qy"], g["z"],
            g["jxx"], g["jxy"], g["jyy"], g["ixx"], g["ixy"], g["iyy"], g["tol2"],
            int(self.max_iter), self.p0,
        )  # fmt: skip


def shared_offset_sums(block: SharedOffsetBlock) -> FloatArray:
    """Power sums (9, 1, k) of the shared-offset ML estimates over one block of draws.

    Returns
    -------
    ndarray, shape (9, 1, k)
        The power sums of :func:`per_auv_sums` for the one estimate per sample.
    """
    _, k, _ = _block_shape(block.noise)
    out = np.empty((9, 1, k))
    _jit().shared_offset_sums(*block.args(), out)
    return out


def shared_offset_errors(block: SharedOffsetBlock) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Offsets e_x, e_y (k, s) [m] (the errors: the true offset is 0) and convergence (k, s).

    The estimator of :func:`shared_offset_sums`; unconverged samples hold their last iterate.
    """
    _, k, s = _block_shape(block.noise)
    dx, dy = np.empty((k, s)), np.empty((k, s))
    ok = np.empty((k, s), dtype=np.bool_)
    _jit().shared_offset_block(*block.args(), dx, dy, ok)
    return dx, dy, ok


def error_sums(errors: FloatArray, valid: np.ndarray) -> FloatArray:
    """Power sums (F, E, k) of errors (D, E, k, s) [m] over the valid samples (E, k, s).

    The fields of ``usblkit.montecarlo.statistics.field_names(D)``: count, sum e_i,
    sum e_i e_j (i <= j), sum r e_i, sum r² (r = |e|²); F = 2 + 2 D + D (D + 1) / 2.
    """
    X = np.ascontiguousarray(errors, dtype=np.float64)
    if X.ndim != 4 or not 1 <= X.shape[0] <= 3:
        raise ValueError(f"errors must have shape (D, E, k, s) with D <= 3; got {X.shape}")
    ok = np.ascontiguousarray(np.broadcast_to(valid, X.shape[1:]), dtype=np.bool_)
    D, E, k, _ = X.shape
    out = np.empty((2 + 2 * D + D * (D + 1) // 2, E, k))
    _jit().error_sums(X, ok, out)
    return out


def compile_all(on_compile: Callable[[], None] | None = None) -> float:
    """Load (or compile, on the first run after install) every kernel; returns seconds taken.

    ``on_compile`` is called once, when Numba starts compiling a kernel that its cache does
    not hold (Numba's ``numba:compile`` event, which a cache hit never sends): a caller can say
    "compiling" exactly when it happens, not when loading is merely slow.
    """
    t0 = time.perf_counter()
    if on_compile is not None:
        import numba.core.event as ev

        notify = on_compile

        class _FirstCompile(ev.Listener):
            called = False

            def on_start(self, event: ev.Event) -> None:
                if not self.called:
                    self.called = True
                    notify()

            def on_end(self, event: ev.Event) -> None:
                pass

        with ev.install_listener("numba:compile", _FirstCompile()):
            _compile_each()
    else:
        _compile_each()
    return time.perf_counter() - t0


def _compile_each() -> None:
    m, P, s = 2, 2, 8
    W = np.zeros((2, m, P, s))
    one: FloatArray = np.full((m, P), 0.5)
    names = ("gx", "gy", "qx", "qy", "z", "S", "jxx", "jxy", "jyy")
    geo: dict[str, FloatArray] = {key: one for key in names}
    geo |= {key: np.ones(P) for key in ("ixx", "ixy", "iyy", "tol2")}
    for est in (KNOWN_DEPTH, RANGE):
        block = PerAuvBlock(W, None, estimator=est, sigma_a=0.1, sigma_S=0.0, geometry=geo)
        per_auv_sums(block)
        per_auv_errors(block)
    shared = SharedOffsetBlock(W, sigma_a=0.1, geometry=geo, max_iter=2)
    shared_offset_sums(shared)
    shared_offset_errors(shared)
    error_sums(np.zeros((3, m, P, s)), np.ones((m, P, s), dtype=bool))
    ends = np.zeros((1, 3))
    turns = np.zeros((6, 3), dtype=np.int8)
    leg_distances(ends, turns[:1], np.ones((1, 3)), rho=1.0, centres=np.ones((1, 2)))
    shortest_clear_words(
        ends, ends + 1.0, np.ones((1, 6, 3)), np.ones((1, 6)), np.ones((1, 2)), np.ones(1),
        turns, rho=1.0, tolerance=0.0,
    )  # fmt: skip
    z = np.array([0.0, 10.0, 20.0])
    water = (z, np.array([1500.0, 1490.0, 1495.0]), np.array([-1.0, 0.5]), True, False)
    ray = (np.full(1, 1500.0), np.full(1, 0.8), np.full(1, 0.6), np.zeros(1))
    ray_delays(water, ray, np.full(1, 5.0), np.full(1, 15.0), np.full(1, np.inf))
    for full in (True, False):
        ray_bounds(water, ray, np.full(1, 5.0), np.full(1, 15.0), full=full)
        ray_segments(water, ray, np.full(1, 5.0), np.full(1, 15.0), full=full)
    for which in (0, 1, 2):
        direct_sums(water[:3], ray[:3], 5.0, 15.0, 0.0, which=which)
    max_speeds(water[:2], 5.0, 15.0, 0.0)
    grid = ray_grid(water[:3], 0.0, np.array([1500.5, 1520.0, 1600.0]))
    pair = (np.full(2, 5.0), np.full(2, 15.0), np.full(2, 1500.0))
    grid_tables(water, 0.0, grid, pair, np.zeros(2, dtype=np.int64), 1e-9, 4)
    grid_times(water, 0.0, grid, pair, np.array([-1, 1]), 1e-9)
    tables = grid_tables(water, 0.0, grid, pair, np.zeros(2, dtype=np.int64), 1e-9, 4)
    fam = (np.ones((2, 3, 2)), np.ones(2, dtype=np.int64), np.ones(2, dtype=np.int64))
    lead_cells(water, 0.0, grid, (*pair, np.zeros(2, dtype=np.int64)), 1e-9,
               (*tables, np.full((2, 4), 0.5), np.zeros((2, 4), dtype=bool)), fam,
               np.ones(2, dtype=bool), np.zeros(2, dtype=np.int64), np.ones(2),
               np.ones(2))  # fmt: skip


def _floats(a: Any, *shape: int) -> FloatArray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(shape)


def leg_distances(
    starts: FloatArray, turns: Any, segments: FloatArray, *, rho: float, centres: FloatArray
) -> FloatArray:
    """Minimum distance (n, m) [m] from each circle centre to each Dubins leg.

    ``starts`` (n, 3) leg start poses [m, m, rad]; ``turns`` (n, 3) int8 turn sign of each
    segment (+1 left, 0 straight, -1 right); ``segments`` (n, 3) segment lengths [m];
    ``rho`` the turning radius [m]; ``centres`` (m, 2) [m].
    """
    n = np.shape(starts)[0]
    ctr = _floats(centres, -1, 2)
    out = np.empty((n, ctr.shape[0]))
    _jit().leg_distances(
        _floats(starts, n, 3), np.ascontiguousarray(turns, dtype=np.int8).reshape(n, 3),
        _floats(segments, n, 3), float(rho), ctr[:, 0].copy(), ctr[:, 1].copy(), out,
    )  # fmt: skip
    return out


def shortest_clear_words(
    A: FloatArray,
    B: FloatArray,
    segs: FloatArray,
    totals: FloatArray,
    centres: FloatArray,
    radii: FloatArray,
    turns: Any,
    *,
    rho: float,
    tolerance: float,
) -> tuple[FloatArray, Any]:
    """Per leg A -> B, the shortest Dubins word clear of every circle, and its length.

    ``A``, ``B`` (n, 3) leg ends [m, m, rad]; ``segs`` (n, 6, 3) and ``totals`` (n, 6) segment
    and word lengths [m] (+inf: not a candidate); ``centres`` (m, 2), ``radii`` (m,) [m];
    ``turns`` (6, 3) int8 turn signs of the words. Words are tried shortest first (stable); a
    circle is checked exactly only when the leg passes its ellipse test; a word is clear when
    every clearance is >= -``tolerance`` [m]. Returns (length [m], word index) per leg, +inf
    and -1 where none is clear.
    """
    n = np.shape(A)[0]
    cost = np.empty(n)
    word = np.empty(n, dtype=np.int8)
    _jit().shortest_clear_words(
        _floats(A, n, 3), _floats(B, n, 3), _floats(segs, n, 6, 3), _floats(totals, n, 6),
        _floats(centres, -1, 2), _floats(radii, -1),
        np.ascontiguousarray(turns, dtype=np.int8).reshape(6, 3), float(rho), float(tolerance),
        cost, word,
    )  # fmt: skip
    return cost, word


def _own(a: Any, *shape: int) -> FloatArray:
    """A C-contiguous, writeable float64 copy (a broadcast view or a read-only array would be
    another type to Numba: another compilation)."""
    return np.array(a, dtype=np.float64, order="C").reshape(shape)


def _ray_args(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    rays: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[tuple[Any, ...], tuple[Any, ...], int]:
    """The node arrays (z, c, g), the rays' arrays (c0, cos0, sin0, offset) as the compiled
    ray kernels take them, and the number of rays."""
    z, c, g = (_own(a, -1) for a in water[:3])
    c0, cos0, sin0, off = (_own(a, -1) for a in rays)
    return (z, c, g), (c0, cos0, sin0, off), c0.shape[0]


def ray_delays(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    rays: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    z_lo: FloatArray,
    z_hi: FloatArray,
    need: FloatArray,
) -> FloatArray:
    """Lower bounds [s] of the vertical delays tau = t - xi x of rays (c0, cos0, sin0,
    offset) (M,) above z_lo and below z_hi (M,) to their bounds, (2, M): each summed layer by
    layer only until it reaches need [s] (+inf where that side is open)
    (``usblkit._compiled.ray_delays``)."""
    nodes, ray, M = _ray_args(water, rays)
    out = np.empty((2, M))
    _jit().ray_delays(*nodes, bool(water[3]), bool(water[4]), *ray, _own(z_lo, M),
                      _own(z_hi, M), _own(need, M), out)  # fmt: skip
    return out


def ray_bounds(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    rays: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    z_lo: FloatArray,
    z_hi: FloatArray,
    *,
    full: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, Any, FloatArray]:
    """The path sums P, Q, R (5, M) of rays between z_lo <= z_hi and their bounds.

    ``water`` (node depths [m], speeds [m/s], gradients [1/s], the top reflects, the bottom
    reflects); ``rays`` (c0 [m/s], cos theta0, sin theta0, speed offset [m/s]), (M,) each.
    Rows of P, Q, R: x [m], t [s], dx/dxi [m²/s], dx/dc0 [s], dt/dc0 [s²/m] (t and the offset
    slopes only if ``full``, else 0). Returns P, Q, R, the kinds (2, M) int8 of the upper and
    lower bound (0 open, 1 turning point, 2 reflection) and their depths (2, M) [m].
    """
    nodes, ray, M = _ray_args(water, rays)
    P, Q, R = np.empty((5, M)), np.empty((5, M)), np.empty((5, M))
    kinds = np.empty((2, M), dtype=np.int8)
    depths = np.empty((2, M))
    _jit().ray_bounds(
        *nodes, bool(water[3]), bool(water[4]), *ray, _own(z_lo, M), _own(z_hi, M),
        bool(full), P, Q, R, kinds, depths,
    )  # fmt: skip
    return P, Q, R, kinds, depths


def ray_segments(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    rays: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    za: FloatArray,
    zb: FloatArray,
    *,
    full: bool,
) -> FloatArray:
    """The sums (5, M) of rays over [za, zb] (no turning point inside; 0 where zb <= za), the
    rows and arguments of :func:`ray_bounds`."""
    nodes, ray, M = _ray_args(water, rays)
    out = np.empty((5, M))
    _jit().ray_segments(*nodes, *ray, _own(za, M), _own(zb, M), bool(full), out)
    return out


def direct_sums(
    profile: tuple[FloatArray, FloatArray, FloatArray],
    ray: tuple[Any, Any, Any],
    z_lo: Any,
    z_hi: Any,
    offset: Any,
    *,
    which: int,
) -> tuple[FloatArray, FloatArray]:
    """Layer sums of direct rays over [z_lo, z_hi], broadcast over every argument.

    ``profile`` (node depths [m], speeds [m/s], gradients [1/s]); ``ray`` (c0 [m/s], cos
    theta0, sin theta0); ``offset`` [m/s] added to the speeds. ``which`` 0: (x [m], dx/dxi
    [m²/s]); 1: (t [s], 0); 2: (dx/dc0 [s], dt/dc0 [s²/m]).
    """
    z, c, g = (_table(a) for a in profile)
    vals = [np.asarray(a, dtype=np.float64) for a in (*ray, z_lo, z_hi, offset)]
    shape = np.broadcast_shapes(*(v.shape for v in vals))
    n = int(np.prod(shape))
    if n == 1:  # one ray (a mission's fix): its six inputs as rows of one new array
        c0, cos0, sin0, lo, hi, off = np.array([v.reshape(-1) for v in vals])
    else:
        c0, cos0, sin0, lo, hi, off = (_flat(v, shape, n) for v in vals)
    out = np.empty((2, n))
    _jit().direct_sums(z, c, g, lo, hi, off, c0, cos0, sin0, int(which), out)
    return out[0].reshape(shape), out[1].reshape(shape)


def _table(a: Any) -> FloatArray:
    """A profile's table array as the kernels take it: ``a`` itself if it is a 1-d float64
    array of its own (not a view) that may be written, else a copy (:func:`_own`)."""
    if type(a) is np.ndarray and a.base is None and a.dtype == np.float64 and a.ndim == 1:
        if a.flags.writeable:
            return a
    return _own(a, -1)


def _flat(v: np.ndarray, shape: tuple[int, ...], n: int) -> FloatArray:
    """``v`` broadcast to ``shape`` as a new flat C-contiguous float64 array of n entries."""
    if v.ndim == 0:
        return np.full(n, float(v))
    if v.shape == shape:
        return np.array(v, dtype=np.float64, order="C").reshape(n)
    return np.array(np.broadcast_to(v, shape), dtype=np.float64, order="C").reshape(n)


def max_speeds(
    profile: tuple[FloatArray, FloatArray], z_lo: Any, z_hi: Any, offset: Any
) -> FloatArray:
    """max c over [z_lo, z_hi] + offset [m/s] (profile: node depths [m], speeds [m/s])."""
    args = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (z_lo, z_hi, offset)))
    lo, hi, off = (_own(a, -1) for a in args)
    out = np.empty(lo.size)
    _jit().max_speeds(_own(profile[0], -1), _own(profile[1], -1), lo, hi, off, out)
    return out.reshape(args[0].shape)


def ray_grid(
    water: tuple[FloatArray, FloatArray, FloatArray], offset: float, cv: FloatArray
) -> tuple[Any, ...]:
    """Running sums of the grid rays ``cv`` (the speeds [m/s] where they are horizontal,
    ascending) over the nodes of ``water`` (depths [m], speeds [m/s], gradients [1/s]) with
    ``offset`` [m/s] added to the speeds: (cv, S (n, K), cum (3, n, K) of x [m], dx/dxi
    [m²/s] and t [s], nd (n + 1, K), nu (n, K), TD and TU (3, n, K): the sums from each
    node down and up to the ray's bound), the arguments of :func:`grid_tables`
    (``usblkit._compiled.grid_nodes``)."""
    z, c, g = (_own(a, -1) for a in water)
    cv = _own(cv, -1)
    n, K = z.shape[0], cv.shape[0]
    S, cum = np.empty((n, K)), np.empty((3, n, K))
    nd, nu = np.empty((n + 1, K), dtype=np.int64), np.empty((n, K), dtype=np.int64)
    TD, TU = np.empty((3, n, K)), np.empty((3, n, K))
    _jit().grid_nodes(z, c, g, float(offset), cv, S, cum, nd, nu, TD, TU)
    return cv, S, cum, nd, nu, TD, TU


def _grid_args(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    offset: float,
    grid: tuple[Any, ...],
    pairs: tuple[Any, ...],
) -> tuple[Any, ...]:
    """The leading arguments of the compiled grid kernels: the water, the offset, the grid's
    arrays and the pairs' z_lo, z_hi, c_star (M,)."""
    z, c, g = (_own(a, -1) for a in water[:3])
    z_lo, z_hi, c_star = (_own(a, -1) for a in pairs[:3])
    return (z, c, g, bool(water[3]), bool(water[4]), float(offset), *grid, z_lo, z_hi, c_star)


def grid_tables(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    offset: float,
    grid: tuple[Any, ...],
    pairs: tuple[FloatArray, FloatArray, FloatArray],
    k0: Any,
    edge: float,
    width: int,
    reach: Any = None,
    window: tuple[Any, Any] | None = None,
) -> tuple[FloatArray, FloatArray, Any]:
    """x [m] and dx/dxi [m²/s] of P, Q, R, (3, M, width) each, and the bounds' kinds (2, M,
    width) int8 of the depth pairs (z_lo, z_hi, c_star) (M,) on their tables: entry 0 the
    ray of grazing angle ``edge`` [rad] where the speed is c_star (exact), entries 1.. the
    rays of ``grid`` (:func:`ray_grid`) from index k0[i] on (their speeds above c_star);
    NaN past the grid. ``reach`` (M,): each pair's largest distance [m] (None: no limit); P
    and R are NaN (bounds open) on the entries before the last whose x_Q exceeds it.
    ``window`` (xi_lo, xi_hi) (M,) [s/m] (None: every entry): only the cells whose ray
    parameters meet [xi_lo, xi_hi] are evaluated, every other entry is NaN (bounds open)."""
    M = np.shape(pairs[0])[0]
    lo, hi = (np.full(M, -np.inf), np.full(M, np.inf)) if window is None else window
    X3, D3 = np.empty((3, M, width)), np.empty((3, M, width))
    kinds = np.empty((2, M, width), dtype=np.int8)
    _jit().grid_tables(
        *_grid_args(water, offset, grid, pairs),
        np.ascontiguousarray(k0, dtype=np.int64).reshape(M), float(edge),
        np.full(M, np.inf) if reach is None else _own(reach, M), _own(lo, M), _own(hi, M),
        X3, D3, kinds,
    )  # fmt: skip
    return X3, D3, kinds


def grid_times(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    offset: float,
    grid: tuple[Any, ...],
    pairs: tuple[FloatArray, FloatArray, FloatArray],
    k: Any,
    edge: float,
) -> FloatArray:
    """Travel times [s] over P, Q, R, (3, M), of one table entry per depth pair (z_lo, z_hi,
    c_star) (M,): the grid ray k[i] of ``grid``, or where k[i] < 0 the grazing ray at
    ``edge`` [rad] of :func:`grid_tables`."""
    M = np.shape(pairs[0])[0]
    T3 = np.empty((3, M))
    _jit().grid_times(
        *_grid_args(water, offset, grid, pairs),
        np.ascontiguousarray(k, dtype=np.int64).reshape(M), float(edge), T3,
    )  # fmt: skip
    return T3


def lead_cells(
    water: tuple[FloatArray, FloatArray, FloatArray, bool, bool],
    offset: float,
    grid: tuple[Any, ...],
    pairs: tuple[FloatArray, FloatArray, FloatArray, Any],
    edge: float,
    tables: tuple[FloatArray, FloatArray, Any, FloatArray, Any],
    families: tuple[FloatArray, Any, Any],
    above: Any,
    pair: Any,
    X: FloatArray,
    T_first: FloatArray,
) -> tuple[Any, Any]:
    """Per query (its pair index ``pair``, distance X [m]): whether a turned or reflected ray
    might arrive before T_first [s] and before every other such ray, and the table cells
    where it might, (3, n) int64 rows (query, family, cell) (``usblkit._compiled.lead_cells``).
    ``pairs`` (z_lo, z_hi, c_star, k0) and ``tables`` (X3, D3, kinds, phi, cut) as
    :func:`grid_tables` makes them; ``families`` (coefficients (F, 3, 2), numbers of lower and
    upper bounds (F,)); ``above`` per pair: the source is above the receiver."""
    M = np.shape(pairs[0])[0]
    X3, D3, kinds, phi, cut = tables
    co, n_lower, n_upper = families
    Q = np.shape(X)[0]
    out = np.empty(Q, dtype=np.bool_)
    args = (
        *_grid_args(water, offset, grid, pairs),
        np.ascontiguousarray(pairs[3], dtype=np.int64).reshape(M), float(edge), X3,
        D3, np.ascontiguousarray(kinds, dtype=np.int8), _own(phi, *phi.shape),
        np.ascontiguousarray(cut, dtype=np.bool_), _own(co, *co.shape),
        np.ascontiguousarray(n_lower, dtype=np.int64),
        np.ascontiguousarray(n_upper, dtype=np.int64),
        np.ascontiguousarray(above, dtype=np.bool_), np.ascontiguousarray(pair, dtype=np.int64),
        _own(X, Q), _own(T_first, Q), out,
    )  # fmt: skip
    cells = np.empty((3, 4 * Q + 64), dtype=np.int64)
    n = int(_jit().lead_cells(*args, cells))
    if n > cells.shape[1]:  # more cells than the first guess: again, with room for all
        cells = np.empty((3, n), dtype=np.int64)
        n = int(_jit().lead_cells(*args, cells))
    return out, cells[:, :n]
