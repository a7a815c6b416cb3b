"""Tests of usblkit.planning.refine: the contact-angle refinement never lengthens a route."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from usblkit import planning as P
from usblkit.reproduce import paper_example


def test_refinement_never_worse_than_grid():
    pb = paper_example()
    coarse = pb.plan(options=P.PlannerOptions(refine=False))
    fine = pb.plan()
    assert fine.length <= coarse.length + 1e-12
    assert_allclose(coarse.length, coarse.info["discrete_length_m"], rtol=1e-12)


def test_refine_angles_from_a_grid_point_never_lengthens():
    """refine_angles called alone: its result is <= the length at its starting angles."""
    from usblkit.planning.graph import SearchProblem
    from usblkit.planning.refine import refine_angles

    pb = paper_example()
    c = np.asarray(pb.circles)
    radii = P.circle_radii(c[:, 2], r_m=0.0, turning_radius=pb.turning_radius)
    order = (0, 1, 2)
    th0 = np.array([3.0, 0.5, 2.0])
    dirs = np.array([1.0, -1.0, 1.0])
    poses = P.contact_poses(c[:, :2], radii, th0, dirs)
    way = np.vstack([pb.start, poses, pb.goal])
    start_len = float(P.leg_lengths(way[:-1], way[1:], turning_radius=pb.turning_radius)[0].sum())
    length, th = refine_angles(
        order,
        th0,
        dirs,
        problem=SearchProblem(
            start=np.asarray(pb.start),
            goal=np.asarray(pb.goal),
            centres=c[:, :2],
            radii=radii,
            rho=pb.turning_radius,
            avoid=False,
            tol=0.0,
            fixed_order=None,
            exact=True,
        ),
        half_width=0.3,
    )
    assert length <= start_len + 1e-12
    assert np.all((th >= 0) & (th < 2 * np.pi))
    poses = P.contact_poses(c[:, :2], radii, th, dirs)
    way = np.vstack([pb.start, poses, pb.goal])
    legs = P.leg_lengths(way[:-1], way[1:], turning_radius=pb.turning_radius)[0]
    assert_allclose(legs.sum(), length, rtol=1e-12)
