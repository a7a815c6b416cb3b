"""Search over visiting orders on the layered graph: chain DP, Held–Karp, 2-opt/or-opt.

All three score a visiting order with the exact DP over the sampled contact poses
(:func:`chain_dp`); they differ in which orders they score.

References
----------
[3] M. Held, R. M. Karp, "A dynamic programming approach to sequencing problems",
    J. SIAM 10(1), 1962. doi:10.1137/0110015
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.planning.graph import Graph

__all__ = ["chain_dp", "held_karp", "heuristic_orders"]


def chain_dp(
    order: tuple[int, ...], S0: Sequence[FloatArray], M: Any, G: Sequence[FloatArray]
) -> tuple[float, list[int]]:
    """Exact DP along one visiting order; returns (length, node index per layer)."""
    cost = S0[order[0]]
    back = []
    for a, b in itertools.pairwise(order):
        cand = cost[:, None] + M[a, b]
        idx = np.argmin(cand, axis=0)
        cost = cand[idx, np.arange(cand.shape[1])]
        back.append(idx)
    total = cost + G[order[-1]]
    node = int(np.argmin(total))
    best = float(total[node])
    nodes = [node]
    for idx in reversed(back):
        node = int(idx[node])
        nodes.append(node)
    return best, nodes[::-1]


def held_karp(g: Graph, m: int) -> list[tuple[float, tuple[int, ...], list[int]]]:
    """Exact DP over (visited set, last circle, node); best route ending at each circle."""
    best: dict[tuple[int, int], tuple[FloatArray, FloatArray, FloatArray]] = {}
    for k in range(m):
        n = g.S0[k].size
        best[(1 << k, k)] = (g.S0[k], np.full(n, -1), np.full(n, -1))
    full = (1 << m) - 1
    for mask in range(1, full + 1):
        for k in range(m):
            entry = best.get((mask, k))
            if entry is None or not np.isfinite(entry[0]).any():
                continue
            ck = entry[0]
            for j in range(m):
                if mask & (1 << j):
                    continue
                cand = ck[:, None] + g.M[(k, j)]
                a = np.argmin(cand, axis=0)
                v = cand[a, np.arange(cand.shape[1])]
                key = (mask | (1 << j), j)
                if key not in best:
                    best[key] = (v, np.full(v.size, k), a)
                else:
                    cv, pc, pn = best[key]
                    better = v < cv
                    best[key] = (
                        np.where(better, v, cv),
                        np.where(better, k, pc),
                        np.where(better, a, pn),
                    )
    out = []
    for k in range(m):
        entry = best.get((full, k))
        if entry is None:
            continue
        total = entry[0] + g.G[k]
        b = int(np.argmin(total))
        if not np.isfinite(total[b]):
            continue
        seq: list[tuple[int, int]] = []
        mask, kk, bb = full, k, b
        while kk >= 0:
            seq.append((kk, bb))
            _, pc, pn = best[(mask, kk)]
            mask ^= 1 << kk
            kk, bb = int(pc[bb]), int(pn[bb])
        seq.reverse()
        out.append((float(total[b]), tuple(s[0] for s in seq), [s[1] for s in seq]))
    return sorted(out, key=lambda t: t[0])


def _fmin(a: FloatArray) -> float:
    return float(np.min(a)) if a.size else math.inf


def _greedy(first: int, D: FloatArray, m: int) -> tuple[int, ...]:
    """Nearest-neighbour order from circle ``first`` by the shortest leg between circles."""
    order = [first]
    while len(order) < m:
        rest = [j for j in range(m) if j not in order]
        order.append(min(rest, key=lambda j: D[order[-1], j]))
    return tuple(order)


def _moves(current: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Every 2-opt (segment reversal) and or-opt (move one circle) neighbour, in a fixed order."""
    m = len(current)
    moves: list[tuple[int, ...]] = []
    for i in range(m - 1):
        for j in range(i + 1, m):
            moves.append(current[:i] + current[i : j + 1][::-1] + current[j + 1 :])
    for i in range(m):
        others = current[:i] + current[i + 1 :]
        for j in range(m):
            if j != i:
                moves.append(others[:j] + (current[i],) + others[j:])
    return list(dict.fromkeys(moves))


def _local_search(g: Graph, seed: tuple[int, ...]) -> tuple[tuple[int, ...], float, list[int]]:
    """First-improvement descent over :func:`_moves` from ``seed``, until none improves."""
    current = seed
    cur_len, cur_nodes = chain_dp(current, g.S0, g.M, g.G)
    improved = True
    while improved:
        improved = False
        for cand in _moves(current):
            length, nodes = chain_dp(cand, g.S0, g.M, g.G)
            if length < cur_len * (1.0 - 1e-12):
                current, cur_len, cur_nodes = cand, length, nodes
                improved = True
                break
    return current, cur_len, cur_nodes


def heuristic_orders(
    g: Graph, m: int, extra_seeds: tuple[tuple[int, ...], ...] = ()
) -> list[tuple[float, tuple[int, ...], list[int]]]:
    """Nearest-neighbour starts (and ``extra_seeds``) + 2-opt / or-opt over orders, each order
    scored by the exact chain DP."""
    D0 = np.array([_fmin(g.S0[k]) for k in range(m)])
    D = np.full((m, m), np.inf)
    for (i, j), mat in g.M.items():
        D[i, j] = _fmin(mat)
    seeds = [_greedy(first, D, m) for first in range(m)]
    seeds.append(_greedy(int(np.argmin(D0)), D, m))
    seeds.extend(extra_seeds)
    results: dict[tuple[int, ...], tuple[float, list[int]]] = {}
    for seed in dict.fromkeys(seeds):
        current, cur_len, cur_nodes = _local_search(g, seed)
        results[current] = (cur_len, cur_nodes)
    out = [(v[0], k, v[1]) for k, v in results.items() if math.isfinite(v[0])]
    return sorted(out, key=lambda t: t[0])
