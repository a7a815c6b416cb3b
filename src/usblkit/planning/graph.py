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

__all__ = ["Graph", "SearchProblem", "build_graph", "reversed_nodes", "subset_tables"]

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


def _nodes(pb: SearchProblem, k: int, base: FloatArray) -> tuple[FloatArray, ...]:
    """Contact nodes of circle k on the angle grid ``base``: (angles, dirs, poses).

    Both directions of every kept angle, CCW first: node n and node (n + K/2) mod K are the same
    point with opposite headings (the reversal :func:`reversed_nodes` uses). In avoid mode the
    angles whose point lies inside another circle are dropped (both directions together).
    """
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
    return th, dr, poses


def reversed_nodes(n: int) -> Any:
    """Index of each node's reversal (same point, heading + π) among ``n`` nodes of a circle.

    A Dubins leg reversed (driven backwards, headings turned by π) is a Dubins leg of the same
    length, clearance and curvature, so ℓ(j_b → i_a) = ℓ(rev i_a → rev j_b): a leg matrix of
    (j, i) is the transposed matrix of (i, j) with both node orders reversed.
    """
    return (np.arange(n) + n // 2) % n


def _layers(pb: SearchProblem, base: FloatArray, with_bounds: bool) -> list[_Layer]:
    """Every circle's nodes and their end legs (start -> node, node -> goal) in one call each."""
    nodes = [_nodes(pb, k, base) for k in range(pb.n_circles)]
    poses = np.concatenate([p for _, _, p in nodes])
    split = np.cumsum([len(p) for _, _, p in nodes])[:-1]
    kw = pb.leg_kwargs()
    ends = np.concatenate([np.broadcast_to(pb.start, poses.shape), poses])
    to = np.concatenate([poses, np.broadcast_to(pb.goal, poses.shape)])
    n = len(poses)
    legs = leg_lengths(ends, to, **kw)[0]
    s0, g = np.split(legs[:n], split), np.split(legs[n:], split)
    lb_in: Sequence[FloatArray | None] = [None] * len(nodes)
    lb_out: Sequence[FloatArray | None] = lb_in
    if with_bounds:
        if pb.avoid:
            free = leg_lengths(ends, to, turning_radius=pb.rho)[0]
            lb_in, lb_out = np.split(free[:n], split), np.split(free[n:], split)
        else:
            lb_in, lb_out = s0, g
    return [
        _Layer(th, dr, p, s0[k], g[k], lb_in[k], lb_out[k]) for k, (th, dr, p) in enumerate(nodes)
    ]


def build_graph(pb: SearchProblem, samples: int, stride: int, bound: float) -> Graph:
    """The graph on every ``stride``-th of ``samples`` angles, legs pruned against ``bound``.

    Legs that cannot lie on a route shorter than ``bound`` are pruned: a route through the leg
    a → b is at least (shortest Dubins s → a) + (leg) + (shortest Dubins b → g), because the
    Dubins curve is the shortest curvature-bounded path between two poses (Dubins 1957).
    """
    base = TWO_PI * np.arange(0, samples, stride) / samples
    finite = math.isfinite(bound)
    layers = _layers(pb, base, finite)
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
    """Leg matrices of the needed circle pairs, capped by ``cap_total`` minus the end bounds.

    Each entry is :func:`leg_lengths` of its own pose pair, bit for bit (the search's route
    lengths are sums of them); only the pruning bounds use the reversal symmetry.
    """
    m = pb.n_circles
    needed = (
        list(itertools.pairwise(pb.fixed_order))
        if pb.fixed_order is not None
        else [(i, j) for i in range(m) for j in range(m) if i != j]
    )
    kw = pb.leg_kwargs()
    M: LegMatrices = {}
    for i, j in needed:
        cap = None if cap_total is None else _cap(cap_total, lb_in[i], lb_out[j])
        M[(i, j)] = leg_lengths(poses[i][:, None, :], poses[j][None, :, :], max_length=cap, **kw)[0]
    return M


def _cap(total: float, lb_in: FloatArray, lb_out: FloatArray) -> FloatArray:
    out: FloatArray = total - lb_in[:, None] - lb_out[None, :]
    return out


def _symmetric_pairs(
    poses: tuple[FloatArray, ...],
    m: int,
    cap_total: float | None,
    lb_in: list[FloatArray],
    lb_out: list[FloatArray],
    kw: Mapping[str, Any],
) -> LegMatrices:
    """Every ordered pair's leg matrix, each unordered pair evaluated once: (j, i) is (i, j)
    reversed (:func:`reversed_nodes`), each direction capped by its own bound.

    For the pruning bounds: a reversed leg's length is the same number evaluated in another
    order (equal to ~1e-15 relative, not bit for bit), which the pruning's slack of 1e-9 of
    the bound covers; the legs a route uses are evaluated directly (:func:`_leg_matrices`).
    """
    M: LegMatrices = {}
    for i in range(m):
        for j in range(i + 1, m):
            ri, rj = reversed_nodes(len(poses[i])), reversed_nodes(len(poses[j]))
            if cap_total is None:
                both = leg_lengths(poses[i][:, None, :], poses[j][None, :, :], **kw)[0]
                M[(i, j)], M[(j, i)] = both, both[ri][:, rj].T
                continue
            cap_ij = _cap(cap_total, lb_in[i], lb_out[j])
            cap_ji = _cap(cap_total, lb_in[j], lb_out[i])
            cap = np.maximum(cap_ij, cap_ji[rj][:, ri].T)
            both = leg_lengths(poses[i][:, None, :], poses[j][None, :, :], max_length=cap, **kw)[0]
            back = both[ri][:, rj].T
            M[(i, j)] = np.where(both <= cap_ij, both, np.inf)
            M[(j, i)] = np.where(back <= cap_ji, back, np.inf)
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
    Mt = _symmetric_pairs(poses, m, bound, lb_in, lb_out, {"turning_radius": pb.rho})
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
