"""Tests of the at-sea Fisher information (nuisance terms) in usblkit.fisher.

Oracles: the Schur complement of the augmented information (X, nu) with a Gaussian prior on
nu (Woodbury's identity, derived independently of the R + G Sigma Gᵀ form), the paper's J_k
as the special case, and Monte Carlo of the exact at-sea fix against the bound (ratio within
4 standard errors).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import fisher, ocean, usbl
from usblkit.usbl import UsblArray

ARRAY = {"frequency": 10e3, "spacing": 0.04}
SEA_ARRAY = UsblArray(sound_speed=1500.0, **ARRAY)  # its nominal c is not used at sea
MUNK = ocean.SoundSpeedProfile.munk(max_depth=2000.0, spacing=25.0)
ISO = ocean.SoundSpeedProfile.isovelocity(1500.0)


def test_nuisance_form_equals_schur_complement_of_augmented_information() -> None:
    rng = np.random.default_rng(3)
    H = rng.normal(size=(5, 6, 3))
    G = rng.normal(size=(5, 6, 4))
    A = rng.normal(size=(5, 6, 6))
    R = A @ np.swapaxes(A, -1, -2) + 6 * np.eye(6)
    B = rng.normal(size=(5, 4, 4))
    Sig = B @ np.swapaxes(B, -1, -2) + np.eye(4)
    J = fisher.fisher_information_with_nuisance(H, R, G, Sig)
    Ri = np.linalg.inv(R)
    Ht, Gt = np.swapaxes(H, -1, -2), np.swapaxes(G, -1, -2)
    Jxx, Jxn = Ht @ Ri @ H, Ht @ Ri @ G
    Jnn = Gt @ Ri @ G + np.linalg.inv(Sig)
    schur = Jxx - Jxn @ np.linalg.solve(Jnn, np.swapaxes(Jxn, -1, -2))
    assert_allclose(J, schur, rtol=1e-10)
    assert_allclose(fisher.fisher_information_with_nuisance(H, R), Jxx, rtol=1e-12)
    with pytest.raises(ValueError, match="both nuisance_jacobian and nuisance_covariance"):
        fisher.fisher_information_with_nuisance(H, R, G)


def test_sea_fisher_reduces_to_the_papers_per_auv_information() -> None:
    auv = np.array([[300.0, 100.0, 800.0], [-50.0, 900.0, 500.0]])
    J = fisher.sea_per_auv_fisher_information(
        [0.0, 0.0, 0.0], auv, profile=ISO, noise=usbl.MeasurementNoise(phase=0.01), depth="known",
        array=SEA_ARRAY,
    )  # fmt: skip
    ref = fisher.per_auv_fisher_information(
        np.zeros(2), auv, phase_noise=0.01, array=UsblArray(sound_speed=1500.0, **ARRAY)
    )
    assert_allclose(J, ref, rtol=1e-10)
    # with the travel time (sigma_T = sigma_t / 2, so sigma_S = c sigma_t / 2) and the depth
    # unknown: the paper's 3-D J_k (its state is the USV offset, H_usv = -H_auv: same J).
    # Zero attitude, Installation() and isovelocity water; rtol 1e-10: the at-sea J is
    # Hᵀ R⁻¹ H of the eigenray's Jacobian (1e-12, test_usbl_sea) through np.linalg.solve.
    paper_case = {"attitude": usbl.Attitude(0.0, 0.0, 0.0), "installation": usbl.Installation()}
    for depth in ("known", "unknown"):
        J = fisher.sea_per_auv_fisher_information(
            [0.0, 0.0, 0.0], auv, profile=ISO, noise=usbl.MeasurementNoise(phase=0.01, timing=2e-4),
            depth=depth, **paper_case, array=SEA_ARRAY,
        )  # fmt: skip
        ref = fisher.per_auv_fisher_information(
            np.zeros(2), auv, phase_noise=0.01, timing_noise=2e-4, depth=depth,
            array=UsblArray(sound_speed=1500.0, **ARRAY),
        )  # fmt: skip
        assert_allclose(J, ref, rtol=1e-10)
    with pytest.raises(ValueError, match="noise.phase must be in"):
        fisher.sea_per_auv_fisher_information(
            [0, 0, 0], auv, profile=ISO, noise=usbl.MeasurementNoise(), array=SEA_ARRAY
        )
    with pytest.raises(ValueError, match=r"noise.heading must be in \[0, inf\) rad"):
        usbl.MeasurementNoise(heading=-1.0)


def test_nuisance_only_adds_uncertainty() -> None:
    auv = np.array([[1500.0, 500.0, 800.0]])
    base = usbl.MeasurementNoise(phase=0.01, timing=1e-4)
    att = usbl.MeasurementNoise(phase=0.01, timing=1e-4, roll_pitch=0.002, heading=0.005,
                          misalignment=0.001, sound_speed=2.0)  # fmt: skip
    kw = {"profile": MUNK, "array": SEA_ARRAY}
    J0 = fisher.sea_per_auv_fisher_information([0, 0, 5.0], auv, noise=base, **kw)
    J1 = fisher.sea_per_auv_fisher_information([0, 0, 5.0], auv, noise=att, **kw)
    P0, P1 = np.linalg.inv(J0[0]), np.linalg.inv(J1[0])
    assert np.all(np.linalg.eigvalsh(P1 - P0) > -1e-9 * np.trace(P0))
    # a square H (3 measurements, 3 unknowns): J⁻¹ = H⁻¹ (R + G Σ Gᵀ) H⁻ᵀ, so the nuisance adds
    # exactly H⁻¹ G Σ Gᵀ H⁻ᵀ; and the heading term alone is ~ (σ_ψ p)² across the line of sight
    jac = usbl.sea_jacobian([0, 0, 5.0], auv, profile=MUNK, array=SEA_ARRAY)
    Hi = np.linalg.inv(jac.auv_position[0])
    G = fisher.sea_nuisance_jacobian(jac)[0]
    assert_allclose(P1 - P0, Hi @ G @ att.nuisance_covariance() @ G.T @ Hi.T, rtol=1e-8)
    g_h = Hi @ G[:, 2]
    assert_allclose(np.linalg.norm(g_h), np.hypot(1500.0, 500.0), rtol=1e-3)


def test_monte_carlo_of_the_sea_fix_meets_the_bound() -> None:
    """Exact fix (3 measurements, 3 unknowns) with phase, timing and attitude noise."""
    rng = np.random.default_rng(11)
    n = 4000
    ant = np.array([0.0, 0.0, -2.0])
    inst = usbl.Installation(lever_arm=(1.0, 0.5, -4.0))
    auv = np.array([[700.0, 300.0, 800.0]])
    noise = usbl.MeasurementNoise(phase=2e-3, timing=2e-5, roll_pitch=1e-3, heading=2e-3)
    kw = {"profile": MUNK, "installation": inst, "array": SEA_ARRAY}
    reported = (0.02, -0.01, 0.4)  # roll, pitch, heading [rad]
    att = {"attitude": usbl.Attitude(*reported)}
    J = fisher.sea_per_auv_fisher_information(ant, auv, noise=noise, **kw, **att)
    bound = float(np.trace(np.linalg.inv(J[0])))
    # truth: the vessel's real attitude differs from the reported one by the AHRS noise
    d_att = rng.normal(size=(n, 3)) * [noise.roll_pitch, noise.roll_pitch, noise.heading]
    true = {"attitude": usbl.Attitude(*(v + d_att[:, i] for i, v in enumerate(reported)))}
    m = usbl.sea_measurements(ant, auv, **kw, **true)
    dphi = m.phase_differences + noise.phase * rng.standard_normal((n, 1, 2))
    T = m.travel_time + 0.5 * noise.timing * rng.standard_normal((n, 1))
    fix = usbl.position_from_phases_and_time_at_sea(dphi, T, antenna_xyz=ant, **kw, **att)
    err2 = np.sum((fix[:, 0] - auv[0]) ** 2, axis=-1)
    ratio = err2.mean() / bound
    se = err2.std(ddof=1) / np.sqrt(n) / bound
    assert abs(ratio - 1.0) < 4 * se, (ratio, se)
