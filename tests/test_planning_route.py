"""Tests of usblkit.planning.route (Route, build, verify) on the §4.1 example of [1]."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from _planning_helpers import assert_route_valid
from usblkit import planning as P
from usblkit.reproduce import paper_example


@pytest.fixture(scope="module")
def paper_routes():
    pb = paper_example()
    return pb, {mode: pb.plan(mode=mode) for mode in ("avoid", "touch")}


def test_paper_example_constants():
    pb = paper_example()
    assert pb.start == (20.0, 0.0, math.radians(60))
    assert pb.goal == (45.0, 20.0, math.radians(60))
    assert pb.circles == ((25.0, 10.0, 3.0), (25.0, 23.0, 4.0), (36.0, 40.0, 3.0))
    assert pb.turning_radius == 3.0


@pytest.mark.parametrize("mode", ["avoid", "touch"])
def test_paper_example_route_is_valid(paper_routes, mode):
    pb, routes = paper_routes
    r = routes[mode]
    assert_route_valid(r, np.array(pb.start), np.array(pb.goal), pb.circles, mode=mode)
    assert r.order == (0, 1, 2)


def test_paper_example_lengths(paper_routes):
    """Regression values (both confirmed by the 720-sample brute force in the slow tier)."""
    _, routes = paper_routes
    assert_allclose(routes["avoid"].length, 67.2817, atol=2e-4)
    assert_allclose(routes["touch"].length, 66.5019, atol=2e-4)
    assert routes["touch"].length <= routes["avoid"].length  # fewer constraints


def test_route_to_dict_is_json(paper_routes):
    _, routes = paper_routes
    d = routes["avoid"].to_dict()
    assert {"length_m", "order", "contacts", "min_clearance_m"} <= d.keys()
    assert d["order"] == [0, 1, 2]
    assert [c["circle"] for c in d["contacts"]] == [0, 1, 2]
    assert {"circle", "x_m", "y_m", "heading_rad"} <= d["contacts"][0].keys()
    assert len(d["min_clearance_m"]) == 3
    json.dumps(d)
    assert_allclose(d["length_m"], routes["avoid"].length)


def test_deterministic():
    pb = paper_example()
    a, b = pb.plan(), pb.plan()
    assert a.to_dict() == b.to_dict()


def test_deprecated_planning_example_equals_reproduce():
    from usblkit import reproduce

    assert P.PAPER_EXAMPLE == reproduce.PAPER_EXAMPLE
    assert P.paper_example() == reproduce.paper_example()
    assert reproduce.fig4_tangent_path is P.tangent_path
    assert not hasattr(P, "fig4_tangent_path")


def test_verify_route_rejects_a_tampered_route(paper_routes):
    from dataclasses import replace

    from usblkit.planning.route import verify_route

    _, routes = paper_routes
    r = routes["avoid"]
    assert verify_route(r, 1e-9) is r
    moved = r.contacts.copy()
    moved[1, :2] += 0.5  # leg 1 no longer ends on its contact
    with pytest.raises(RuntimeError, match="misses its end pose"):
        verify_route(replace(r, contacts=moved), 1e-9)
    bigger = r.radii * 1.2  # contacts now inside (off) the enlarged circles
    with pytest.raises(RuntimeError, match="off its circle"):
        verify_route(replace(r, radii=bigger), 1e-9)


def test_build_route_from_a_plan(paper_routes):
    from usblkit.planning.graph import SearchProblem
    from usblkit.planning.route import RoutePlan, build_route

    pb, routes = paper_routes
    r = routes["touch"]
    sp = SearchProblem(
        start=r.start,
        goal=r.goal,
        centres=r.centres,
        radii=r.radii,
        rho=r.turning_radius,
        avoid=False,
        tol=1e-9,
        fixed_order=None,
        exact=True,
    )
    plan = RoutePlan(r.length, r.order, r.contact_angles, r.directions, math.nan)
    again = build_route(sp, plan, {"x": 1})
    assert again.to_dict() == r.to_dict()
    assert dict(again.info) == {"x": 1}


def test_a_route_pickles_with_its_read_only_info() -> None:
    """A Route crosses a process boundary (the explorer plans heavy cases in a child process
    and sends the route back through a pipe): pickled and back, it is the same route, and its
    ``info`` is still read-only."""
    import pickle
    from types import MappingProxyType

    from usblkit import planning

    route = planning.paper_example().plan()
    back = pickle.loads(pickle.dumps(route))
    assert back.to_dict() == route.to_dict()
    assert isinstance(back.info, MappingProxyType)
    assert dict(back.info) == dict(route.info)
    with pytest.raises(TypeError):
        back.info["method"] = "x"  # type: ignore[index]
