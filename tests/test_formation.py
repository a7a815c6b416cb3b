"""Tests of usblkit.formation: brute-force searches, hand-derived optima and the refuted m = 4
claim of [1] (SPEC §4), as tests of what is true."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from usblkit import fisher, formation
from usblkit.usbl import UsblArray

K = 2 * math.pi * 10e3 * 0.04 / 1500.0


def brute_spread(phi: np.ndarray) -> float:
    return sum(math.sin(a - b) ** 2 for a, b in itertools.combinations(phi, 2))


def test_ring_positions_and_broadcasting() -> None:
    phi = np.array([0.0, math.pi / 2, math.pi])
    auv = formation.ring(azimuths=phi, horizontal_distance=100.0, depth=800.0)
    assert_allclose(auv, [[100, 0, 800], [0, 100, 800], [-100, 0, 800]], atol=1e-12)
    auv = formation.ring(
        azimuths=phi, horizontal_distance=[100.0, 200.0, 300.0], depth=800.0, center=(5.0, 6.0)
    )
    assert_allclose(auv[2], [-295.0, 6.0, 800.0], atol=1e-12)
    grid = formation.ring(
        azimuths=phi, horizontal_distance=np.arange(4.0)[:, None], depth=np.ones((4, 1))
    )
    assert grid.shape == (4, 3, 3)
    with pytest.raises(ValueError, match="depth"):
        formation.ring(azimuths=phi, horizontal_distance=1.0, depth=-1.0)
    with pytest.raises(ValueError, match="horizontal_distance"):
        formation.ring(azimuths=phi, horizontal_distance=-1.0, depth=1.0)
    with pytest.raises(ValueError, match="azimuths must have shape"):
        formation.ring(azimuths=0.0, horizontal_distance=1.0, depth=1.0)
    with pytest.raises(ValueError, match="center must have shape"):
        formation.ring(azimuths=phi, horizontal_distance=1.0, depth=1.0, center=1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-10.0, 10.0), min_size=1, max_size=8))
def test_spread_identity(phis) -> None:
    phi = np.array(phis)
    m = phi.size
    F = formation.spread(phi)
    assert_allclose(F, brute_spread(phi), rtol=1e-10, atol=1e-10 * m * m)
    assert -1e-12 <= F <= m * m / 4 + 1e-12
    # invariant under rotation and under phi_k -> phi_k + pi
    assert_allclose(formation.spread(phi + 0.3), F, atol=1e-10 * m * m)
    assert_allclose(formation.spread(phi + math.pi * (np.arange(m) % 2)), F, atol=1e-10 * m * m)


def test_spread_vectorized() -> None:
    phi = np.random.default_rng(0).uniform(0, 7, size=(5, 4, 6))
    F = formation.spread(phi)
    assert F.shape == (5, 4)
    assert_allclose(F[3, 2], brute_spread(phi[3, 2]), rtol=1e-12)
    with pytest.raises(ValueError, match="azimuths must have shape"):
        formation.spread(1.0)


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5, 6])
def test_optimal_azimuths_reach_the_maximum(paper_array_sigma: Mapping[str, float], m: int) -> None:
    phi = formation.optimal_azimuths(m)
    assert phi.shape == (m,)
    F = brute_spread(phi)
    assert_allclose(F, m * m / 4 if m > 1 else 0.0, atol=1e-12)
    if 2 <= m <= 4:
        # brute-force grid over phi_2..phi_m (phi_1 = 0 by rotation invariance), step 180°/60
        g = np.arange(60) * (math.pi / 60)
        mesh = np.stack(np.meshgrid(*([g] * (m - 1)), indexing="ij"), axis=-1)
        cand = np.concatenate([np.zeros((*mesh.shape[:-1], 1)), mesh], axis=-1)
        best = float(formation.spread(cand).max())
        assert_allclose(best, m * m / 4, rtol=1e-12)  # the grid contains k·180°/m
        assert best <= F + 1e-12
    if m >= 2:
        # scipy multi-start at equal ranges finds the same det* = (K²/σ²)² m²(1 + s)²/(4 S⁴)
        p, z = 900.0, 800.0
        res = formation.optimize_formation(
            horizontal_distances=np.full(m, p), depths=np.full(m, z), **paper_array_sigma
        )
        S2 = p * p + z * z
        s = (z * z / S2) ** 2
        det_star = (K**2 / 0.01**2) ** 2 * m * m * (1 + s) ** 2 / (4 * S2**2)
        assert_allclose(res.determinant, det_star, rtol=1e-10)
        assert_allclose(formation.spread(res.azimuths), m * m / 4, rtol=1e-10)
        assert_allclose(res.pair_fraction, 1.0, rtol=1e-10)


def test_m1_best_directly_below(paper_array_sigma: Mapping[str, float]) -> None:
    z = 800.0
    p = np.linspace(0.0, 3000.0, 301)
    J = fisher.fisher_information_ring(p, z, [0.0], **paper_array_sigma)
    det = fisher.determinant(J)
    assert int(np.argmax(det)) == 0
    # det J_1 = (K²/σ²)² sin⁴γ / S⁴ (§3.3 of [1], correct as printed)
    S2 = p * p + z * z
    assert_allclose(det, (K**2 / 0.01**2) ** 2 * (z * z / S2) ** 2 / S2**2, rtol=1e-12)


def test_m3_theta_optima_60_and_120(paper_array_sigma: Mapping[str, float]) -> None:
    theta = np.deg2rad(np.arange(1, 180, 0.5))
    F = formation.spread(formation.azimuths_m3(theta))
    assert_allclose(formation.spread(formation.azimuths_m3(np.deg2rad([60.0, 120.0]))), 2.25)
    assert_allclose(formation.spread(formation.azimuths_m3(np.deg2rad(90.0))), 2.0)
    best = np.rad2deg(theta[np.isclose(F, F.max(), rtol=1e-12)])
    assert_allclose(best, [60.0, 120.0])
    # ...and the det over (p, theta) at z = 800 m peaks there for every p > 0 (Fig. 8)
    p = np.linspace(100.0, 3000.0, 30)
    dets = np.array(
        [
            fisher.determinant(fisher.fisher_information_ring(p, 800.0, phi, **paper_array_sigma))
            for phi in formation.azimuths_m3(theta)
        ]
    )
    arg = np.rad2deg(theta[np.argmax(dets, axis=0)])
    assert np.all(np.isclose(arg, 60.0) | np.isclose(arg, 120.0))


@settings(max_examples=50, deadline=None)
@given(st.floats(-2 * math.pi, 2 * math.pi))
def test_refuted_m4_claim_spread_is_4_for_every_theta(theta: float) -> None:
    """SPEC §4 erratum: with alpha12 = alpha34 = 90°, F ≡ 4 = m²/4 for all alpha13 = theta,
    so det J_4 does not depend on theta: the paper's "optimum at 90°" (Fig. 9) and the
    difference between its Figs. 5(c) and 5(d) cannot be reproduced."""
    phi = formation.azimuths_m4(theta)
    assert_allclose(formation.spread(phi), 4.0, atol=1e-12)
    assert_allclose(brute_spread(phi), 4.0, atol=1e-12)


def test_refuted_m4_claim_maps_identical(paper_array_sigma: Mapping[str, float]) -> None:
    p = np.linspace(0.0, 3000.0, 31)[:, None]
    z = np.linspace(10.0, 1000.0, 21)[None, :]
    maps = [
        fisher.log10_det(
            fisher.fisher_information_ring(p, z, formation.azimuths_m4(t), **paper_array_sigma)
        )
        for t in np.deg2rad([45.0, 90.0, 10.0])
    ]
    assert_allclose(maps[0], maps[1], rtol=1e-13)
    assert_allclose(maps[0], maps[2], rtol=1e-13)


def test_optimize_formation_unequal_ranges_vs_brute_force(
    paper_array_sigma: Mapping[str, float],
) -> None:
    p = np.array([200.0, 900.0, 1700.0])
    z = np.array([800.0, 600.0, 900.0])
    res = formation.optimize_formation(horizontal_distances=p, depths=z, **paper_array_sigma)
    assert res.azimuths[0] == 0.0
    assert np.all((res.azimuths >= 0) & (res.azimuths < math.pi))
    g = np.linspace(0.0, math.pi, 721)
    P2, P3 = np.meshgrid(g, g, indexing="ij")
    phi = np.stack([np.zeros_like(P2), P2, P3], axis=-1)
    det = fisher.det_closed_form(
        horizontal_distances=p, depths=z, azimuths=phi, **paper_array_sigma
    )
    assert res.determinant >= det.max() * (1 - 1e-12)
    assert_allclose(np.degrees(res.azimuths), [0.0, 90.0, 0.0], atol=1e-6)  # b_2 dominates
    assert_allclose(res.determinant, det.max(), rtol=1e-5)  # grid step 0.25°
    # independent evaluation of the optimum's det through the Cartesian FIM
    auv = formation.ring(azimuths=res.azimuths, horizontal_distance=p, depth=z)
    J = fisher.fisher_information(np.zeros(2), auv, **paper_array_sigma)
    assert_allclose(fisher.determinant(J), res.determinant, rtol=1e-12)
    assert_allclose(res.log10_det, math.log10(res.determinant), rtol=1e-15)


def test_optimize_formation_dominant_auv(paper_array_sigma: Mapping[str, float]) -> None:
    """When one b_k exceeds the sum of the others, sum b e^{2i phi} = 0 is unreachable:
    the optimum puts the others at 90° to it (hand-derived) and pair_fraction < 1."""
    p = np.array([300.0, 300.0, 250.0])
    z = np.array([100.0, 900.0, 900.0])  # b = (1 - s)/S²: 9.9e-6 vs 2.1e-7 and 2.0e-7
    res = formation.optimize_formation(horizontal_distances=p, depths=z, **paper_array_sigma)
    assert res.pair_fraction < 1.0
    assert_allclose(np.mod(res.azimuths[1:] - res.azimuths[0], math.pi), math.pi / 2, atol=1e-6)
    single = formation.optimize_formation(
        horizontal_distances=[500.0], depths=[800.0], **paper_array_sigma
    )
    assert_allclose(single.azimuths, [0.0])
    with pytest.raises(ValueError, match="n_starts"):
        formation.optimize_formation(
            horizontal_distances=p, depths=z, n_starts=0, **paper_array_sigma
        )
    with pytest.raises(ValueError, match="both be 0"):
        formation.optimize_formation(horizontal_distances=[0.0], depths=[0.0], **paper_array_sigma)
    with pytest.raises(ValueError, match=r"horizontal_distances must have shape \(m,\)"):
        formation.optimize_formation(
            horizontal_distances=np.ones((2, 2)), depths=1.0, **paper_array_sigma
        )
    with pytest.raises(ValueError, match="depths"):
        formation.optimize_formation(horizontal_distances=[1.0], depths=[-1.0], **paper_array_sigma)


def test_optimal_azimuths_validation() -> None:
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="m must be an integer"):
            formation.optimal_azimuths(bad)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- r_m


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("z", [50.0, 800.0])
def test_r_m_argmax_is_zero_and_det_strictly_decreasing(
    paper_array_sigma: Mapping[str, float], m: int, z: float
) -> None:
    assert (
        formation.r_m(azimuths=formation.optimal_azimuths(m), depth=z, **paper_array_sigma) == 0.0
    )
    p = np.linspace(0.0, 20 * z, 4001)
    rng = np.random.default_rng(m)
    for phi in (formation.optimal_azimuths(m), rng.uniform(0, math.pi, m), np.zeros(m)):
        det = fisher.determinant(fisher.fisher_information_ring(p, z, phi, **paper_array_sigma))
        assert np.all(np.diff(det) < 0)


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_r_m_det_fraction_closed_form(paper_array_sigma: Mapping[str, float], m: int) -> None:
    z, eta = 800.0, 0.5
    r = formation.r_m(
        azimuths=formation.optimal_azimuths(m),
        depth=z,
        policy="det_fraction",
        fraction=eta,
        **paper_array_sigma,
    )
    # t = z²/S²: det ratio = t⁴ for m = 1 (F = 0) and t²(1 + t²)²/4 at F = m²/4 (m >= 2)
    if m == 1:
        t = eta**0.25
    else:
        roots = np.roots([1.0, 0.0, 1.0, -2.0 * math.sqrt(eta)])  # t³ + t = 2 sqrt(eta)
        t = float(roots[np.abs(roots.imag) < 1e-12].real[0])
    assert_allclose(r, z * math.sqrt(1 / t - 1), rtol=1e-10)


@pytest.mark.parametrize("m", [1, 2, 3, 4])
def test_r_m_crlb_limit(paper_array_sigma: Mapping[str, float], m: int) -> None:
    z, limit = 800.0, 10.0
    phi = formation.optimal_azimuths(m)
    r = formation.r_m(
        azimuths=phi, depth=z, policy="crlb_limit", error_limit=limit, **paper_array_sigma
    )
    eps = fisher.point_error_bound(fisher.fisher_information_ring(r, z, phi, **paper_array_sigma))
    assert_allclose(eps, limit, rtol=1e-10)
    if m >= 2:  # eps² = 4σ²S²/(K² m (1 + s)) at the optimum: solve for S² by hand (bisection)
        lo, hi = z * z, 1e9
        for _ in range(200):
            S2 = 0.5 * (lo + hi)
            s = (z * z / S2) ** 2
            if 4 * 0.01**2 * S2 / (K**2 * m * (1 + s)) > limit**2:
                hi = S2
            else:
                lo = S2
        assert_allclose(r, math.sqrt(S2 - z * z), rtol=1e-9)
    # unreachable: the bound directly above already exceeds the limit
    with pytest.raises(ValueError, match="error_limit must be in"):
        formation.r_m(
            azimuths=phi, depth=z, policy="crlb_limit", error_limit=1.0, **paper_array_sigma
        )


def test_r_m_validation(paper_array_sigma: Mapping[str, float]) -> None:
    phi = formation.optimal_azimuths(3)
    with pytest.raises(ValueError, match="policy must be one of"):
        formation.r_m(azimuths=phi, depth=800.0, policy="best", **paper_array_sigma)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs error_limit"):
        formation.r_m(azimuths=phi, depth=800.0, policy="crlb_limit", **paper_array_sigma)
    with pytest.raises(ValueError, match="fraction"):
        formation.r_m(
            azimuths=phi, depth=800.0, policy="det_fraction", fraction=1.0, **paper_array_sigma
        )
    with pytest.raises(ValueError, match="depth"):
        formation.r_m(azimuths=phi, depth=0.0, **paper_array_sigma)
    with pytest.raises(ValueError, match="phase_noise"):
        formation.r_m(
            azimuths=phi,
            depth=800.0,
            array=UsblArray(10e3, 0.04, 1500.0),
            phase_noise=0.0,
        )
