"""The layered graph of the planner: contact nodes per circle and leg-cost matrices.

Each circle k carries a grid of contact angles θ × two directions (CCW, CW); in avoid mode the
nodes inside another circle are dropped. :func:`build_graph` costs every leg the search may use:
start -> nodes, nodes -> goal and, per ordered circle pair, nodes of i -> nodes of j, pruned
against an upper bound U on the route length (legs that cannot lie on a route shorter than U
cost +inf without being evaluated; see the package docstring for why this is exact).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.planning.geometry import TWO_PI, PlanningError, contact_poses, leg_lengths

__all__ = ["Graph", "SearchProblem", "build_graph", "subset_tables"]

LegMatrices = dict[tuple[int, int], FloatArray]


@dataclass(frozen=True)
class SearchProblem:
    """A validated planning problem as the search sees it (SI, radians)."""

    start: FloatArray  #: (3,) pose
    goal: FloatArray  #: (3,) pose
    centres: FloatArray  #: (m, 2) [m]
    radii: FloatArray  #: (m,) [m]
    rho: float  #: turning radius r_s [m]
    avoid: bool  #: never enter a circle
    tol: float  #: allowed penetration [m]
    fixed_order: tuple[int, ...] | None  #: visit in this order instead of searching
    exact: bool  #: Held–Karp over all orders (else the heuristic)
    seed_orders: tuple[tuple[int, ...], ...] = ()  #: extra starts of the heuristic

    @property
    def n_circles(self) -> int:
        """m."""
        return int(self.centres.shape[0])

    @property
    def method(self) -> str:
        """The search method, as reported in ``Route.info``."""
        if self.fixed_order is not None:
            return "fixed order"
        return "exact (Held-Karp)" if self.exact else "heuristic (nearest neighbour + 2-opt/or-opt)"

    @property
    def prunes_by_subset_bound(self) -> bool:
        """Whether the full grid prunes avoid-mode legs by the Held–Karp bound.

        Then the bound pass along the coarse order is not needed (see
        :func:`_pruned_avoid_matrices`); the one definition of the rule.
        """
        return self.avoid and self.exact and self.n_circles >= 3

    def leg_kwargs(self, avoid: bool | None = None) -> dict[str, Any]:
        """Keyword arguments of :func:`leg_lengths` (circles to avoid in avoid mode)."""
        kw: dict[str, Any] = {"turning_radius": self.rho}
        if self.avoid if avoid is None else avoid:
            kw.update(centres=self.centres, radii=self.radii, tolerance=self.tol)
        return kw


@dataclass(frozen=True)
class Graph:
    """Nodes and leg-cost matrices of the layered graph."""

    angles: tuple[FloatArray, ...]  #: per circle, contact angle of each node [rad]
    dirs: tuple[FloatArray, ...]  #: per circle, +1 CCW / -1 CW of each node
    poses: tuple[FloatArray, ...]  #: per circle, (n_k, 3) contact poses
    S0: tuple[FloatArray, ...]  #: start -> nodes of k [m]
    G: tuple[FloatArray, ...]  #: nodes of k -> goal [m]
    M: Mapping[tuple[int, int], FloatArray]  #: nodes of i -> nodes of j [m]


@dataclass(frozen=True)
class _Layer:
    """The nodes of one circle, their end legs and the lower bounds of those legs."""

    angles: FloatArray
    dirs: FloatArray
    poses: FloatArray
    from_start: FloatArray
    to_goal: FloatArray
    lb_in: FloatArray | None  # start -> node ignoring the circles (pruning only)
    lb_out: FloatArray | None


def _layer(pb: SearchProblem, k: int, base: FloatArray, with_bounds: bool) -> _Layer:
    """Contact nodes of circle k on the angle grid ``base`` (both directions), with end legs."""
    centres, radii, tol = pb.centres, pb.radii, pb.tol
    th = np.concatenate([base, base])
    dr = np.concatenate([np.ones(base.size), -np.ones(base.size)])
    poses = contact_poses(centres[k], radii[k], th, dr)
    if pb.avoid:
        gap = (
            np.hypot(
                poses[:, None, 0] - centres[None, :, 0], poses[:, None, 1] - centres[None, :, 1]
            )
            - radii[None, :]
        )
        gap[:, k] = 0.0
        keep = np.all(gap >= -tol, axis=1)
        if not keep.any():
            raise PlanningError(
                f"circle {k} (centre ({centres[k, 0]:g}, {centres[k, 1]:g}), radius "
                f"{radii[k]:g} m) lies entirely inside other circles: no contact point "
                f"avoids them",
                kind="enclosed",
                circle=k,
            )
        th, dr, poses = th[keep], dr[keep], poses[keep]
    kw = pb.leg_kwargs()
    s0 = leg_lengths(pb.start[None, :], poses, **kw)[0]
    g = leg_lengths(poses, pb.goal[None, :], **kw)[0]
    lb_in = lb_out = None
    if with_bounds:
        if pb.avoid:
            lb_in = leg_lengths(pb.start[None, :], poses, turning_radius=pb.rho)[0]
            lb_out = leg_lengths(poses, pb.goal[None, :], turning_radius=pb.rho)[0]
        else:
            lb_in, lb_out = s0, g
    return _Layer(th, dr, poses, s0, g, lb_in, lb_out)


def build_graph(pb: SearchProblem, samples: int, stride: int, bound: float) -> Graph:
    """The graph on every ``stride``-th of ``samples`` angles, legs pruned against ``bound``.

    Legs that cannot lie on a route shorter than ``bound`` are pruned: a route through the leg
    a → b is at least (shortest Dubins s → a) + (leg) + (shortest Dubins b → g), because the
    Dubins curve is the shortest curvature-bounded path between two poses (Dubins 1957).
    """
    m = pb.n_circles
    base = TWO_PI * np.arange(0, samples, stride) / samples
    finite = math.isfinite(bound)
    layers = [_layer(pb, k, base, finite) for k in range(m)]
    poses = tuple(ly.poses for ly in layers)
    S0 = tuple(ly.from_start for ly in layers)
    G = tuple(ly.to_goal for ly in layers)
    lb_in = [ly.lb_in for ly in layers if ly.lb_in is not None]  # all, or none (no bound)
    lb_out = [ly.lb_out for ly in layers if ly.lb_out is not None]
    slack = 1e-9 * bound if finite else 0.0
    if finite and pb.prunes_by_subset_bound:
        # collision checks only for legs that can still lie on a route shorter than the bound
        M = _pruned_avoid_matrices(pb, poses, S0, G, bound + slack, lb_in, lb_out)
    else:
        M = _leg_matrices(pb, poses, bound + slack if finite else None, lb_in, lb_out)
    return Graph(
        angles=tuple(ly.angles for ly in layers),
        dirs=tuple(ly.dirs for ly in layers),
        poses=poses,
        S0=S0,
        G=G,
        M=M,
    )


def _leg_matrices(
    pb: SearchProblem,
    poses: tuple[FloatArray, ...],
    cap_total: float | None,
    lb_in: list[FloatArray],
    lb_out: list[FloatArray],
) -> LegMatrices:
    """Leg matrices of the needed circle pairs, capped by ``cap_total`` minus the end bounds."""
    m = pb.n_circles
    needed = (
        list(itertools.pairwise(pb.fixed_order))
        if pb.fixed_order is not None
        else [(i, j) for i in range(m) for j in range(m) if i != j]
    )
    kw = pb.leg_kwargs()
    M: LegMatrices = {}
    for i, j in needed:
        cap = cap_total - lb_in[i][:, None] - lb_out[j][None, :] if cap_total is not None else None
        M[(i, j)] = leg_lengths(poses[i][:, None, :], poses[j][None, :, :], max_length=cap, **kw)[0]
    return M


def subset_tables(
    S0: Sequence[FloatArray], M: Mapping[tuple[int, int], FloatArray], m: int
) -> dict[tuple[int, int], FloatArray]:
    """Held–Karp values T[(mask, k)]: shortest chain from the start through exactly the circles
    of ``mask``, ending at each node of circle k (k in mask)."""
    full = (1 << m) - 1
    best: dict[tuple[int, int], FloatArray] = {(1 << k, k): S0[k] for k in range(m)}
    for mask in range(1, full):
        for k in range(m):
            ck = best.get((mask, k))
            if ck is None or not np.isfinite(ck).any():
                continue
            for j in range(m):
                if mask & (1 << j):
                    continue
                v = np.min(ck[:, None] + M[(k, j)], axis=0)
                key = (mask | (1 << j), j)
                cur = best.get(key)
                best[key] = v if cur is None else np.minimum(cur, v)
    return best


def _pruned_avoid_matrices(
    pb: SearchProblem,
    poses: tuple[FloatArray, ...],
    S0: tuple[FloatArray, ...],
    G: tuple[FloatArray, ...],
    bound: float,
    lb_in: list[FloatArray],
    lb_out: list[FloatArray],
) -> LegMatrices:
    """Avoid-mode leg matrices, collision-checked only where a route shorter than ``bound``
    could use the leg; +inf elsewhere (exact pruning).

    With ℓ the leg lengths ignoring the circles (never more than the avoid-mode lengths), a
    route that visits the circle set S (i last) before the leg a → b and the rest (j first)
    after it is at least F[S, i](a) + ℓ(a, b) + B[rest, j](b), with F and B the Held–Karp values
    over ℓ forward from the start and backward from the goal (the first and last legs with
    their avoid-mode lengths, which a route's first and last legs are); the minimum over S is
    the bound.
    """
    m = pb.n_circles
    Mt: LegMatrices = {}
    for i in range(m):
        for j in range(m):
            if i != j:
                cap = bound - lb_in[i][:, None] - lb_out[j][None, :]
                Mt[(i, j)] = leg_lengths(
                    poses[i][:, None, :],
                    poses[j][None, :, :],
                    turning_radius=pb.rho,
                    max_length=cap,
                )[0]
    F = subset_tables(S0, Mt, m)
    Mr = {(j, i): v.T for (i, j), v in Mt.items()}
    B = subset_tables(G, Mr, m)  # B[(mask, k)]: from k through mask (k first) to the goal
    full = (1 << m) - 1
    out: LegMatrices = {}
    kw = pb.leg_kwargs()
    for (i, j), lt in Mt.items():
        lb = np.full(lt.shape, np.inf)
        for before in range(1, full + 1):
            if not before & (1 << i) or before & (1 << j):
                continue
            f = F.get((before, i))
            b = B.get((full ^ before, j))
            if f is not None and b is not None:
                np.minimum(lb, f[:, None] + b[None, :], out=lb)
        need = np.isfinite(lt) & (lb + lt <= bound)
        mat = np.full(lt.shape, np.inf)
        ia, ib = np.nonzero(need)
        if ia.size:
            mat[ia, ib] = leg_lengths(poses[i][ia], poses[j][ib], **kw)[0]
        out[(i, j)] = mat
    return out
