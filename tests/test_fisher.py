"""Tests of usblkit.fisher against independent derivations.

Oracles: central finite differences of :func:`usblkit.usbl.phase_differences` (an independent
forward model), sympy, the Cauchy-Binet determinant, hand-derived optima and a Monte Carlo of
the known-depth ML estimator. The printed forms of Eqs. (25)-(28), (32) and (33) are evaluated
literally and shown to disagree with finite differences (the errata of SPEC §3).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from usblkit import acoustics, fisher, formation, usbl
from usblkit.usbl import UsblArray

SIGMA = 0.01
K = 2 * math.pi * 10e3 * 0.04 / 1500.0


def assert_matrices_close(actual, desired, rtol: float) -> None:
    """|actual - desired| <= rtol * max|desired| per matrix (entries may cancel to ~0)."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    assert actual.shape == desired.shape
    scale = np.abs(desired).max(axis=(-2, -1), keepdims=True)
    err = np.abs(actual - desired) / scale
    assert np.all(err <= rtol), float(err.max())


def random_geometry(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    usv = rng.uniform(-500.0, 500.0, size=2)
    auv = np.column_stack(
        [
            rng.uniform(-3000.0, 3000.0, m),
            rng.uniform(-3000.0, 3000.0, m),
            rng.uniform(50.0, 1000.0, m),
        ]
    )
    return usv, auv


def fd_jacobian(fun, x: np.ndarray, h: float) -> np.ndarray:
    """Central differences of fun (returns (..., r)) w.r.t. x (n,): (..., r, n)."""
    cols = []
    for e in np.eye(x.size):
        cols.append((fun(x + h * e) - fun(x - h * e)) / (2.0 * h))
    return np.stack(cols, axis=-1)


@pytest.fixture
def phases_of_usv(paper_array: UsblArray):
    """phases_of_usv(auv)(x): the phase differences as a function of the USV position x."""

    def phases(auv: np.ndarray):
        return lambda x: usbl.phase_differences(x, auv, array=paper_array)

    return phases


# ----------------------------------------------------------------------------- Jacobian


def test_jacobian_matches_central_differences(paper_array: UsblArray, phases_of_usv) -> None:
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        usv, auv = random_geometry(rng, 5)
        H = fisher.measurement_jacobian(usv, auv, array=paper_array)
        H_fd = fd_jacobian(phases_of_usv(auv), usv, h=1e-2)
        scale = np.abs(H_fd).max(axis=(-2, -1), keepdims=True)
        worst = max(worst, float(np.max(np.abs(H - H_fd) / scale)))
        assert_allclose(H, H_fd, rtol=0, atol=1e-6 * scale.max())
    assert worst < 1e-6, worst


def test_jacobian_matches_sympy() -> None:
    sp = pytest.importorskip("sympy")
    x, y, xk, yk, zk, Ks = sp.symbols("x y x_k y_k z_k K", real=True)
    S = sp.sqrt((xk - x) ** 2 + (yk - y) ** 2 + zk**2)
    h = sp.Matrix([Ks * (xk - x) / S, Ks * (yk - y) / S])
    H = h.jacobian(sp.Matrix([x, y]))
    u, v = xk - x, yk - y
    expected = -(Ks / S**3) * (S**2 * sp.eye(2) - sp.Matrix([u, v]) * sp.Matrix([[u, v]]))

    def zero(e: object) -> bool:
        # exact: one fraction in lowest terms (S**2 expands to the sum of squares), whose
        # numerator cancels to 0 (5 s of simplify() on the FIM product, now a tenth of a second)
        return bool(sp.cancel(sp.together(e)) == 0)

    assert all(zero(e) for e in H - expected)
    # FIM entries of SPEC §3 (sigma = 1)
    J = H.T * H
    assert zero(J[0, 0] - Ks**2 * ((v**2 + zk**2) ** 2 + u**2 * v**2) / S**6)
    assert zero(J[0, 1] + Ks**2 * (S**2 + zk**2) * u * v / S**6)
    assert not zero(J[0, 1] - Ks**2 * (S**2 + zk**2) * u * v / S**6)  # the test can fail
    # the printed Eq. (25) off-diagonal -K u v / S^3 is the negative of the true one
    assert zero(H[1, 0] - Ks * u * v / S**3)
    assert not zero(H[1, 0] + Ks * u * v / S**3)


def test_printed_eqs_25_26_disagree_with_fd(phases_of_usv) -> None:
    rng = np.random.default_rng(2)
    usv, auv = np.zeros(2), np.array([[400.0, 700.0, 800.0]])
    u, v, z = auv[0]
    S = math.sqrt(u * u + v * v + z * z)
    printed_dx = -K * np.array([v * v + z * z, u * v]) / S**3  # Eq. (25)
    printed_dy = -K * np.array([u * v, u * u + z * z]) / S**3  # Eq. (26)
    H_fd = fd_jacobian(phases_of_usv(auv), usv, h=1e-2)[0]
    assert_allclose(H_fd[0, 0], printed_dx[0], rtol=1e-8)  # diagonal right
    assert_allclose(H_fd[1, 1], printed_dy[1], rtol=1e-8)
    assert_allclose(H_fd[1, 0], -printed_dx[1], rtol=1e-8)  # off-diagonal: sign flipped
    assert_allclose(H_fd[0, 1], -printed_dy[0], rtol=1e-8)
    assert not np.isclose(H_fd[1, 0], printed_dx[1], rtol=0.5)
    del rng


# ----------------------------------------------------------------------------- FIM


def fd_fim(phases_of_usv, usv: np.ndarray, auv: np.ndarray, sigma: float) -> np.ndarray:
    H = fd_jacobian(phases_of_usv(auv), usv, h=1e-2)  # (m, 2, 2)
    return np.einsum("kij,kil->jl", H, H) / sigma**2


def test_fim_matches_finite_differences_and_per_auv_sum(
    phases_of_usv, paper_array: UsblArray
) -> None:
    rng = np.random.default_rng(3)
    for m in (1, 2, 4, 7):
        usv, auv = random_geometry(rng, m)
        J = fisher.fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array)
        Jk = fisher.per_auv_fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array)
        J_fd = fd_fim(phases_of_usv, usv, auv, SIGMA)
        assert_allclose(J, J_fd, rtol=1e-6, atol=1e-8 * np.abs(J_fd).max())
        assert_allclose(Jk.sum(axis=-3), J, rtol=1e-12)
        # the generic (batched-formation) path agrees with the blocked grid path
        J_generic = fisher.fisher_information(usv, auv[None], phase_noise=SIGMA, array=paper_array)[
            0
        ]
        assert_allclose(J_generic, J, rtol=1e-12)


def test_grid_path_blocks_and_broadcasting(paper_array: UsblArray) -> None:
    rng = np.random.default_rng(4)
    _, auv = random_geometry(rng, 4)
    usv = rng.uniform(-3000, 3000, size=(3, 7000, 2))  # > one block of 8192 points
    J = fisher.fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array)
    assert J.shape == (3, 7000, 2, 2)
    J_ref = fisher.per_auv_fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array).sum(
        -3
    )
    assert_matrices_close(J, J_ref, rtol=1e-13)
    # per-AUV sigma on the grid path
    sig = np.array([0.01, 0.02, 0.005, 0.03])
    J = fisher.fisher_information(usv[0, :5], auv, phase_noise=sig, array=paper_array)
    Jk = fisher.per_auv_fisher_information(usv[0, :5], auv, phase_noise=1.0, array=paper_array)
    assert_allclose(J, np.sum(Jk / sig[:, None, None] ** 2, axis=-3), rtol=1e-12)


def test_polar_form_matches_cartesian(paper_array: UsblArray) -> None:
    p, z, phi = 1234.0, 567.0, 0.7
    J_polar = fisher.per_auv_fisher_polar(
        horizontal_distance=p, depth=z, azimuth=phi, phase_noise=SIGMA, array=paper_array
    )
    auv = np.array([[p * math.cos(phi), p * math.sin(phi), z]])
    J = fisher.fisher_information(np.zeros(2), auv, phase_noise=SIGMA, array=paper_array)
    assert_allclose(J_polar, J, rtol=1e-12)
    # eigenvalues: radial K² s/(σ²S²), tangential K²/(σ²S²)
    S2 = p * p + z * z
    s = (z * z / S2) ** 2
    ev = np.linalg.eigvalsh(J)
    assert_allclose(ev, np.array([s, 1.0]) * K**2 / (SIGMA**2 * S2), rtol=1e-12)


def test_printed_eq27_28_off_diagonals_disagree_with_fd(phases_of_usv) -> None:
    auv = np.array([[400.0, 700.0, 800.0], [-900.0, 300.0, 600.0]])
    J_fd = fd_fim(phases_of_usv, np.zeros(2), auv, SIGMA)
    x, y, z = auv.T
    S2 = x * x + y * y + z * z
    c = K**2 / SIGMA**2
    printed_xx = np.sum(c * ((S2 - x * x) ** 2 + x * x * y * y) / S2**3)  # Eq. (27), right
    printed_xy = np.sum(c * ((S2 + z * z) ** 2 * x * y) / S2**3)  # Eq. (27), wrong
    assert_allclose(printed_xx, J_fd[0, 0], rtol=1e-7)
    assert not np.isclose(printed_xy, J_fd[0, 1], rtol=0.5)
    corrected_xy = -np.sum(c * (S2 + z * z) * x * y / S2**3)
    assert_allclose(corrected_xy, J_fd[0, 1], rtol=1e-7)
    # Eq. (28), first line: the diagonal lacks the (1 + cos 2 phi)/2 factor
    p2, phi = x * x + y * y, np.arctan2(y, x)
    line1_xx = c * np.sum((p2**2 - 2 * S2 * p2) * np.cos(2 * phi) / S2**3 + 1 / S2)
    line2_xx = c * np.sum((p2**2 - 2 * S2 * p2) * (1 + np.cos(2 * phi)) / (2 * S2**3) + 1 / S2)
    assert_allclose(line2_xx, J_fd[0, 0], rtol=1e-7)
    assert not np.isclose(line1_xx, J_fd[0, 0], rtol=0.05)
    # Eq. (28) off-diagonal (both lines): sign flipped, as in Eqs. (25)-(26)
    line2_xy = c * np.sum((2 * S2 * p2 - p2**2) * np.sin(2 * phi) / (2 * S2**3))
    assert_allclose(-line2_xy, J_fd[0, 1], rtol=1e-7)


# ----------------------------------------------------------------------------- determinants


def det_printed_eq32_line2(S2, s, phi, literal: bool) -> float:
    """Eq. (32), second line, as printed (literal) or with the two typos mended."""
    m = len(S2)
    first = np.sum(s / S2) if literal else np.sum(s / S2**2)
    pair, extra = 0.0, 0.0
    for i in range(m):
        for j in range(i + 1, m):
            a = phi[i] - phi[j]
            pair += (s[i] * s[j] + 1) * math.sin(a) ** 2 / (S2[i] * S2[j])
            extra += (s[i] + s[j]) * math.cos(a) ** 2 / (S2[i] * S2[j])
    return (K**2 / SIGMA**2) ** 2 * (first + pair + extra)


def test_det_closed_form_matches_fd_and_printed_eq32(phases_of_usv, paper_array: UsblArray) -> None:
    rng = np.random.default_rng(5)
    for m in (1, 2, 3, 5):
        p = rng.uniform(0.0, 3000.0, m)
        z = rng.uniform(100.0, 1000.0, m)
        phi = rng.uniform(0.0, 2 * math.pi, m)
        auv = np.column_stack([p * np.cos(phi), p * np.sin(phi), z])
        J_fd = fd_fim(phases_of_usv, np.zeros(2), auv, SIGMA)
        det_fd = float(np.linalg.det(J_fd))
        det = fisher.det_closed_form(
            horizontal_distances=p, depths=z, azimuths=phi, phase_noise=SIGMA, array=paper_array
        )
        assert_allclose(det, det_fd, rtol=1e-6)
        assert_allclose(fisher.determinant(J_fd), det_fd, rtol=1e-12)
        S2, s = p * p + z * z, (z * z / (p * p + z * z)) ** 2
        # Eq. (32) line 2 as printed: Σ s_k/S_k² (should be /S_k⁴), cos² term outside the sum
        assert not np.isclose(det_printed_eq32_line2(S2, s, phi, literal=True), det_fd, rtol=0.1)
        # mended (S_k⁴, both bracketed terms inside Σ_{i<j}) it is right: a typo, not a slip
        assert_allclose(det_printed_eq32_line2(S2, s, phi, literal=False), det_fd, rtol=1e-6)


def test_det_equal_range_and_printed_eq33(phases_of_usv, paper_array: UsblArray) -> None:
    p, z = 600.0, 800.0
    S2 = p * p + z * z
    s = (z * z / S2) ** 2
    for m in range(1, 7):
        for phi in (formation.optimal_azimuths(m), np.linspace(0.0, 1.0, m)):
            F = float(formation.spread(phi))
            auv = formation.ring(azimuths=phi, horizontal_distance=p, depth=z)
            det_fd = float(np.linalg.det(fd_fim(phases_of_usv, np.zeros(2), auv, SIGMA)))
            det = fisher.det_equal_range(
                horizontal_distance=p,
                depth=z,
                spread=F,
                n_auvs=m,
                phase_noise=SIGMA,
                array=paper_array,
            )
            assert_allclose(det, det_fd, rtol=1e-6)
            printed = (K**2 / SIGMA**2) ** 2 * (3 * m * s + (s + 1) ** 2 * F) / S2**2
            if F > 0:  # Eq. (33) as printed is wrong whenever the angular term is present
                assert abs(printed / det_fd - 1) > 1e-3  # FD agrees to 1e-6
    # optimum det* = (K²/σ²)² m²(1 + s)²/(4 S⁴) (SPEC §4)
    for m in range(2, 7):
        det = fisher.det_equal_range(
            horizontal_distance=p,
            depth=z,
            spread=m * m / 4,
            n_auvs=m,
            phase_noise=SIGMA,
            array=paper_array,
        )
        assert_allclose(
            det, (K**2 / SIGMA**2) ** 2 * m * m * (1 + s) ** 2 / (4 * S2**2), rtol=1e-12
        )


def test_ring_fim_matches_general_fim_on_a_grid(paper_array: UsblArray) -> None:
    p = np.linspace(0.0, 3000.0, 13)[:, None]
    z = np.linspace(10.0, 1000.0, 11)[None, :]
    for phi in (formation.optimal_azimuths(3), np.array([0.1, 0.5, 2.0, 2.1])):
        J_ring = fisher.fisher_information_ring(p, z, phi, phase_noise=SIGMA, array=paper_array)
        auv = formation.ring(azimuths=phi, horizontal_distance=p[..., None], depth=z[..., None])
        J = fisher.fisher_information(np.zeros(2), auv, phase_noise=SIGMA, array=paper_array)
        assert J_ring.shape == J.shape == (13, 11, 2, 2)
        assert_matrices_close(J_ring, J, rtol=1e-13)


def test_point_error_bound_at_the_optimum(paper_array: UsblArray) -> None:
    p, z = 700.0, 800.0
    S2 = p * p + z * z
    s = (z * z / S2) ** 2
    for m in range(2, 7):
        J = fisher.fisher_information_ring(
            p, z, formation.optimal_azimuths(m), phase_noise=SIGMA, array=paper_array
        )
        eps2 = 4 * SIGMA**2 * S2 / (K**2 * m * (1 + s))  # SPEC §4
        assert_allclose(fisher.point_error_bound(J) ** 2, eps2, rtol=1e-12)
        assert_allclose(fisher.log10_det(J), math.log10(np.linalg.det(J)), rtol=1e-12)


# ----------------------------------------------------------------------------- extensions


def forward_3d(auv: np.ndarray, *, ranges: bool, depths: bool):
    """Measurements of every AUV as a function of the 3-D USV array position (x, y, z_u)."""

    def h(X: np.ndarray) -> np.ndarray:
        u, v, w = auv[:, 0] - X[0], auv[:, 1] - X[1], auv[:, 2] - X[2]
        S = np.sqrt(u * u + v * v + w * w)
        out = [K * u / S, K * v / S]
        if ranges:
            out.append(S)
        if depths:
            out.append(w)
        return np.stack(out, axis=-1)

    return h


def fd_fim_weighted(h, X: np.ndarray, weights: np.ndarray) -> np.ndarray:
    H = fd_jacobian(h, X, h=1e-2)  # (m, r, n)
    return np.einsum("kri,r,krj->ij", H, weights, H)


def test_measured_range_extension_matches_fd(paper_array: UsblArray) -> None:
    rng = np.random.default_rng(6)
    sigma_t = 2e-5
    sigma_S = 1500.0 * sigma_t / 2
    usv, auv = random_geometry(rng, 3)

    def h(X):
        return forward_3d(auv, ranges=True, depths=False)(np.array([X[0], X[1], 0.0]))

    J_fd = fd_fim_weighted(h, usv, np.array([SIGMA**-2, SIGMA**-2, sigma_S**-2]))
    J = fisher.fisher_information(
        usv, auv, phase_noise=SIGMA, timing_noise=sigma_t, array=paper_array
    )
    assert_allclose(J, J_fd, rtol=1e-6)
    Jk = fisher.per_auv_fisher_information(
        usv, auv, phase_noise=SIGMA, timing_noise=sigma_t, array=paper_array
    )
    assert_allclose(Jk.sum(-3), J, rtol=1e-12)
    # SPEC form: adds cos²γ ûûᵀ/σ_S² per AUV
    J0 = fisher.per_auv_fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array)
    q = auv[:, :2] - usv
    S = np.linalg.norm(auv - np.append(usv, 0.0), axis=1)
    added = np.einsum("ki,kj->kij", q, q) / (S**2 * sigma_S**2)[:, None, None]
    assert_allclose(Jk, J0 + added, rtol=1e-10)


@pytest.mark.parametrize(("ranges", "depth_noise"), [(True, None), (True, 0.3), (False, 0.3)])
def test_unknown_depth_extension_matches_fd(
    paper_array: UsblArray, ranges: bool, depth_noise: float | None
) -> None:
    rng = np.random.default_rng(7)
    sigma_t = 1e-4
    usv, auv = random_geometry(rng, 4)
    h = forward_3d(auv, ranges=ranges, depths=depth_noise is not None)
    weights = [SIGMA**-2, SIGMA**-2]
    if ranges:
        weights.append((1500.0 * sigma_t / 2) ** -2)
    if depth_noise is not None:
        weights.append(depth_noise**-2)
    J_fd = fd_fim_weighted(h, np.append(usv, 0.0), np.array(weights))
    kw = {
        "timing_noise": sigma_t if ranges else None,
        "depth": "unknown",
        "depth_noise": depth_noise,
    }
    J = fisher.fisher_information(usv, auv, phase_noise=SIGMA, **kw, array=paper_array)
    Jk = fisher.per_auv_fisher_information(usv, auv, phase_noise=SIGMA, **kw, array=paper_array)
    assert J.shape == (3, 3)
    assert Jk.shape == (4, 3, 3)
    assert_allclose(J, J_fd, rtol=1e-6, atol=1e-9 * np.abs(J_fd).max())
    assert_allclose(Jk.sum(-3), J, rtol=1e-12)
    # the 2-D (depth known) FIM is the xy block of the 3-D phases(+range) FIM
    if depth_noise is None:
        J2 = fisher.fisher_information(
            usv, auv, phase_noise=SIGMA, timing_noise=sigma_t, array=paper_array
        )
        assert_allclose(J[:2, :2], J2, rtol=1e-12)
    C = fisher.crlb(J)
    assert_allclose(C @ J, np.eye(3), atol=1e-9)


def test_phases_only_unknown_depth_singular_per_auv_observable_shared(
    paper_array: UsblArray,
) -> None:
    rng = np.random.default_rng(8)
    usv, auv = random_geometry(rng, 3)
    with pytest.raises(ValueError, match="singular"):
        fisher.per_auv_fisher_information(
            usv, auv, phase_noise=SIGMA, depth="unknown", array=paper_array
        )
    with pytest.raises(ValueError, match="singular here"):  # m = 1: one line of sight
        fisher.fisher_information(
            usv, auv[:1], phase_noise=SIGMA, depth="unknown", array=paper_array
        )
    h = forward_3d(auv, ranges=False, depths=False)
    H = fd_jacobian(h, np.append(usv, 0.0), h=1e-2)  # (m, 2, 3)
    Jk = np.einsum("kri,krj->kij", H, H) / SIGMA**2
    # each AUV: rank 2, null vector along its line of sight
    for k in range(3):
        los = auv[k] - np.append(usv, 0.0)
        assert_allclose(Jk[k] @ los, 0.0, atol=1e-9 * np.abs(Jk[k]).max() * np.linalg.norm(los))
    # SPEC §3 says "singular"; true per AUV, but the SHARED 3-D offset is observable from
    # m >= 2 non-collinear lines of sight (triangulation): the summed FIM is non-singular,
    # and fisher_information returns it (see docs/errata.md).
    ev = np.linalg.eigvalsh(Jk.sum(0))
    assert ev[0] > 1e-6 * ev[-1]
    J = fisher.fisher_information(usv, auv, phase_noise=SIGMA, depth="unknown", array=paper_array)
    assert_allclose(J, Jk.sum(0), rtol=1e-6, atol=1e-9 * np.abs(J).max())
    # two AUVs on one line of sight from the USV (same bearing and elevation): singular
    d = auv[0] - np.append(usv, 0.0)
    collinear = np.stack([auv[0], np.append(usv, 0.0) + 2.0 * d])
    with pytest.raises(ValueError, match="non-collinear"):
        fisher.fisher_information(
            usv, collinear, phase_noise=SIGMA, depth="unknown", array=paper_array
        )


def test_snr_phase_noise_model(paper_array: UsblArray) -> None:
    link = acoustics.LinkBudget(
        source_level=190.0,
        target_strength=3.0,
        n_transducers=5,
        detection_threshold=10.0,  # not used: the SNR is the echo margin with DT = 0
        frequency=10e3,
        wind_speed=0.2,
        shipping=0.5,
    )
    model = fisher.SnrPhaseNoise(link=link, n_samples=100)
    usv = np.array([[0.0, 0.0], [500.0, -200.0]])
    auv = np.array([[300.0, 400.0, 800.0], [-1500.0, 100.0, 700.0], [2500.0, 0.0, 900.0]])
    S = usbl.slant_range(usv, auv)
    # hand-evaluated link budget: EM with DT = 0 (Eq. 1, corrected Eq. 2)
    tl = 20 * np.log10(S) + acoustics.thorp_absorption(10e3) * S / 1000
    nl = acoustics.noise_spectrum_level(10e3, wind_speed=0.2, shipping=0.5)
    snr = 190 + 3 + 10 * math.log10(5) - nl - 2 * tl
    sigma = np.sqrt(2 / (100 * 10 ** (snr / 10)))
    assert_allclose(model.sigma(S), sigma, rtol=1e-12)
    Jk = fisher.per_auv_fisher_information(usv, auv, phase_noise=model, array=paper_array)
    J1 = fisher.per_auv_fisher_information(usv, auv, phase_noise=1.0, array=paper_array)
    assert_allclose(Jk, J1 / sigma[..., None, None] ** 2, rtol=1e-12)
    J = fisher.fisher_information(usv, auv, phase_noise=model, array=paper_array)
    assert_allclose(J, Jk.sum(-3), rtol=1e-12)
    Jr = fisher.fisher_information_ring(
        1000.0, 800.0, formation.optimal_azimuths(3), phase_noise=model, array=paper_array
    )
    auvr = formation.ring(
        azimuths=formation.optimal_azimuths(3), horizontal_distance=1000.0, depth=800.0
    )
    J_gen = fisher.fisher_information(np.zeros(2), auvr, phase_noise=model, array=paper_array)
    assert_matrices_close(Jr, J_gen, rtol=1e-13)


# ----------------------------------------------------------------------------- per-AUV view


def test_per_auv_view_does_not_depend_on_formation_angles(paper_array: UsblArray) -> None:
    p, z = 1500.0, 800.0
    traces, dets = [], []
    for phi in (formation.optimal_azimuths(3), np.array([0.0, 0.1, 0.2]), np.zeros(3)):
        auv = formation.ring(azimuths=phi, horizontal_distance=p, depth=z)
        Jk = fisher.per_auv_fisher_information(
            np.zeros(2), auv, phase_noise=SIGMA, array=paper_array
        )
        C = fisher.per_auv_crlb(Jk)
        traces.append(np.trace(C, axis1=-2, axis2=-1))
        dets.append(
            fisher.determinant(
                fisher.fisher_information(np.zeros(2), auv, phase_noise=SIGMA, array=paper_array)
            )
        )
        B = fisher.block_diagonal(Jk)
        assert B.shape == (6, 6)
        assert_allclose(np.linalg.inv(B)[2:4, 2:4], C[1], rtol=1e-10)
        assert_allclose(B[0:2, 2:4], 0.0)
    assert_allclose(np.array(traces), traces[0][None].repeat(3, 0), rtol=1e-12)
    assert dets[0] > 1.5 * dets[2]  # ...whereas the shared-unknown J_m does


# ----------------------------------------------------------------------------- Monte Carlo


def test_known_depth_ml_estimator_meets_the_per_auv_crlb(paper_array: UsblArray) -> None:
    """The ML estimator (x, y) = z (a, b)/sqrt(1 - a² - b²) vs J_k⁻¹ (asymptotically efficient)."""
    rng = np.random.default_rng(9)
    n = 20000
    auv = np.array([[1200.0, -700.0, 800.0]])
    noise = usbl.MeasurementNoise(phase=SIGMA)
    meas = usbl.simulate_measurements(
        np.zeros(2), auv, noise=noise, rng=rng, size=n, array=paper_array
    )
    est = usbl.position_from_phases_and_depth(meas.phase_differences, auv[:, 2], array=paper_array)
    cov = np.cov(est[:, 0, :].T)
    C = fisher.crlb(
        fisher.fisher_information(np.zeros(2), auv, phase_noise=SIGMA, array=paper_array)
    )
    tol = 4 * math.sqrt(2 / n)
    assert_allclose(np.trace(cov), np.trace(C), rtol=tol)
    assert_allclose(np.diag(cov), np.diag(C), rtol=tol)


def test_shared_unknown_gauss_newton_meets_j_m(paper_array: UsblArray) -> None:
    """ML (Gauss-Newton) of the shared 2-D unknown from m AUVs vs J_m⁻¹ (the paper's metric)."""
    rng = np.random.default_rng(10)
    n = 20000
    usv_true = np.array([50.0, -30.0])
    auv = formation.ring(
        azimuths=np.array([0.2, 1.1, 2.5]),
        horizontal_distance=[900.0, 1400.0, 600.0],
        depth=[800.0, 700.0, 900.0],
    )
    noise = usbl.MeasurementNoise(phase=SIGMA)
    Z = usbl.simulate_measurements(usv_true, auv, noise=noise, rng=rng, size=n, array=paper_array)
    X = np.broadcast_to(usv_true, (n, 2)).copy()
    for _ in range(5):
        H = fisher.measurement_jacobian(X, auv, array=paper_array)  # (n, m, 2, 2)
        r = Z.phase_differences - usbl.phase_differences(X, auv, array=paper_array)  # (n, m, 2)
        A = np.einsum("nkij,nkil->njl", H, H)
        g = np.einsum("nkij,nki->nj", H, r)
        X = X + np.linalg.solve(A, g[..., None])[..., 0]
    cov = np.cov((X - usv_true).T)
    C = fisher.crlb(fisher.fisher_information(usv_true, auv, phase_noise=SIGMA, array=paper_array))
    tol = 4 * math.sqrt(2 / n)
    assert_allclose(np.trace(cov), np.trace(C), rtol=tol)
    assert_allclose(np.linalg.det(cov), np.linalg.det(C), rtol=2 * tol)


# ----------------------------------------------------------------------------- properties


angles = st.floats(0.0, 2 * math.pi, allow_nan=False)
coords = st.floats(-3000.0, 3000.0, allow_nan=False)
depths = st.floats(1.0, 1000.0, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.tuples(coords, coords, depths), min_size=1, max_size=6),
    st.tuples(coords, coords),
    angles,
)
def test_fim_symmetric_psd_and_rotation_invariant(paper_array: UsblArray, auvs, usv, rot) -> None:
    auv = np.array(auvs)
    usv = np.array(usv)
    J = fisher.fisher_information(usv, auv, phase_noise=SIGMA, array=paper_array)
    assert_allclose(J, np.swapaxes(J, -1, -2), rtol=0, atol=0)
    ev = np.linalg.eigvalsh(J)
    assert ev[0] >= -1e-12 * ev[-1]
    # rotate the formation about the USV
    c, s = math.cos(rot), math.sin(rot)
    R = np.array([[c, -s], [s, c]])
    rel = (auv[:, :2] - usv) @ R.T
    auv_rot = np.column_stack([usv + rel, auv[:, 2]])
    J_rot = fisher.fisher_information(usv, auv_rot, phase_noise=SIGMA, array=paper_array)
    # the explicit det of a near-singular J (shallow AUV, s = sin⁴γ ≈ 0) carries an absolute
    # rounding error ~ eps * trace²: allow that, not a looser relative tolerance
    tr2 = np.trace(J) ** 2
    assert_allclose(fisher.determinant(J_rot), fisher.determinant(J), rtol=1e-9, atol=1e-14 * tr2)
    assert_allclose(J_rot, R @ J @ R.T, rtol=1e-9, atol=1e-12 * abs(J).max())


@settings(max_examples=40, deadline=None)
@given(
    st.floats(1e3, 30e3),
    st.floats(0.005, 0.05),
    st.floats(1e-4, 0.1),
    st.floats(1400.0, 1600.0),
)
def test_fim_scales_as_fd_over_sigma_c_squared(f, d, sigma, c) -> None:
    assume(d < c / (2 * f))  # no phase ambiguity
    auv = np.array([[300.0, 400.0, 800.0], [-900.0, 50.0, 500.0]])
    J = fisher.fisher_information(np.zeros(2), auv, array=UsblArray(f, d, c), phase_noise=sigma)
    J_ref = fisher.fisher_information(
        np.zeros(2), auv, phase_noise=1.0, array=UsblArray(1e3, 0.01, 1500.0)
    )
    factor = (f * d / (sigma * c)) ** 2 / (1e3 * 0.01 / 1500.0) ** 2
    assert_allclose(J, factor * J_ref, rtol=1e-10)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-10.0, 10.0), min_size=6, max_size=6))
def test_inverse_round_trip(entries) -> None:
    # SPD 2x2 and 3x3 from L Lᵀ + I (condition number <= ~300)
    a, b, c, d, e, f = entries
    L2 = np.array([[a, 0.0], [b, c]])
    J2 = L2 @ L2.T + np.eye(2)
    assert_allclose(fisher.crlb(J2) @ J2, np.eye(2), atol=1e-12)
    L3 = np.array([[a, 0.0, 0.0], [b, c, 0.0], [d, e, f]])
    J3 = L3 @ L3.T + np.eye(3)
    assert_allclose(fisher.crlb(J3) @ J3, np.eye(3), atol=1e-11)
    assert_allclose(fisher.determinant(J3), np.linalg.det(J3), rtol=1e-10)


# ----------------------------------------------------------------------------- validation


def test_snr_phase_noise_validation() -> None:
    base = {
        "source_level": 190.0,
        "target_strength": 3.0,
        "n_transducers": 5,
        "detection_threshold": 10.0,
        "frequency": 10e3,
        "wind_speed": 0.2,
        "shipping": 0.5,
    }
    for name, bad in (("shipping", 1.5), ("wind_speed", -1.0), ("frequency", 0.0)):
        with pytest.raises(ValueError, match=name):
            acoustics.LinkBudget(**{**base, name: bad})
    link = acoustics.LinkBudget(**base)
    with pytest.raises(ValueError, match="n_samples"):
        fisher.SnrPhaseNoise(link=link, n_samples=0.5)
    with pytest.raises(ValueError, match="link must be a LinkBudget"):
        fisher.SnrPhaseNoise(link=base, n_samples=100)  # type: ignore[arg-type]
    # the paper's SL = 500 dB gives SNR > 300 dB: refused, as documented
    paper = fisher.SnrPhaseNoise(link=replace(link, source_level=500.0), n_samples=100)
    with pytest.raises(ValueError, match="snr_db"):
        paper.sigma(800.0)


def test_validation_errors(paper_array: UsblArray) -> None:
    usv, auv = np.zeros(2), np.array([[100.0, 0.0, 800.0]])
    with pytest.raises(ValueError, match="phase_noise"):
        fisher.fisher_information(usv, auv, phase_noise=0.0, array=paper_array)
    with pytest.raises(ValueError, match="phase_noise"):
        fisher.fisher_information(usv, auv, phase_noise=-1.0, array=paper_array)
    with pytest.raises(ValueError, match="phase_noise must broadcast"):
        fisher.fisher_information(usv, auv[None], phase_noise=[0.1, 0.2], array=paper_array)
    with pytest.raises(ValueError, match="timing_noise"):
        fisher.fisher_information(usv, auv, phase_noise=0.1, timing_noise=0.0, array=paper_array)
    with pytest.raises(ValueError, match="depth must be one of"):
        fisher.fisher_information(usv, auv, phase_noise=0.1, depth="maybe", array=paper_array)
    with pytest.raises(ValueError, match="depth_noise applies only"):
        fisher.fisher_information(usv, auv, phase_noise=0.1, depth_noise=0.1, array=paper_array)
    with pytest.raises(ValueError, match="spacing must be in"):
        fisher.fisher_information(usv, auv, phase_noise=0.1, array=UsblArray(10e3, 0.08, 1500.0))
    with pytest.raises(ValueError, match="auv_xyz must have shape"):
        fisher.fisher_information(usv, auv[0], phase_noise=0.1, array=paper_array)
    with pytest.raises(ValueError, match="usv_xy must have shape"):
        fisher.measurement_jacobian(np.zeros(3), auv, array=paper_array)
    with pytest.raises(ValueError, match="slant range 0"):
        fisher.fisher_information(
            usv, np.array([[0.0, 0.0, 0.0]]), phase_noise=0.1, array=paper_array
        )
    with pytest.raises(ValueError, match="slant range 0"):
        fisher.fisher_information(
            usv, np.array([[0.0, 0.0, 0.0]])[None], phase_noise=0.1, array=paper_array
        )
    with pytest.raises(ValueError, match="depth"):
        fisher.fisher_information(
            usv, np.array([[0.0, 0.0, -5.0]]), phase_noise=0.1, array=paper_array
        )
    with pytest.raises(ValueError, match="positive definite"):
        fisher.crlb(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="semi-definite"):
        fisher.log10_det(np.diag([1.0, -1.0]))
    assert fisher.log10_det(np.diag([1.0, 0.0])) == -np.inf
    with pytest.raises(ValueError, match=r"J must have shape"):
        fisher.determinant(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="J_k must have shape"):
        fisher.block_diagonal(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="azimuths must have shape"):
        fisher.fisher_information_ring(1.0, 1.0, [[0.0]], phase_noise=0.1, array=paper_array)
    with pytest.raises(ValueError, match="both be 0"):
        fisher.fisher_information_ring(0.0, 0.0, [0.0], phase_noise=0.1, array=paper_array)
    with pytest.raises(ValueError, match="horizontal_distance"):
        fisher.fisher_information_ring(-1.0, 1.0, [0.0], phase_noise=0.1, array=paper_array)
    with pytest.raises(ValueError, match="spread"):
        fisher.det_equal_range(
            horizontal_distance=1.0,
            depth=1.0,
            spread=3.0,
            n_auvs=2,
            phase_noise=0.1,
            array=paper_array,
        )
    with pytest.raises(ValueError, match="n_auvs"):
        fisher.det_equal_range(
            horizontal_distance=1.0,
            depth=1.0,
            spread=0.0,
            n_auvs=0,
            phase_noise=0.1,
            array=paper_array,
        )


# --------------------------------------------------------------------------------------------
# Fused determinant path: bitwise the matrix path


@pytest.mark.parametrize("timing_noise", [None, 2e-4])
def test_information_determinant_is_bitwise_determinant_of_fisher_information(
    timing_noise, paper_array
):
    rng = np.random.default_rng(3)
    usv = rng.uniform(-2000.0, 2000.0, (37, 29, 2))  # 1073 points: several 256-point blocks
    auv = np.column_stack([rng.uniform(-500, 500, (4, 2)), rng.uniform(50, 900, 4)])
    kw = {"array": paper_array, "phase_noise": np.array([0.01, 0.02, 0.01, 0.005])}
    ref = fisher.determinant(fisher.fisher_information(usv, auv, timing_noise=timing_noise, **kw))
    got = fisher.information_determinant(usv, auv, timing_noise=timing_noise, **kw)
    np.testing.assert_array_equal(got, ref, strict=True)


def test_information_determinant_general_geometry_and_errors(paper_array):
    usv = np.zeros((3, 2))
    auv = np.array([[[100.0, 0.0, 800.0], [0.0, 200.0, 700.0]]] * 3)  # (3, m, 3): per point
    ref = fisher.determinant(
        fisher.fisher_information(usv, auv, array=paper_array, phase_noise=0.01)
    )
    got = fisher.information_determinant(usv, auv, array=paper_array, phase_noise=0.01)
    np.testing.assert_array_equal(got, ref)
    flat = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 5.0]])
    with pytest.raises(ValueError, match="slant range 0"):
        fisher.information_determinant(np.zeros((4, 2)), flat, array=paper_array, phase_noise=0.01)


@pytest.mark.parametrize("m", [1, 2, 3, 4, 6])
def test_log10_det_ring_is_bitwise_log10_det_of_the_ring_matrix(m, paper_array):
    p = np.linspace(0.0, 3000.0, 91)[:, None]
    z = np.linspace(0.0, 1000.0, 97)[None, :]
    p = np.where((p == 0.0) & (z == 0.0), 1.0, p)
    for phi in (formation.optimal_azimuths(m), np.zeros(m), np.linspace(0.0, 1.0, m)):
        ref = fisher.log10_det(
            fisher.fisher_information_ring(p, z, phi, array=paper_array, phase_noise=0.01)
        )
        got = fisher.log10_det_ring(p, z, phi, array=paper_array, phase_noise=0.01)
        np.testing.assert_array_equal(got, ref, strict=True)
    with pytest.raises(ValueError, match="not both be 0"):
        fisher.log10_det_ring(0.0, 0.0, phi, array=paper_array, phase_noise=0.01)
