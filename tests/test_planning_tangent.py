"""Tests of usblkit.planning.tangent: the closed form of Fig. 4 of [1] (Eqs. 34-37).

Independent references: the Dubins RSL word (r₁ = r₂) and geometric tangency (r₁ ≠ r₂).
"""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from _planning_helpers import wrap
from usblkit import dubins
from usblkit import planning as P


def fig4_case(rng):
    r3 = rng.uniform(0.0, 5.0)
    dh = rng.uniform(-np.pi, np.pi)
    xy = rng.uniform(-40, 40, 2)
    return xy, r3, dh


def test_fig4_closed_form_equals_dubins_rsl():
    """Eqs. (34)-(37) corrected vs the Dubins RSL word (r1 = r2 = rho) on random configurations."""
    rng = np.random.default_rng(34)
    n_checked = 0
    for _ in range(300):
        xy, r3, dh = fig4_case(rng)
        rho = rng.uniform(0.5, 6.0)
        sol = P.tangent_path(xy, auv_radius=r3, start_radius=rho, end_radius=rho, heading_change=dh)
        if not np.isfinite(sol.length):
            continue
        start = (0.0, 0.0, np.pi / 2)
        goal = (*sol.target, np.pi / 2 + dh)
        rsl = dubins.path(start, goal, turning_radius=rho, word="RSL")
        assert_allclose(sol.length, rsl.length, rtol=1e-10, atol=1e-9)
        assert_allclose(
            [sol.phi1 * rho, sol.tangent_length, sol.phi2 * rho],
            rsl.segment_lengths,
            rtol=1e-9,
            atol=1e-8,
        )
        # A and B are the ends of the straight segment of the RSL word
        assert_allclose(sol.point_a, rsl.segment(1).start[:2], atol=1e-8)
        assert_allclose(sol.point_b, rsl.segment(1).end[:2], atol=1e-8)
        n_checked += 1
    assert n_checked > 200


def test_fig4_unequal_radii_is_tangent_path():
    """r1 != r2: A on circle 1, B on circle 2, AB tangent to both, headings consistent."""
    rng = np.random.default_rng(35)
    for _ in range(200):
        xy, r3, dh = fig4_case(rng)
        r1, r2 = rng.uniform(0.5, 6.0, 2)
        sol = P.tangent_path(xy, auv_radius=r3, start_radius=r1, end_radius=r2, heading_change=dh)
        if not np.isfinite(sol.length):
            continue
        c1 = np.array([r1, 0.0])
        c2 = np.array(xy) - (r3 + r2) * np.array([np.cos(dh), np.sin(dh)])
        a, b, td = sol.point_a, sol.point_b, sol.target
        u = np.array([np.sin(sol.phi1), np.cos(sol.phi1)])  # heading after the right turn
        assert_allclose(np.linalg.norm(a - c1), r1, rtol=1e-12)
        assert_allclose(np.linalg.norm(b - c2), r2, rtol=1e-10)
        assert_allclose(b - a, sol.tangent_length * u, atol=1e-8)
        assert abs(np.dot(a - c1, u)) < 1e-9 * r1  # tangent at A
        assert abs(np.dot(b - c2, u)) < 1e-8 * max(r2, 1)  # tangent at B
        # T_d on the AUV circle and on circle 2; final heading = start heading + (beta - delta)
        assert_allclose(np.linalg.norm(td - np.array(xy)), r3, atol=1e-9)
        assert_allclose(np.linalg.norm(td - c2), r2, rtol=1e-10)
        assert abs(wrap(-sol.phi1 + sol.phi2 - dh)) < 1e-9
        # corrected Eq. (37) slope condition and the corrected tangent-length formula
        C = xy[1] - (r3 + r2) * np.sin(dh)
        D = xy[0] - (r3 + r2) * np.cos(dh) - r1
        assert_allclose(C * np.sin(sol.phi1) - D * np.cos(sol.phi1), r1 + r2, atol=1e-8)
        if abs(np.cos(sol.phi1)) > 1e-3:
            assert_allclose(
                (C - (r1 + r2) * np.sin(sol.phi1)) / np.cos(sol.phi1),
                sol.tangent_length,
                rtol=1e-7,
                atol=1e-7,
            )


def test_fig4_printed_equations_are_wrong():
    """The printed sin(delta - beta) in Eq. (36) and the '+' in the length do not hold."""
    xy, r3, r1, r2, dh = np.array([12.0, 25.0]), 3.0, 3.0, 3.0, 0.7
    sol = P.tangent_path(xy, auv_radius=r3, start_radius=r1, end_radius=r2, heading_change=dh)
    phi1, phi2 = float(sol.phi1), float(sol.phi2)
    # printed Eq. (36): y_B with sin(delta - beta)
    yb_printed = xy[1] - (r3 + r2) * np.sin(-dh) - r2 * np.sin(phi2 - dh)
    assert abs(yb_printed - sol.point_b[1]) > 1.0
    # printed length term (C + (r1 + r2) sin phi1) / cos phi1
    C = xy[1] - (r3 + r2) * np.sin(dh)
    printed = (C + (r1 + r2) * np.sin(phi1)) / np.cos(phi1)
    assert abs(printed - sol.tangent_length) > 1.0
    rsl = dubins.path(
        (0, 0, np.pi / 2), (*sol.target, np.pi / 2 + dh), turning_radius=3.0, word="RSL"
    )
    assert_allclose(sol.length, rsl.length, rtol=1e-12)


def test_fig4_no_inner_tangent_is_nan():
    sol = P.tangent_path(
        [4.0, 0.5], auv_radius=0.0, start_radius=3.0, end_radius=3.0, heading_change=0.0
    )
    assert np.isnan(sol.length)
