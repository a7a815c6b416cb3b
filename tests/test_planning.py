"""Tests of usblkit.planning.plan_route end to end (§3.4 and §4.1 of [1]).

The stages have their own files (test_planning_tangent, _geometry, _graph, _search, _refine,
_route). Independent references: a brute-force search (fine
angle grid, every visiting order enumerated with itertools, no pruning, no refinement) for
optimality; per-order DP for the Held–Karp search; scaling and rotation invariance.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from _planning_helpers import RS, assert_route_valid, brute_force, random_instance
from usblkit import dubins
from usblkit import planning as P
from usblkit.reproduce import paper_example


# ------------------------------------------------------------------ optimality
@pytest.mark.parametrize(("seed", "mode"), [(1, "touch"), (2, "avoid"), (3, "touch")])
def test_optimal_vs_brute_force_small(seed, mode):
    rng = np.random.default_rng(seed)
    s, g, c = random_instance(rng, 2)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode)
    assert_route_valid(route, s, g, c, mode=mode)
    best, order = brute_force(s, g, c, mode=mode, samples=240)
    assert route.length <= best * (1 + 1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_optimal_vs_brute_force_paper_720(mode):
    pb = paper_example()
    route = pb.plan(mode=mode)
    best, order = brute_force(
        np.array(pb.start), np.array(pb.goal), pb.circles, mode=mode, samples=720
    )
    assert order == route.order
    assert route.length <= best * (1 + 1e-3)
    assert route.length >= best * (1 - 1e-3)  # the grid optimum is close to the true one


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_optimal_vs_brute_force_m3(seed, mode):
    rng = np.random.default_rng(100 + seed)
    s, g, c = random_instance(rng, 3)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode)
    assert_route_valid(route, s, g, c, mode=mode)
    best, _ = brute_force(s, g, c, mode=mode, samples=360)
    assert route.length <= best * (1 + 1e-3)


def test_fixed_order():
    pb = paper_example()
    best = pb.plan(mode="touch")
    r = pb.plan(mode="touch", options=P.PlannerOptions(fixed_order=(2, 0, 1)))
    assert r.order == (2, 0, 1)
    assert r.info["method"] == "fixed order"
    assert r.length > best.length
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode="touch")


def test_r_m_enlarges_circles():
    pb = paper_example()
    r = pb.plan(r_m=5.0, mode="touch")
    assert_allclose(r.radii, [5.0, 5.0, 5.0])
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode="touch", r_m=5.0)


def test_no_circles_is_one_dubins_leg():
    s, g = (0.0, 0.0, 0.3), (20.0, 5.0, -1.0)
    r = P.plan_route(s, g, np.empty((0, 3)), turning_radius=RS)
    assert len(r.legs) == 1
    assert r.order == ()
    assert_allclose(r.length, dubins.shortest_path(s, g, turning_radius=RS).length)


@settings(max_examples=8, deadline=None)
@given(scale=st.floats(0.2, 5.0), quarter=st.integers(0, 3))
def test_scaling_and_rotation_invariance(scale, quarter):
    """L(k·problem) = k·L(problem); a rotation by a multiple of 90° (grid-aligned) keeps L."""
    pb = paper_example()
    base = pb.plan(mode="touch", options=P.PlannerOptions(angle_samples=24)).length
    a = quarter * np.pi / 2
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    def tf(p):
        xy = scale * (rot @ np.asarray(p[:2], float))
        return np.r_[xy, p[2] + a]

    circ = np.array([np.r_[scale * (rot @ np.array(c[:2])), scale * c[2]] for c in pb.circles])
    r = P.plan_route(
        tf(pb.start),
        tf(pb.goal),
        circ,
        turning_radius=scale * RS,
        mode="touch",
        options=P.PlannerOptions(angle_samples=24),
    )
    assert_allclose(r.length, scale * base, rtol=1e-6)


# ------------------------------------------------------------------ infeasible and bad input
def test_start_or_goal_inside_circle_raises():
    pb = paper_example()
    with pytest.raises(ValueError, match="start .* inside circle 0"):
        P.plan_route((25.0, 11.0, 0.0), pb.goal, pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="goal .* inside circle 2"):
        P.plan_route(pb.start, (36.0, 41.0, 0.0), pb.circles, turning_radius=RS)
    # touch mode allows it
    r = P.plan_route((25.0, 11.0, 0.0), pb.goal, pb.circles, turning_radius=RS, mode="touch")
    assert_route_valid(r, np.array([25.0, 11.0, 0.0]), np.array(pb.goal), pb.circles, mode="touch")


def test_blocked_goal_raises():
    """Goal 1.27 m from a circle, heading away from it: no Dubins leg reaches it outside."""
    s = np.array([18.36577773, 8.21142278, -0.31202696])
    g = np.array([43.51196731, 12.60252467, -2.81473318])
    c = np.array(
        [
            [48.64549525, 12.41212174, 3.86956143],
            [4.59068375, 45.49652232, 4.36129492],
            [13.0793896, 47.89198901, 2.1757041],
        ]
    )
    with pytest.raises(ValueError, match="goal .* cannot be reached"):
        P.plan_route(s, g, c, turning_radius=RS)
    r = P.plan_route(s, g, c, turning_radius=RS, mode="touch")
    assert np.isfinite(r.length)


def test_circle_covered_by_others_raises():
    circles = [(0.0, 0.0, 10.0), (1.0, 0.0, 3.0)]
    with pytest.raises(ValueError, match="circle 1 .* inside other circles"):
        P.plan_route((-30.0, 0.0, 0.0), (30.0, 0.0, 0.0), circles, turning_radius=RS)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"turning_radius": 0.0}, "turning_radius"),
        ({"turning_radius": -1.0}, "turning_radius"),
        ({"turning_radius": float("nan")}, "turning_radius"),
        ({"turning_radius": RS, "mode": "fly"}, "mode"),
        ({"turning_radius": RS, "options": P.PlannerOptions(search="dfs")}, "search"),  # type: ignore[arg-type]
        ({"turning_radius": RS, "options": P.PlannerOptions(angle_samples=2)}, "angle_samples"),
        ({"turning_radius": RS, "r_m": -1.0}, "r_m"),
        ({"turning_radius": RS, "options": P.PlannerOptions(fixed_order=(0, 1))}, "fixed_order"),
        ({"turning_radius": RS, "options": P.PlannerOptions(fixed_order=(0, 1, 1))}, "fixed_order"),
    ],
)
def test_bad_arguments(kwargs, match):
    pb = paper_example()
    with pytest.raises(ValueError, match=match):
        P.plan_route(pb.start, pb.goal, pb.circles, **kwargs)


def test_bad_arrays():
    pb = paper_example()
    with pytest.raises(ValueError, match="start"):
        P.plan_route((0.0, float("nan"), 0.0), pb.goal, pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="goal"):
        P.plan_route(pb.start, (1.0, 2.0), pb.circles, turning_radius=RS)
    with pytest.raises(ValueError, match="circles"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0)], turning_radius=RS)
    with pytest.raises(ValueError, match="circles"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0, float("inf"))], turning_radius=RS)
    with pytest.raises(ValueError, match="radii_hat"):
        P.plan_route(pb.start, pb.goal, [(1.0, 2.0, -1.0)], turning_radius=RS)


def test_auto_search_switches_to_heuristic_beyond_exact_limit():
    rng = np.random.default_rng(13)
    s, g, c = random_instance(rng, 4)
    auto = P.plan_route(
        s, g, c, turning_radius=RS, mode="touch", options=P.PlannerOptions(exact_limit=3)
    )
    assert auto.info["method"].startswith("heuristic")
    exact = P.plan_route(s, g, c, turning_radius=RS, mode="touch")
    assert exact.info["method"].startswith("exact")
    assert auto.length >= exact.length * (1 - 1e-6)
    assert_route_valid(auto, s, g, c, mode="touch")


@pytest.mark.parametrize(
    ("seed", "mode", "m"), [(21, "avoid", 4), (22, "touch", 4), (23, "avoid", 3)]
)
def test_pruned_search_equals_brute_force_on_the_same_grid(seed, mode, m):
    """Coarse bound + leg pruning + Held–Karp give exactly the unpruned grid optimum."""
    rng = np.random.default_rng(seed)
    s, g, c = random_instance(rng, m)
    grid = P.PlannerOptions(refine=False, angle_samples=72)
    route = P.plan_route(s, g, c, turning_radius=RS, mode=mode, options=grid)
    best, order = brute_force(s, g, c, mode=mode, samples=72)
    assert_allclose(route.length, best, rtol=1e-12)
    assert route.order == order


@pytest.mark.parametrize(("mode", "search"), [("avoid", "exact"), ("touch", "heuristic")])
def test_planner_stages_coarse_bound_full(mode, search):
    """coarse >= bound >= the full-grid optimum; the full pass is the plan_route result."""
    from usblkit.planning import planner

    pb = paper_example()
    sp, grid = planner._validate(
        pb.start,
        pb.goal,
        pb.circles,
        turning_radius=pb.turning_radius,
        mode=mode,
        r_m=0.0,
        options=P.PlannerOptions(
            angle_samples=72, search=search, exact_limit=7, refine=False, candidate_margin=0.0
        ),
    )
    assert grid.coarse_stride == 6
    coarse = planner._coarse(sp, grid)
    bound = planner._bound(sp, grid, coarse)
    _, plans = planner._full(sp, grid, coarse, bound)
    best = planner._best(sp, plans)
    assert coarse[0].length >= bound >= best.discrete_length * (1 - 1e-12)
    ref = P.plan_route(
        pb.start,
        pb.goal,
        pb.circles,
        turning_radius=3.0,
        mode=mode,
        options=P.PlannerOptions(search=search, refine=False),
    )
    assert best.length == ref.length
    with pytest.raises(ValueError, match="no route"):
        planner._best(sp, [])
