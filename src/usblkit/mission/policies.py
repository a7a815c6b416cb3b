r"""Guidance policies beyond the paper's tours: station keeping and information seeking.

Both implement :class:`usblkit.mission.guidance.Guidance` and fly the USV as a Dubins car of
radius r_s (every leg is a :class:`usblkit.dubins.DubinsPath`, sampled into a
:class:`~usblkit.mission.guidance.Track`); both score USV positions with the *expected*
Fisher information of a fix (:class:`FixPredictor`):

.. math:: \bar J_k(u) = P_{fix,k}(u)\, H_k^\mathsf{T} R_k^{-1} H_k, \qquad
          P_{fix,k}(u) = \mathbb 1[S_k \le r_c]\; \Phi\!\big(EM(S_k) / \sigma_f\big),

H_k, R_k the measurement Jacobian and effective noise of Eqs. (13)-(15) of [1]
(:func:`usblkit.mission.usbl_measurement_model`, phase σ from the link budget's SNR when
``sigma_model = "snr"``), EM the echo margin (Eq. 1) and σ_f the log-normal fading [dB] of the
TDMA link (:class:`usblkit.mission.tdma.Tdma`), Φ the standard normal CDF.

* :class:`StationKeeper` (``guidance = "station"``): holds the formation-relative point u*
  maximising log det Σ_k J̄_k(u) (the paper's §3.3 criterion, the summed FIM, weighted by the
  fix probability so that a point beyond r_c is worth nothing); u* is found once per formation
  shape by a grid search refined by Nelder-Mead (:meth:`StationKeeper.optimum`). Each epoch the
  USV flies the shortest Dubins path to the point carried with the formation, then circles.
* :class:`InfoSeeker` (``guidance = "info"``): receding horizon. At each decision epoch
  (every ``decision_interval`` [s]) the candidates are the Dubins primitives "turn by θ at r_s,
  then straight" of length v·H (θ on ``n_headings`` values in [-π, π]); each is scored by the
  predicted trace of the AUVs' position covariances after the fixes of the next TDMA cycles
  along it,

  .. math:: c(\gamma) = \sum_k \operatorname{tr}\Big[\big((P^-_{k})^{-1}
            + \sum_j \bar J_k(\gamma(t_j))\big)^{-1}\Big]

  with P⁻_k the EKF's position covariance predicted over the horizon (the filter's current
  state, read through :class:`~usblkit.mission.guidance.Belief`) and t_j one fix per AUV per
  TDMA cycle. Ties (no candidate brings information: every AUV out of reach) are broken by
  the distance from the primitive's end to the estimate of the AUV whose covariance is the
  largest. The best primitive is flown until the next epoch. Cost per decision: one vectorized
  measurement model over (candidates × fix times × AUVs), ~25 × 8 × 4 evaluations (~1 ms).

Why hand-written: no library plans for a USBL surface node; the objective is the textbook
expected-information criterion (Fallon, Papadopoulos, Leonard, IJRR 2010; Bahr, Leonard,
Martinoli, IROS 2012) on this package's own models.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from scipy import special

from usblkit import acoustics, dubins, usbl
from usblkit._types import ArrayLike, FloatArray
from usblkit.acoustics import LinkBudget
from usblkit.mission.config import FixModel
from usblkit.mission.estimation import process_noise, transition_matrix
from usblkit.mission.guidance import Belief, Epoch, FormationPlan, Leg, Track
from usblkit.mission.measurement import usbl_measurement_model

__all__ = [
    "CachedLink",
    "FixPredictor",
    "InfoSeeker",
    "StationKeeper",
    "dubins_primitives",
    "nelder_mead_batch",
    "primitive_poses",
]


@dataclass(frozen=True)
class CachedLink(LinkBudget):
    """A :class:`~usblkit.acoustics.LinkBudget` whose range-independent terms are evaluated once.

    EM(S) = (SL + TS + DI - NL_B - DT) - 2 (10 k log10 S + α S / 1000) (Eq. 1 with Eq. 2):
    the bracket and α = :func:`usblkit.acoustics.thorp_absorption` are computed at
    construction (the step-wise mission path evaluates one row of ranges per step, where the
    argument checks of :func:`usblkit.acoustics.echo_margin` would dominate). Equal to
    ``LinkBudget.echo_margin`` to rounding (tests/test_guidance.py).
    """

    @classmethod
    def of(cls, link: LinkBudget) -> CachedLink:
        """The cached form of ``link``."""
        return link if isinstance(link, CachedLink) else cls(**asdict(link))

    @functools.cached_property
    def _terms(self) -> tuple[float, float]:
        alpha = float(acoustics.thorp_absorption(self.frequency))
        one = float(LinkBudget.echo_margin(self, 1.0))
        return one + 2.0 * alpha / 1000.0, alpha

    def echo_margin(self, distance: ArrayLike) -> FloatArray:
        """EM at one-way range ``distance`` [m] (> 0, not checked) [dB]."""
        budget, alpha = self._terms
        S = np.asarray(distance, dtype=float)
        return budget - 2.0 * (10.0 * self.spreading * np.log10(S) + alpha * S / 1000.0)


@dataclass(frozen=True)
class FixPredictor:
    """Expected information of a USBL fix from a USV position (the link budget's view).

    Attributes
    ----------
    link : LinkBudget
        Sonar equation inputs (Eq. 1).
    noise : usblkit.usbl.MeasurementNoise
        Measurement noise (``phase`` is σ with ``sigma_model="constant"``).
    fix : usblkit.mission.config.FixModel
        Phase σ model (:meth:`~usblkit.mission.config.FixModel.phase_sigma`).
    range_noise : float or None
        σ_S [m] (None: phases only).
    communication_range : float
        r_c [m].
    fading : float
        σ_f of the echo-margin fading [dB] (0: a hard threshold EM ≥ 0).
    array : usblkit.usbl.UsblArray
        The USBL array.
    """

    link: LinkBudget
    noise: usbl.MeasurementNoise
    fix: FixModel
    range_noise: float | None
    communication_range: float
    fading: float
    array: usbl.UsblArray

    def fix_probability(self, slant_range: FloatArray) -> FloatArray:
        """P_fix = 1[S ≤ r_c] Φ(EM(S)/σ_f) of :class:`usblkit.mission.tdma.Tdma` [-]."""
        em = self.link.echo_margin(slant_range)
        if self.fading > 0.0:
            p = special.ndtr(em / self.fading)
        else:
            p = (em >= 0.0).astype(float)
        return np.where(slant_range <= self.communication_range, p, 0.0)

    def information(
        self, usv_xy: FloatArray, heading: FloatArray, auv_xy: FloatArray, depth: FloatArray
    ) -> FloatArray:
        """Expected position information P_fix Hᵀ R⁻¹ H (..., 2, 2) [1/m²] (broadcast inputs).

        ``usv_xy`` (..., 2), ``heading`` (...), ``auv_xy`` (..., 2), ``depth`` (...).
        """
        d = np.asarray(auv_xy) - np.asarray(usv_xy)
        S = np.sqrt(np.sum(d * d, axis=-1) + np.asarray(depth) ** 2)
        sigma = self.fix.phase_sigma(S, link=self.link, noise=self.noise)
        _, H, R = usbl_measurement_model(
            auv_xy,
            usv_xy=usv_xy,
            heading=heading,
            depth=depth,
            array=self.array,
            phase_noise=sigma,
            range_noise=self.range_noise,
            noise=self.noise,
        )
        J = np.swapaxes(H, -1, -2) @ np.linalg.solve(R, H)
        return self.fix_probability(S)[..., None, None] * J


def _loitered(path_poses: FloatArray, turning_radius: float, length: float, step: float) -> Track:
    """``path_poses`` followed by left circles of radius r_s until the track is ``length`` long.

    A Dubins car cannot stop: after reaching its goal the USV circles it (pure L arcs).
    """
    track = Track.from_poses(path_poses, "station")
    missing = length - track.length
    if missing <= 0.0:
        return track
    end = tuple(float(v) for v in path_poses[-1])
    circle = dubins.DubinsPath("LSL", (missing + step, 0.0, 0.0), turning_radius, end)  # type: ignore[arg-type]
    poses = np.concatenate([path_poses, np.asarray(circle.sample(step))[1:]], axis=0)
    return Track.from_poses(poses, "station")


def dubins_primitives(
    pose: FloatArray, *, turning_radius: float, length: float, n_headings: int
) -> list[dubins.DubinsPath]:
    """Primitives "turn by θ at r_s, then straight", each ``length`` [m] long (L-S or R-S).

    θ takes ``n_headings`` values evenly in [-π, π] (an odd count includes θ = 0, straight on);
    an arc longer than ``length`` is cut there. Every primitive is a Dubins path of radius r_s,
    so the USV never turns tighter than its turning radius.
    """
    rho = float(turning_radius)
    start = (float(pose[0]), float(pose[1]), float(pose[2]))
    out = []
    for theta in np.linspace(-math.pi, math.pi, int(n_headings)):
        arc = min(abs(float(theta)) * rho, length)
        word = "LSL" if theta >= 0.0 else "RSR"
        out.append(dubins.DubinsPath(word, (arc, length - arc, 0.0), rho, start))
    return out


def primitive_poses(
    pose: FloatArray, theta: FloatArray, arclength: FloatArray, *, turning_radius: float
) -> FloatArray:
    """Poses (C, J, 3) at ``arclength`` (J,) [m] along the primitives of turn angles θ (C,).

    The same curves as :func:`dubins_primitives` in closed form (vectorized over candidates):
    on the arc (s ≤ abs(θ) r_s) h = h0 + σ s/r_s, x = x0 + σ r_s (sin h - sin h0),
    y = y0 - σ r_s (cos h - cos h0), σ = sign θ; then straight on at the final heading.
    """
    rho = float(turning_radius)
    x0, y0, h0 = (float(v) for v in pose)
    th = np.asarray(theta, dtype=float)[:, None]
    s = np.asarray(arclength, dtype=float)[None, :]
    sig = np.where(th >= 0.0, 1.0, -1.0)
    arc = np.minimum(np.abs(th) * rho, s)
    h = h0 + sig * arc / rho
    x = x0 + sig * rho * (np.sin(h) - math.sin(h0))
    y = y0 - sig * rho * (np.cos(h) - math.cos(h0))
    straight = s - arc
    out = np.empty((th.shape[0], s.shape[1], 3))
    out[..., 0] = x + straight * np.cos(h)
    out[..., 1] = y + straight * np.sin(h)
    out[..., 2] = h
    return out


#: SciPy's Nelder-Mead coefficients (not adaptive): reflection, expansion, contraction, shrink.
_RHO, _CHI, _PSI, _SIGMA = 1, 2, 0.5, 0.5


def _nm_candidates(sim: FloatArray) -> FloatArray:
    """The candidate vertices (..., 4, N) of sorted simplices (..., N + 1, N): reflection,
    expansion, outside and inside contraction, in SciPy's expressions."""
    n = sim.shape[-1]
    worst = sim[..., -1, :]
    xbar = np.add.reduce(sim[..., :-1, :], -2) / n
    return np.stack(
        [
            (1 + _RHO) * xbar - _RHO * worst,
            (1 + _RHO * _CHI) * xbar - _RHO * _CHI * worst,
            (1 + _PSI * _RHO) * xbar - _PSI * _RHO * worst,
            (1 - _PSI) * xbar + _PSI * worst,
        ],
        axis=-2,
    )


def _next_candidates(sim: FloatArray, cand: FloatArray) -> FloatArray:
    """The candidates (4 N, 4, N) of the step after this one, whichever of ``cand`` (4, N)
    replaces the worst vertex of ``sim`` (N + 1, N) and wherever its value ranks it: the
    simplex sorted with the new vertex at rank 1 ... N (rank 0 gives the same candidates, bit
    for bit, as rank 1: the centroid adds the same two vertices first, a + b = b + a)."""
    n = sim.shape[-1]
    ext = np.concatenate([np.broadcast_to(sim[:-1], (4, n, n)), cand[:, None, :]], axis=1)
    ranks = [[*range(r), n, *range(r, n)] for r in range(1, n + 1)]  # row n (new) at rank r
    return _nm_candidates(ext[:, ranks].reshape(-1, n + 1, n))


def nelder_mead_batch(
    objective: Callable[[FloatArray], FloatArray],
    x0: FloatArray,
    *,
    xatol: float,
    fatol: float,
    max_iter: int,
) -> tuple[FloatArray, FloatArray]:
    """Nelder-Mead minimisations from each row of ``x0`` (S, N), run side by side.

    Each search takes the steps of ``scipy.optimize.minimize(fun, x0[s],
    method="Nelder-Mead", options={"xatol", "fatol", "maxiter"})`` (SciPy 1.17's
    ``_minimize_neldermead``, not adaptive, no bounds): the same initial simplex (coordinate k
    of vertex k + 1 scaled by 1.05, or 0.00025 where it is 0), the coefficients ρ = 1, χ = 2,
    ψ = σ = 1/2 in the same expressions, the same choice of reflection, expansion, outside or
    inside contraction and shrink, the same ordering of the vertices (``np.argsort``) and the
    same stopping rule (max abs(x_i - x_0) <= ``xatol`` and max abs(f_i - f_0) <= ``fatol``, or
    ``max_iter`` iterations). The objective is called on batches instead of points: once for
    the initial simplices, then once per step with the four candidates (reflection,
    expansion, both contractions) of every search not yet converged, and once more in the
    steps where a search shrinks. When one search is left, each call also evaluates the
    candidates of its next step for every outcome of this one (32 more points for N = 2), so
    that the next step needs no call unless this one shrinks. Each search ends where SciPy's would,
    given an objective whose value at a point does not depend on the batch it is computed
    in (vectorized NumPy: tests/test_guidance.py).

    Why hand-written: SciPy's Nelder-Mead minimises one point at a time (one scalar call per
    vertex move); this runs S searches with one vectorized call per step.

    Parameters
    ----------
    objective : callable
        (P, N) points to (P,) values, to be minimised.
    x0 : ndarray, (S, N)
        Start points.
    xatol, fatol : float
        Stopping tolerances on the simplex size and on the spread of its values.
    max_iter : int
        SciPy's ``maxiter`` (at most ``max_iter - 1`` steps).

    Returns
    -------
    x : ndarray, (S, N)
        The best vertex of each search.
    fun : ndarray, (S,)
        Its value.
    """
    x0 = np.asarray(x0, dtype=float)
    S, N = x0.shape
    sim = np.repeat(x0[:, None, :], N + 1, axis=1)  # (S, N + 1, N)
    for k in range(N):
        y = sim[:, k + 1, k]
        sim[:, k + 1, k] = np.where(y != 0, (1 + 0.05) * y, 0.00025)
    fsim = np.asarray(objective(sim.reshape(-1, N)), dtype=float).reshape(S, N + 1)

    def order(rows: npt.NDArray[np.intp]) -> None:
        for s in rows.tolist():  # SciPy's np.argsort of each simplex's values
            ind = np.argsort(fsim[s])
            sim[s], fsim[s] = sim[s, ind], fsim[s, ind]

    order(np.arange(S))
    live = np.arange(S)
    ahead: tuple[FloatArray, FloatArray] | None = None  # the last search's next candidates
    iterations = 1
    while live.size and iterations < max_iter:
        spread_x = np.max(np.abs(sim[live, 1:] - sim[live, :1]).reshape(live.size, -1), axis=1)
        with np.errstate(invalid="ignore"):  # inf - inf: NaN, not converged (as SciPy)
            spread_f = np.max(np.abs(fsim[live, :1] - fsim[live, 1:]), axis=1)
        live = live[~((spread_x <= xatol) & (spread_f <= fatol))]
        if live.size == 0:
            break
        sl, fl = sim[live], fsim[live]
        cand = _nm_candidates(sl)  # (L, 4, N)
        hit = None
        if ahead is not None:  # the same points, bit for bit (0.0 and -0.0 are two points)
            same = np.all(ahead[0].view(np.int64) == cand[0].view(np.int64), axis=(1, 2))
            hit = np.flatnonzero(same)
        if ahead is not None and hit is not None and hit.size:
            fc = ahead[1][hit[:1]]  # evaluated with the last step (kept for one search only)
        else:
            points = cand.reshape(-1, N)
            if live.size == 1:
                nxt = _next_candidates(sl[0], cand[0])
                points = np.concatenate([points, nxt.reshape(-1, N)])
            values = np.asarray(objective(points), dtype=float)
            fc = values[: cand.shape[0] * 4].reshape(-1, 4)
            if live.size == 1:
                ahead = (nxt, values[4:].reshape(-1, 4))
        fr, fe, foc, fic = fc.T
        f0, f_second, f_worst = fl[:, 0], fl[:, -2], fl[:, -1]
        expand = fr < f0
        outside = ~expand & ~(fr < f_second) & (fr < f_worst)
        inside = ~expand & ~(fr < f_second) & ~(fr < f_worst)
        pick = np.where(expand & (fe < fr), 1, 0)  # reflection unless expanded
        pick = np.where(outside, 2, pick)
        pick = np.where(inside, 3, pick)
        taken = ~((outside & ~(foc <= fr)) | (inside & ~(fic < f_worst)))  # else: shrink
        rows = np.arange(live.size)
        sim[live[taken], -1] = cand[rows[taken], pick[taken]]
        fsim[live[taken], -1] = fc[rows[taken], pick[taken]]
        shrink = live[~taken]
        if shrink.size:
            best = sim[shrink, :1]
            sim[shrink, 1:] = best + _SIGMA * (sim[shrink, 1:] - best)
            fsim[shrink, 1:] = np.asarray(
                objective(sim[shrink, 1:].reshape(-1, N)), dtype=float
            ).reshape(shrink.size, N)
        iterations += 1
        order(live)
    return sim[:, 0].copy(), np.min(fsim, axis=1)


#: :meth:`StationKeeper.optimum` per (predictor, grid points, starts, formation shape), in the
#: process; cleared when it reaches :data:`_OPTIMA_MAX` entries.
_OPTIMA: dict[tuple[Any, int, int, bytes], FloatArray] = {}
_OPTIMA_MAX = 4096


@dataclass(frozen=True)
class _ScoredDubinsPolicy:
    """What the station and info policies share: the fix predictor and the Dubins car (r_s,
    v, Δt; documented on each policy), the track sampling and the decision epochs."""

    predictor: FixPredictor
    turning_radius: float
    usv_speed: float
    time_step: float

    @property
    def sample_step(self) -> float:
        """Spacing of the track samples [m]: min(0.5, r_s / 8, v Δt / 2)."""
        return min(0.5, self.turning_radius / 8.0, 0.5 * self.usv_speed * self.time_step)

    def decides_at(self, step: int, decision_interval: float) -> bool:
        """Whether step n is a decision epoch (every ``decision_interval`` [s])."""
        return step % max(1, int(round(decision_interval / self.time_step))) == 0


@dataclass(frozen=True)
class StationKeeper(_ScoredDubinsPolicy):
    """Hold the formation-relative point of maximal expected summed Fisher information.

    Attributes
    ----------
    predictor : FixPredictor
        Expected information of a fix.
    turning_radius, usv_speed, time_step : float
        r_s [m], v [m/s], Δt [s].
    decision_interval : float
        Time between re-plans [s].
    grid_points : int
        Points per axis of the grid search of :meth:`optimum`.
    starts : int
        Nelder-Mead starts of :meth:`optimum` (the best grid points).
    goal_headings : int
        Arrival headings tried at the station point (the shortest path is flown; once there,
        continuing the circle through the point is the shortest, so the USV keeps circling).
    """

    decision_interval: float = 20.0
    grid_points: int = 41
    starts: int = 8
    goal_headings: int = 16
    reads_estimate: ClassVar[bool] = False

    def log_det(self, offsets: FloatArray, shape: FloatArray, depth: FloatArray) -> FloatArray:
        """log det Σ_k J̄_k at USV offsets (..., 2) from the formation centroid [m] (heading 0).

        ``shape`` (m, 2): AUV offsets from the centroid [m]; ``depth`` (m,) [m].
        """
        u = np.asarray(offsets, dtype=float)[..., None, :]
        J = self.predictor.information(u, np.zeros(u.shape[:-1]), shape, depth).sum(axis=-3)
        sign, logdet = np.linalg.slogdet(J)
        return np.where(sign > 0.0, logdet, -np.inf)

    def optimum(self, shape: FloatArray, depth: FloatArray) -> FloatArray:
        """The offset u* (2,) [m] from the centroid maximising :meth:`log_det`.

        Grid search over the square of half-side max|shape| + max depth, then Nelder-Mead
        from the ``starts`` best grid points (det J may have several local maxima), the
        searches run side by side (:func:`nelder_mead_batch`: one :meth:`log_det` call per
        step of all of them, the steps of ``scipy.optimize.minimize(method="Nelder-Mead")``
        with ``xatol`` 0.01 m, ``fatol`` 1e-12). Memoised in the process per (predictor,
        search settings, formation shape): the adaptive formation's shapes follow its plan,
        the same in every mission of a sweep, so each is searched once per process (the same
        inputs give the same optimum, bit for bit).
        """
        shape_key = np.round(np.concatenate([shape.ravel(), depth]), 6).tobytes()
        key = (self.predictor, self.grid_points, self.starts, shape_key)
        known = _OPTIMA.get(key)
        if known is not None:
            return known.copy()
        half = float(np.max(np.hypot(*shape.T)) + np.max(depth))
        g = np.linspace(-half, half, self.grid_points)
        grid = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
        ld = self.log_det(grid, shape, depth)
        best, best_ld = grid[int(np.argmax(ld))], float(np.max(ld))
        if np.isfinite(best_ld):
            starts = np.argsort(ld)[::-1][: self.starts]
            x, fun = nelder_mead_batch(
                lambda v: -self.log_det(v, shape, depth),
                grid[starts],
                xatol=0.01,
                fatol=1e-12,
                max_iter=4000,
            )
            for xs, fs in zip(x, fun, strict=True):  # the best start wins, the first on a tie
                if -fs > best_ld:
                    best, best_ld = xs, -float(fs)
        if len(_OPTIMA) >= _OPTIMA_MAX:
            _OPTIMA.clear()  # a long-running process (the explorer) never grows it unbounded
        _OPTIMA[key] = np.array(best, dtype=float)
        return _OPTIMA[key].copy()

    def target(self, formation: FormationPlan, n: int) -> FloatArray:
        """The station pose at step n: centroid + u*, heading along the formation's motion."""
        depth = (
            formation.depth if formation.depth is not None else np.ones(len(formation.min_spacing))
        )
        lead = int(round(self.decision_interval / self.time_step))
        now, ahead = formation.task_point[n], formation.task_point[formation.ahead(n, lead)]
        centre = now.mean(axis=0)
        u = self.optimum(now - centre, np.asarray(depth, dtype=float))
        velocity = ahead.mean(axis=0) - centre
        heading = math.atan2(velocity[1], velocity[0]) if np.hypot(*velocity) > 1e-9 else 0.0
        return np.array([*(ahead.mean(axis=0) + u), heading])

    def leg(self, pose: FloatArray, formation: FormationPlan, n: int) -> Leg:
        """The shortest Dubins path to the station point (over ``goal_headings`` arrival
        headings), then circles through it, for one interval."""
        goal = self.target(formation, n)
        headings = goal[2] + np.linspace(0.0, 2.0 * math.pi, self.goal_headings, endpoint=False)
        paths = [
            dubins.shortest_path(pose, (goal[0], goal[1], h), turning_radius=self.turning_radius)
            for h in headings
        ]
        path = min(paths, key=lambda p: p.length)
        length = 2.0 * self.usv_speed * self.decision_interval
        poses = np.asarray(path.sample(self.sample_step))
        track = _loitered(poses, self.turning_radius, length, self.sample_step)
        return Leg(track, track, goal[:2].copy(), 0, True)

    def start(self, formation: FormationPlan) -> Leg:
        """The first leg, from the start pose."""
        return self.leg(formation.usv_start, formation, 0)

    def decide(self, epoch: Epoch) -> Leg | None:
        """A new leg every ``decision_interval`` [s], else None."""
        if not self.decides_at(epoch.step, self.decision_interval):
            return None
        return self.leg(epoch.leg.track.pose(epoch.arclength), epoch.formation, epoch.step)


@dataclass(frozen=True)
class InfoSeeker(_ScoredDubinsPolicy):
    """Receding-horizon information seeking over Dubins primitives (module docstring).

    Attributes
    ----------
    predictor : FixPredictor
        Expected information of a fix.
    turning_radius, usv_speed, time_step : float
        r_s [m], v [m/s], Δt [s].
    cycle_time : float
        Duration of one TDMA cycle (a fix per AUV) [s].
    random_walk, bias_walk : float
        q [m/√s], q_b [m/s/√s] of the filters (to predict P⁻ over the horizon).
    horizon : float
        H [s], the length of each primitive in time.
    decision_interval : float
        Time between decisions [s] (the best primitive is flown that long).
    n_headings : int
        Candidate turn angles θ in [-π, π].
    """

    cycle_time: float
    random_walk: float
    bias_walk: float
    horizon: float = 60.0
    decision_interval: float = 10.0
    n_headings: int = 25
    reads_estimate: ClassVar[bool] = True

    def predicted_covariance(self, P: FloatArray) -> FloatArray:
        """P⁻ (m, 2, 2): the position block of F_H P F_Hᵀ + Q_H over the horizon H.

        Q_H of the continuous Wiener-velocity model over H: the position random walk q² H plus
        the integrated drift q_b² H³/3, drift q_b² H, cross term -q_b² H²/2 (the sign of F).
        """
        H = self.horizon
        F = transition_matrix(H)
        q, qb = self.random_walk, self.bias_walk
        Q = process_noise(H, q, qb)
        # the drift integrated over H adds q_b² H³/3 to the position and -q_b² H²/2 cross terms
        Q[0, 0] += qb * qb * H**3 / 3.0
        Q[1, 1] += qb * qb * H**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = -qb * qb * H * H / 2.0
        Pn = F @ P @ F.T + Q
        return Pn[..., :2, :2]

    def fix_times(self) -> FloatArray:
        """Arclengths [m] of the fixes along a primitive: one per TDMA cycle within H."""
        n = max(1, int(self.horizon // self.cycle_time))
        return np.asarray(self.usv_speed * self.cycle_time * (np.arange(n) + 0.5), dtype=float)

    def scores(
        self, pose: FloatArray, belief: Belief, formation: FormationPlan, n: int
    ) -> tuple[list[dubins.DubinsPath], FloatArray]:
        """The candidate primitives and their cost c(γ) [m²] (lower is better), tie-broken."""
        L = self.usv_speed * self.horizon
        cands = dubins_primitives(
            pose, turning_radius=self.turning_radius, length=L, n_headings=self.n_headings
        )
        theta = np.linspace(-math.pi, math.pi, self.n_headings)
        s = np.append(self.fix_times(), L)
        poses = primitive_poses(pose, theta, s, turning_radius=self.turning_radius)  # (C, J+1, 3)
        ends, poses = poses[:, -1, :2], poses[:, :-1]
        depth = formation.depth if formation.depth is not None else np.ones(belief.x.shape[0])
        # the AUVs' estimates carried with the formation's known plan to the middle of H
        lead = int(round(0.5 * self.horizon / self.time_step))
        drift = formation.task_point[formation.ahead(n, lead)] - formation.task_point[n]
        auv = belief.x[:, :2] + drift  # (m, 2)
        J = self.predictor.information(
            poses[:, :, None, :2],
            poses[:, :, None, 2],
            auv[None, None],
            np.asarray(depth)[None, None],
        ).sum(axis=1)  # (C, m, 2, 2)
        prior = self.predicted_covariance(belief.P)  # (m, 2, 2)
        post = np.linalg.inv(np.linalg.inv(prior)[None] + J)
        cost = np.trace(post, axis1=-2, axis2=-1).sum(axis=-1)  # (C,)
        # tie-break: go toward the AUV that needs a fix most (it matters only when c is flat)
        worst = int(np.argmax(np.trace(prior, axis1=-2, axis2=-1)))
        cost = cost + 1e-9 * float(np.trace(prior[worst])) * np.hypot(*(ends - auv[worst]).T) / L
        return cands, cost

    def leg(self, pose: FloatArray, belief: Belief | None, formation: FormationPlan, n: int) -> Leg:
        """The best primitive from ``pose`` (straight on without a belief)."""
        if belief is None:
            L = self.usv_speed * self.horizon
            best = dubins_primitives(
                pose, turning_radius=self.turning_radius, length=L, n_headings=1 + 2
            )[1]
        else:
            cands, cost = self.scores(pose, belief, formation, n)
            best = cands[int(np.argmin(cost))]
        track = Track.from_poses(np.asarray(best.sample(self.sample_step)), "info")
        return Leg(track, track, np.asarray(best.endpoint())[:2].copy(), 0, True)

    def start(self, formation: FormationPlan) -> Leg:
        """The first leg: straight on from the start pose (no fix yet to weigh)."""
        return self.leg(formation.usv_start, None, formation, 0)

    def decide(self, epoch: Epoch) -> Leg | None:
        """The best primitive every ``decision_interval`` [s], else None."""
        if not self.decides_at(epoch.step, self.decision_interval):
            return None
        return self.leg(
            epoch.leg.track.pose(epoch.arclength), epoch.belief, epoch.formation, epoch.step
        )
