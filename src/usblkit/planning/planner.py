"""The planner: :func:`plan_route` as a chain of named steps with frozen data between them.

validate (:class:`~usblkit.planning.graph.SearchProblem`) -> coarse (every
``angle_samples // 12``-th angle, all orders) -> bound (a feasible full-grid route length U)
-> full (the full grid, legs pruned against U, then refinement of the best candidates) ->
build (:class:`~usblkit.planning.route.Route`) -> verify.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from usblkit import budget
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_positive
from usblkit.planning.geometry import TWO_PI, PlanningError, circle_radii, wrap_angle
from usblkit.planning.graph import Graph, SearchProblem, build_graph
from usblkit.planning.refine import refine_angles
from usblkit.planning.route import Route, RoutePlan, build_route, verify_route
from usblkit.planning.search import chain_dp, held_karp, heuristic_orders
from usblkit.vocab import PLANNER_MODES, PLANNER_SEARCHES

__all__ = ["PlannerOptions", "PlanningProblem", "plan_route"]

_COARSE_SAMPLES = 12


@dataclass(frozen=True)
class PlannerOptions:
    """How :func:`plan_route` searches: angle grid, order search and refinement.

    Attributes
    ----------
    angle_samples : int
        Contact angles per circle of the discrete search (≥ 4); times two directions.
    fixed_order : tuple of int, optional
        Visit the circles in this order (a permutation of ``range(k)``) instead of searching.
    search : {"auto", "exact", "heuristic"}
        Order search: ``"exact"`` Held–Karp over all orders, ``"heuristic"`` nearest neighbour +
        2-opt/or-opt, ``"auto"`` exact when k ≤ ``exact_limit``.
    exact_limit : int
        Largest k searched exactly by ``search="auto"``.
    refine : bool
        Refine the contact angles continuously after the discrete search.
    candidate_margin : float
        Discrete candidates (the best route ending at each circle) within this relative margin
        of the best are refined too; the shortest refined route is returned.
    max_seconds : float or None
        Largest estimated time [s] of the exact order search (:func:`usblkit.budget.plan_cost`
        on a 2-core laptop) that :func:`plan_route` starts; above it the call is refused with a
        :class:`usblkit.budget.BudgetError` before any work. ``None``: no limit.
    """

    angle_samples: int = 72
    fixed_order: tuple[int, ...] | list[int] | None = None
    search: Literal["auto", "exact", "heuristic"] = "auto"
    exact_limit: int = 7
    refine: bool = True
    candidate_margin: float = 0.02
    max_seconds: float | None = budget.DEFAULT_LIMIT_S


_DEFAULT_OPTIONS = PlannerOptions()


@dataclass(frozen=True)
class PlanningProblem:
    """Inputs of a planning problem (SI, radians)."""

    start: tuple[float, float, float]  #: (x [m], y [m], heading [rad])
    goal: tuple[float, float, float]  #: (x [m], y [m], heading [rad])
    circles: tuple[tuple[float, float, float], ...]  #: (x [m], y [m], r̂ [m]) per AUV
    turning_radius: float  #: r_s [m]

    def plan(self, **kwargs: Any) -> Route:
        """:func:`plan_route` on this problem (keyword arguments are passed on)."""
        return plan_route(
            self.start, self.goal, self.circles, turning_radius=self.turning_radius, **kwargs
        )


@dataclass(frozen=True)
class GridSettings:
    """How finely the search samples the contact angles and which candidates it refines."""

    angle_samples: int  #: contact angles per circle of the full grid
    refine: bool  #: refine the contact angles after the discrete search
    candidate_margin: float  #: refine candidates within this relative margin of the best

    @property
    def coarse_stride(self) -> int:
        """Every how many angles the coarse pass samples (1: the coarse pass is the full one)."""
        return max(1, self.angle_samples // _COARSE_SAMPLES)


def plan_route(
    start: ArrayLike,
    goal: ArrayLike,
    circles: ArrayLike,
    *,
    turning_radius: float,
    mode: Literal["avoid", "touch"] = "avoid",
    r_m: float = 0.0,
    options: PlannerOptions = _DEFAULT_OPTIONS,
) -> Route:
    """Shortest USV route from ``start`` to ``goal`` touching every AUV circle (§3.4 of [1]).

    Parameters
    ----------
    start, goal : array_like, (3,)
        USV poses (x [m], y [m], heading [rad], CCW from +x).
    circles : array_like, (k, 3)
        Per AUV: surface position (x, y) [m] and minimum horizontal spacing r̂_k [m] ≥ 0.
        The circle radius is r_k = max(r̂_k, r_m, turning_radius).
    turning_radius : float
        USV minimum turning radius r_s [m], > 0 (every leg is a Dubins curve of this radius).
    mode : {"avoid", "touch"}
        ``"avoid"``: never enter any circle (start and goal must lie outside them);
        ``"touch"``: only the tangential contacts are required.
    r_m : float
        Optimal horizontal distance from the Fisher information [m], ≥ 0 (SPEC §4: exactly 0
        for the paper's argmax definition; other policies in :mod:`usblkit.formation`).
    options : PlannerOptions
        Angle grid, order search and refinement (:class:`PlannerOptions`; defaults: 72 angles,
        ``search="auto"`` exact up to 7 circles, refined, 2 % candidate margin).

    Returns
    -------
    Route

    Raises
    ------
    ValueError
        Bad arguments; in avoid mode a start or goal inside a circle, a circle whose whole
        boundary lies inside other circles, or no route that avoids every circle.
    """
    pb, grid = _validate(
        start, goal, circles, turning_radius=turning_radius, mode=mode, r_m=r_m, options=options
    )
    if pb.n_circles == 0:
        empty = RoutePlan(0.0, (), np.empty(0), (), math.nan)
        return verify_route(build_route(pb, empty, {}), pb.tol)
    coarse = _coarse(pb, grid)
    if grid.coarse_stride == 1:  # the coarse grid is the full grid: nothing to prune
        pb_full, plans = pb, coarse
    else:
        bound = _bound(pb, grid, coarse)
        pb_full, plans = _full(pb, grid, coarse, bound)
    best = _best(pb_full, plans)
    info: dict[str, Any] = {"discrete_length_m": best.discrete_length}
    info.update(method=pb_full.method, angle_samples=grid.angle_samples)
    return verify_route(build_route(pb_full, best, info), pb.tol)


def _validate(
    start: ArrayLike,
    goal: ArrayLike,
    circles: ArrayLike,
    *,
    turning_radius: float,
    mode: str,
    r_m: float,
    options: PlannerOptions,
) -> tuple[SearchProblem, GridSettings]:
    """Check the arguments (``ValueError`` naming the first bad one) into a SearchProblem."""
    angle_samples, fixed_order, search = options.angle_samples, options.fixed_order, options.search
    exact_limit = options.exact_limit
    s = check_last_axis("start", as_float_array("start", start), 3)
    gl = check_last_axis("goal", as_float_array("goal", goal), 3)
    if s.shape != (3,) or gl.shape != (3,):
        raise ValueError(f"start and goal must have shape (3,); got {s.shape} and {gl.shape}")
    circ = as_float_array("circles", circles)
    if circ.size == 0:
        circ = circ.reshape(0, 3)
    if circ.ndim != 2 or circ.shape[1] != 3:
        raise ValueError(f"circles must have shape (k, 3) of (x, y, r_hat); got {circ.shape}")
    rho = float(check_positive("turning_radius", turning_radius, unit="m"))
    if mode not in PLANNER_MODES:
        raise ValueError(f"mode must be one of {PLANNER_MODES}; got {mode!r}")
    if search not in PLANNER_SEARCHES:
        raise ValueError(f"search must be one of {PLANNER_SEARCHES}; got {search!r}")
    if not isinstance(angle_samples, int | np.integer) or angle_samples < 4:
        raise ValueError(f"angle_samples must be an integer >= 4; got {angle_samples!r}")
    m = circ.shape[0]
    centres = circ[:, :2].copy()
    radii = circle_radii(circ[:, 2], r_m=r_m, turning_radius=rho)
    tol = 1e-9 * max(float(np.max(radii)) if m else rho, rho)
    s, gl = s.copy(), gl.copy()
    s[2], gl[2] = float(wrap_angle(s[2])), float(wrap_angle(gl[2]))
    order = None
    if fixed_order is not None:
        order = tuple(int(k) for k in fixed_order)
        if sorted(order) != list(range(m)):
            raise ValueError(
                f"fixed_order must be a permutation of range({m}); got {tuple(fixed_order)}"
            )
    if mode == "avoid" and m:
        for name, p in (("start", s), ("goal", gl)):
            _check_outside(name, p, centres, radii, tol)
    pb = SearchProblem(
        start=s,
        goal=gl,
        centres=centres,
        radii=radii,
        rho=rho,
        avoid=mode == "avoid",
        tol=tol,
        fixed_order=order,
        exact=order is None and (search == "exact" or (search == "auto" and m <= exact_limit)),
    )
    limit = budget.check_limit("max_seconds", options.max_seconds)
    if pb.exact and fixed_order is None:
        _check_exact_cost(m, int(angle_samples), limit)
    grid = GridSettings(int(angle_samples), bool(options.refine), float(options.candidate_margin))
    return pb, grid


def _check_exact_cost(n_circles: int, angle_samples: int, limit: float | None) -> None:
    """:class:`usblkit.budget.BudgetError` when the exact order search would run beyond
    ``limit`` seconds (``PlannerOptions.max_seconds``).

    Held–Karp over orders costs ~2ⁿ n² A² leg evaluations (:func:`usblkit.budget.plan_cost`;
    16 circles at 72 angles: about 40 min).
    """
    cost = budget.plan_cost(n_circles=n_circles, angle_samples=angle_samples, exact=True)
    cost = replace(cost, knob=f"search='exact' over {n_circles} circles at {angle_samples} "
                   "angle_samples")  # fmt: skip
    budget.check(
        cost, limit=limit, memory_limit=math.inf,
        advice="use search='auto' or 'heuristic', fewer circles or angle_samples, or "
        "PlannerOptions(max_seconds=None) to run it anyway",
    )  # fmt: skip


def _check_outside(
    name: str, p: FloatArray, centres: FloatArray, radii: FloatArray, tol: float
) -> None:
    """``ValueError`` if the pose ``p`` lies inside a circle (avoid mode)."""
    gap = np.hypot(p[0] - centres[:, 0], p[1] - centres[:, 1]) - radii
    if np.any(gap < -tol):
        k = int(np.argmin(gap))
        raise PlanningError(
            f"{name} ({p[0]:g}, {p[1]:g}) lies inside circle {k} (centre "
            f"({centres[k, 0]:g}, {centres[k, 1]:g}), radius {radii[k]:g} m) in avoid "
            f"mode; move it outside or use mode='touch'",
            kind="inside",
            circle=k,
            pose=name,
        )


def _coarse(pb: SearchProblem, grid: GridSettings) -> list[RoutePlan]:
    """Pass 1: every stride-th angle of the grid, all orders, no pruning.

    A feasible route whose length bounds the optimum; its grid is a subset of the full grid, so
    the full-grid optimum is never longer. With stride 1 it is the whole search.
    """
    stride = grid.coarse_stride
    return _solve(pb, grid.angle_samples, stride, math.inf, grid.refine and stride == 1, 0.0)


def _bound(pb: SearchProblem, grid: GridSettings, coarse: list[RoutePlan]) -> float:
    """Pass 1b: an upper bound U on the full-grid optimum (+inf if the coarse pass found none).

    When the full grid is not pruned by the Held–Karp subset bound, the full grid along the
    coarse pass's best order gives a tighter U (still the length of a feasible full-grid
    route, so the pruning stays exact).
    """
    if not coarse:
        return math.inf
    if pb.fixed_order is not None or pb.prunes_by_subset_bound:
        return coarse[0].length
    along = replace(pb, fixed_order=coarse[0].order, exact=False)
    tight = _solve(along, grid.angle_samples, 1, coarse[0].length, False, 0.0)
    return tight[0].length if tight else coarse[0].length


def _full(
    pb: SearchProblem, grid: GridSettings, coarse: list[RoutePlan], bound: float
) -> tuple[SearchProblem, list[RoutePlan]]:
    """Pass 2: the full grid, only legs that can lie on a route shorter than ``bound``.

    The heuristic also starts its local search from the coarse pass's order (pruned legs cost
    +inf, so every improving move stays finite).
    """
    if coarse:
        pb = replace(pb, seed_orders=(coarse[0].order,))
    plans = _solve(pb, grid.angle_samples, 1, bound, grid.refine, grid.candidate_margin)
    return pb, plans


def _best(pb: SearchProblem, plans: list[RoutePlan]) -> RoutePlan:
    """The shortest plan, or ``ValueError`` when there is none."""
    if not plans:
        raise PlanningError(
            "no route touches every circle without entering one (avoid mode): the circles block "
            "every Dubins leg between contact poses; try mode='touch', a smaller r_m or "
            "turning_radius, or more angle_samples"
            if pb.avoid
            else "no route found (every leg infeasible)",
            kind="blocked",
        )
    return sorted(plans, key=lambda p: p.length)[0]


def _solve(
    pb: SearchProblem, samples: int, stride: int, bound: float, refine: bool, margin: float
) -> list[RoutePlan]:
    """Discrete search on a grid of ``samples`` angles, then refinement of the candidates.

    Returns the candidates within ``margin`` of the best discrete length (refined if asked),
    or [] when no route exists on this grid.
    """
    g = build_graph(pb, samples, stride, bound)
    candidates = _search(pb, g)
    if not candidates:
        _explain_no_route(pb, g)
        return []
    best_disc = candidates[0][0]
    out = []
    for length, order, nodes in candidates:
        if length > best_disc * (1.0 + margin):
            continue
        th = np.array([g.angles[k][n] for k, n in zip(order, nodes, strict=True)])
        dr = np.array([g.dirs[k][n] for k, n in zip(order, nodes, strict=True)])
        if refine:
            length, th = refine_angles(
                order, th, dr, problem=pb, half_width=TWO_PI * stride / samples
            )
        out.append(RoutePlan(length, order, th, tuple(int(d) for d in dr), best_disc))
    return out


def _search(pb: SearchProblem, g: Graph) -> list[tuple[float, tuple[int, ...], list[int]]]:
    """Candidates (length, order, node per layer), best first: fixed order, exact or heuristic."""
    if pb.fixed_order is not None:
        length, nodes = chain_dp(pb.fixed_order, g.S0, g.M, g.G)
        return [(length, pb.fixed_order, nodes)] if math.isfinite(length) else []
    if pb.exact:
        return held_karp(g, pb.n_circles)
    return heuristic_orders(g, pb.n_circles, pb.seed_orders)


def _explain_no_route(pb: SearchProblem, g: Graph) -> None:
    """``ValueError`` naming the blocked end when no contact pose reaches the goal or start."""
    if pb.avoid and all(not np.isfinite(v).any() for v in g.G):
        raise PlanningError(
            f"goal ({pb.goal[0]:g}, {pb.goal[1]:g}, {pb.goal[2]:g} rad) cannot be reached by a "
            "Dubins leg from any contact pose without entering a circle (avoid mode): it is "
            "too close to a circle for its heading; move it away or use mode='touch'",
            kind="blocked-end",
            pose="goal",
        )
    if pb.avoid and all(not np.isfinite(v).any() for v in g.S0):
        raise PlanningError(
            f"start ({pb.start[0]:g}, {pb.start[1]:g}, {pb.start[2]:g} rad) cannot leave "
            "towards any contact pose by a Dubins leg without entering a circle (avoid "
            "mode): it is too close to a circle for its heading; move it away or use "
            "mode='touch'",
            kind="blocked-end",
            pose="start",
        )
