"""Kalman filter and RTS smoother against the batch least-squares (information-form) solution
of the same linear-Gaussian problem."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import smoothing


def random_problem(rng, T=25, n=4, p=2, batch=()):
    A = rng.normal(size=(*batch, T - 1, n, n))
    F = np.eye(n) + 0.2 * A
    B = rng.normal(size=(*batch, T - 1, n, n))
    Q = 0.1 * B @ np.swapaxes(B, -1, -2) + 0.05 * np.eye(n)
    H = rng.normal(size=(*batch, T, p, n))
    C = rng.normal(size=(*batch, T, p, p))
    R = 0.2 * C @ np.swapaxes(C, -1, -2) + 0.1 * np.eye(p)
    m0 = rng.normal(size=(*batch, n))
    D = rng.normal(size=(*batch, n, n))
    P0 = D @ np.swapaxes(D, -1, -2) + np.eye(n)
    u = rng.normal(size=(*batch, T - 1, n))
    z = rng.normal(size=(*batch, T, p))
    ok = rng.random((*batch, T)) > 0.3
    ok[..., 0] = False  # no fix at the first step either
    return dict(z=z, ok=ok, F=F, Q=Q, H=H, R=R, m0=m0, P0=P0, u=u)


def batch_solution(pr, upto=None):
    """Information form: minimise the quadratic cost over X = [x_0 .. x_{T-1}] directly."""
    z, ok, F, Q, H, R, m0, P0, u = (pr[k] for k in ("z", "ok", "F", "Q", "H", "R", "m0", "P0", "u"))
    T, n = z.shape[0], m0.shape[0]
    last = T if upto is None else upto + 1
    N = last * n
    Lam = np.zeros((N, N))
    eta = np.zeros(N)

    def blk(i):
        return slice(i * n, (i + 1) * n)

    W0 = np.linalg.inv(P0)
    Lam[blk(0), blk(0)] += W0
    eta[blk(0)] += W0 @ m0
    for k in range(last - 1):
        Wq = np.linalg.inv(Q[k])
        # residual x_{k+1} - F x_k - u: Jacobian [-F, I]
        J = np.zeros((n, N))
        J[:, blk(k)] = -F[k]
        J[:, blk(k + 1)] = np.eye(n)
        Lam += J.T @ Wq @ J
        eta += J.T @ Wq @ u[k]
    for k in range(last):
        if ok[k]:
            Wr = np.linalg.inv(R[k])
            J = np.zeros((H.shape[1], N))
            J[:, blk(k)] = H[k]
            Lam += J.T @ Wr @ J
            eta += J.T @ Wr @ z[k]
    cov = np.linalg.inv(Lam)
    X = np.linalg.solve(Lam, eta)
    means = X.reshape(last, n)
    covs = np.stack([cov[blk(k), blk(k)] for k in range(last)])
    return means, covs


def run(pr):
    f = smoothing.kalman_filter(
        pr["z"],
        available=pr["ok"],
        model=smoothing.StateSpaceModel(pr["F"], pr["Q"], pr["H"], pr["R"], control=pr["u"]),
        prior_mean=pr["m0"],
        prior_covariance=pr["P0"],
    )
    return f, smoothing.rts_smoother(f)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rts_equals_the_batch_least_squares_solution(seed):
    pr = random_problem(np.random.default_rng(seed))
    f, s = run(pr)
    means, covs = batch_solution(pr)
    assert_allclose(s.mean, means, rtol=1e-9, atol=1e-9 * np.abs(means).max())
    assert_allclose(s.covariance, covs, rtol=1e-9, atol=1e-9 * np.abs(covs).max())


def test_filter_equals_the_batch_solution_on_the_data_so_far():
    pr = random_problem(np.random.default_rng(7), T=12)
    f, _ = run(pr)
    for k in range(12):
        means, covs = batch_solution(pr, upto=k)
        assert_allclose(f.filtered_mean[k], means[-1], rtol=1e-9, atol=1e-9)
        assert_allclose(f.filtered_covariance[k], covs[-1], rtol=1e-9, atol=1e-9)


def test_smoother_batched_over_tracks_equals_one_at_a_time():
    rng = np.random.default_rng(3)
    problems = [random_problem(rng) for _ in range(3)]
    filtered = [run(pr)[0] for pr in problems]
    stacked = smoothing.FilterResult(
        *(
            np.stack([getattr(f, a) for f in filtered])
            for a in ("predicted_mean", "predicted_covariance", "filtered_mean",
                      "filtered_covariance", "transition")
        )
    )  # fmt: skip
    s = smoothing.rts_smoother(stacked)
    for b, pr in enumerate(problems):
        means, covs = batch_solution(pr)
        assert_allclose(s.mean[b], means, rtol=1e-9, atol=1e-9 * np.abs(means).max())
        assert_allclose(s.covariance[b], covs, rtol=1e-9, atol=1e-9 * np.abs(covs).max())


def test_bad_shapes_are_one_line_errors():
    pr = random_problem(np.random.default_rng(8))
    with pytest.raises(ValueError, match="transition and process_noise must have shape"):
        smoothing.kalman_filter(
            pr["z"], available=pr["ok"],
            model=smoothing.StateSpaceModel(pr["F"][1:], pr["Q"], pr["H"], pr["R"]),
            prior_mean=pr["m0"], prior_covariance=pr["P0"],
        )  # fmt: skip


def test_smoothed_covariance_never_exceeds_the_filtered():
    pr = random_problem(np.random.default_rng(4))
    f, s = run(pr)
    diff = f.filtered_covariance - s.covariance  # PSD
    assert np.all(np.linalg.eigvalsh(diff) > -1e-10)
    assert_allclose(s.mean[-1], f.filtered_mean[-1])


def test_constant_velocity_model_is_the_integrated_white_acceleration():
    """Q of the CV model = ∫_0^Δt e^{A s} G q Gᵀ e^{Aᵀ s} ds by quadrature."""
    dt, q = 2.5, 0.3
    F, Q = smoothing.constant_velocity(dt, acceleration_psd=q)
    s = np.linspace(0.0, dt, 20001)
    Phi = np.zeros((s.size, 4, 4))
    Phi[:, :2, :2] = Phi[:, 2:, 2:] = np.eye(2)
    Phi[:, :2, 2:] = s[:, None, None] * np.eye(2)
    G = np.zeros((4, 2))
    G[2:, :] = np.eye(2)
    integrand = Phi @ G @ G.T @ np.swapaxes(Phi, -1, -2) * q
    Q_num = np.trapezoid(integrand, s, axis=0)
    assert_allclose(Q, Q_num, rtol=1e-7, atol=1e-12)
    assert_allclose(F, Phi[-1], atol=1e-15)


def test_missing_measurements_may_be_nan():
    pr = random_problem(np.random.default_rng(5))
    pr["z"] = np.where(pr["ok"][:, None], pr["z"], np.nan)
    f, s = run(pr)
    assert np.all(np.isfinite(s.mean))
