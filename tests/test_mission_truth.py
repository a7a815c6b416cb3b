"""Tests of usblkit.mission.truth: closed-form formation motion, Monte Carlo dead reckoning."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose

from usblkit import mission


def test_formation_trajectory_closed_form():
    auv = np.array([[0.0, 0.0, 100.0], [10.0, 0.0, 200.0]])
    t = np.array([0.0, 50.0, 150.0, 400.0])
    pos, task = mission.formation_trajectory(
        auv,
        t,
        waypoints=[(0.0, 0.0), (100.0, 0.0), (100.0, 100.0)],
        formation_speed=1.0,
        circle_radius=4.0,
        circle_speed=2.0,
    )
    # offset after 50 m: (50, 0); after 150 m: (100, 50); after 400 m: held at (100, 100)
    offsets = np.array([[0.0, 0.0], [50.0, 0.0], [100.0, 50.0], [100.0, 100.0]])
    assert_allclose(task, auv[None, :, :2] + offsets[:, None, :], atol=1e-12)
    theta = np.array([0.0, math.pi])[None, :] + 0.5 * t[:, None]  # omega = v/r = 0.5 rad/s
    expect = task + 4.0 * np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    assert_allclose(pos[..., :2], expect, atol=1e-12)
    assert_allclose(pos[..., 2], np.broadcast_to(auv[:, 2], (4, 2)))


def test_formation_speed_by_finite_differences():
    t = np.linspace(0.0, 20.0, 20001)
    pos, task = mission.formation_trajectory(
        [[0.0, 0.0, 50.0]],
        t,
        waypoints=[(0.0, 0.0), (0.0, 1000.0)],
        formation_speed=0.5,
        circle_radius=5.0,
        circle_speed=1.0,
    )
    rel = pos[:, 0, :2] - task[:, 0]
    v_rel = np.diff(rel, axis=0) / np.diff(t)[:, None]
    assert_allclose(np.hypot(*v_rel.T), 1.0, rtol=1e-6)  # speed along the circle
    v_task = np.diff(task[:, 0], axis=0) / np.diff(t)[:, None]
    assert_allclose(v_task, np.broadcast_to([0.0, 0.5], v_task.shape), atol=1e-9)


def test_dead_reckoning_variance_matches_closed_form():
    # stationary truth, N independent AUVs: e_n = e_0 + sum_i (dt b_i + q sqrt(dt) xi_i)
    n_auv, T, dt = 20000, 41, 0.5
    q, sb, qb, s0 = 0.3, 0.2, 0.05, 1.5
    model = mission.DeadReckoningModel(
        time_step=dt, random_walk=q, bias=sb, bias_walk=qb, initial_sigma=s0
    )
    dr = mission.dead_reckoning(np.zeros((T, n_auv, 2)), model=model, rng=np.random.default_rng(1))
    n = np.arange(T)
    # Var = s0^2 + q^2 dt n + dt^2 n^2 sb^2 + dt^3 qb^2 sum_{i,i'<n} min(i, i')
    var = (
        s0**2 + q**2 * dt * n + dt**2 * n**2 * sb**2 + dt**3 * qb**2 * (n - 1) * n * (2 * n - 1) / 6
    )
    sample = dr.positions.var(axis=1).mean(axis=-1)  # average of the two axes: 2N samples
    tol = 4.0 * math.sqrt(2.0 / (2 * n_auv))
    assert_allclose(sample, var, rtol=tol)
    assert_allclose(dr.bias.var(axis=1).mean(axis=-1), sb**2 + qb**2 * dt * n, rtol=tol)
