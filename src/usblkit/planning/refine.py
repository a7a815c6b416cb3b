"""Continuous refinement of the contact angles of one visiting order (shrinking-window DP)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.planning.geometry import TWO_PI, contact_poses, leg_lengths
from usblkit.planning.graph import SearchProblem
from usblkit.planning.search import chain_dp

__all__ = ["refine_angles"]


def refine_angles(
    order: tuple[int, ...],
    angles: FloatArray,
    dirs: FloatArray,
    *,
    problem: SearchProblem,
    half_width: float,
    points: int = 17,
    min_width: float = 1e-8,
    max_iter: int = 60,
) -> tuple[float, FloatArray]:
    """Shrinking-window DP over the contact angles of one order (directions kept).

    ``problem`` gives the start and goal poses, the circles (centres [m], radii [m]), the
    turning radius [m] and, in avoid mode, the allowed penetration [m]; ``half_width`` is the
    initial half-width of every angle's window [rad].
    """
    start, goal, centres, radii = problem.start, problem.goal, problem.centres, problem.radii
    m = len(order)
    ctr = centres[list(order)]
    rad = radii[list(order)]
    dirs = np.asarray(dirs, dtype=float)
    theta = np.asarray(angles, dtype=float).copy()
    offsets = np.linspace(-1.0, 1.0, points)
    kw: dict[str, Any] = {"turning_radius": problem.rho}
    if problem.avoid:
        kw.update(centres=centres, radii=radii, tolerance=problem.tol)
    w = np.full(m, float(half_width))  # per-angle half-width of the window [rad]
    best = math.inf
    for _ in range(max_iter):
        grid = theta[:, None] + w[:, None] * offsets[None, :]  # (m, q)
        poses = contact_poses(ctr[:, None, :], rad[:, None], grid, dirs[:, None])  # (m, q, 3)
        q = points
        # one batched call: start -> layer 0, layer i -> layer i+1 (all q*q pairs), last -> goal
        a = np.concatenate(
            [
                np.broadcast_to(start, (q, 3)),
                np.broadcast_to(poses[:-1, :, None, :], (m - 1, q, q, 3)).reshape(-1, 3),
                poses[-1],
            ]
        )
        b = np.concatenate(
            [
                poses[0],
                np.broadcast_to(poses[1:, None, :, :], (m - 1, q, q, 3)).reshape(-1, 3),
                np.broadcast_to(goal, (q, 3)),
            ]
        )
        costs, _ = leg_lengths(a, b, **kw)
        s0, gl = costs[:q], costs[-q:]
        mats = costs[q:-q].reshape(m - 1, q, q)
        S0 = [s0] + [np.empty(0)] * (m - 1)
        G = [np.empty(0)] * (m - 1) + [gl]
        M = {(i, i + 1): mats[i] for i in range(m - 1)}
        length, nodes = chain_dp(tuple(range(m)), S0, M, G)
        if not math.isfinite(length):
            break
        theta = grid[np.arange(m), nodes]
        best = length
        # shrink the window of every angle whose optimum is inside it; keep (recentred) the
        # others, which are still moving
        inner = np.array([0 < n < points - 1 for n in nodes])
        w = np.where(inner, w / 4.0, w)
        if np.all(w < min_width):
            break
    return best, np.mod(theta, TWO_PI)
