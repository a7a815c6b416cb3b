"""Benchmark of the route planner: the §4.1 example and random instances.

Measures, in one run, for ``plan_route`` with its defaults (72 contact angles × 2 directions per
circle, exact Held–Karp search over orders for m ≤ 7, windowed-DP refinement):

* the paper example of §4.1 (avoid and touch mode): wall-clock time (best of 5) and length;
* random instances with m = 3, 5, 7 AUVs: time and length against a brute-force reference — a
  uniform grid of ``REF_SAMPLES[m]`` contact angles × 2 directions on every circle, every leg
  evaluated (no pruning), no refinement, every visiting order (itertools for m ≤ 5; for m = 7
  the exact Held–Karp DP over the same unpruned matrices, which the tests show equal to the
  per-order DP);
* the order heuristic (nearest neighbour + 2-opt/or-opt) against the exact search, m = 5…7.

Targets: §4.1 avoid <= 40 ms and m = 7 <= 0.4 s of CPU with the compiled kernels loaded,
length within 0.1 % of the brute-force optimum.
Run: ``.venv/bin/python benchmarks/bench_planning.py``.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
import time

import numpy as np

from _report import status, write_section
from usblkit import _kernels
from usblkit import planning as P
from usblkit.planning.graph import Graph
from usblkit.planning.search import held_karp
from usblkit.reproduce import paper_example

RS = 3.0
REF_SAMPLES = {3: 720, 5: 360, 7: 180}
N_INSTANCES = {3: 3, 5: 2, 7: 2}
HEUR_M = (5, 6, 7)
HEUR_INSTANCES = 6


def random_instance(rng: np.random.Generator, m: int) -> tuple[np.ndarray, ...]:
    """m separated AUV circles (r̂ ∈ [2, 5] m) in a box; start/goal ≥ 2.5 r_s outside them."""
    box = 20.0 * math.sqrt(m) + 20.0
    while True:
        c: list[tuple[float, float, float]] = []
        while len(c) < m:
            x, y, r = rng.uniform(0, box), rng.uniform(0, box), rng.uniform(2.0, 5.0)
            if all(math.hypot(x - a, y - b) > max(r, RS) + max(q, RS) + 1.0 for a, b, q in c):
                c.append((x, y, r))
        circ = np.array(c)
        s = np.r_[rng.uniform(0, box, 2), rng.uniform(-np.pi, np.pi)]
        g = np.r_[rng.uniform(0, box, 2), rng.uniform(-np.pi, np.pi)]
        R = np.maximum(circ[:, 2], RS)
        if all(np.all(np.hypot(*(p[:2] - circ[:, :2]).T) > R + 2.5 * RS) for p in (s, g)):
            return s, g, circ


def reference(s, g, circ, mode: str, samples: int) -> tuple[float, tuple[int, ...]]:
    """Brute-force grid optimum (see module docstring)."""
    m = len(circ)
    R = np.maximum(circ[:, 2], RS)
    kw: dict = {"turning_radius": RS}
    if mode == "avoid":
        kw.update(centres=circ[:, :2], radii=R, tolerance=1e-9 * max(R.max(), RS))
    th = 2 * np.pi * np.arange(samples) / samples
    TH, D = np.r_[th, th], np.r_[np.ones(samples), -np.ones(samples)]
    poses = [P.contact_poses(circ[k, :2], R[k], TH, D) for k in range(m)]
    S0 = [P.leg_lengths(s[None], poses[k], **kw)[0] for k in range(m)]
    G = [P.leg_lengths(poses[k], g[None], **kw)[0] for k in range(m)]
    rows = range(0, 2 * samples, 120)
    M = {
        (i, j): np.concatenate(
            [P.leg_lengths(poses[i][r : r + 120, None], poses[j][None], **kw)[0] for r in rows]
        )
        for i in range(m)
        for j in range(m)
        if i != j
    }
    if m <= 5:
        best = (math.inf, ())
        for order in itertools.permutations(range(m)):
            cost = S0[order[0]]
            for a, b in itertools.pairwise(order):
                cost = np.min(cost[:, None] + M[a, b], axis=0)
            total = float(np.min(cost + G[order[-1]]))
            if total < best[0]:
                best = (total, order)
        return best
    graph = Graph(angles=(), dirs=(), poses=tuple(poses), S0=tuple(S0), G=tuple(G), M=M)
    total, order, _ = held_karp(graph, m)[0]
    return total, order


def timed(fn, repeat: int = 1):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def cpu_best(fn, repeat: int = 7) -> float:  # type: ignore[no-untyped-def]
    """Best-of-``repeat`` CPU seconds of this process (robust to other jobs' load)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _cpu_times(pb) -> tuple[float, float, float]:  # type: ignore[no-untyped-def]
    """CPU seconds: §4.1 avoid, §4.1 touch, mean of the m = 7 avoid instances."""
    pb.plan(mode="avoid")  # warm up
    avoid = cpu_best(lambda: pb.plan(mode="avoid"))
    touch = cpu_best(lambda: pb.plan(mode="touch"))
    rng = np.random.default_rng(1000 + 7)
    m7 = []
    for _ in range(N_INSTANCES[7]):
        s, g, c = random_instance(rng, 7)
        m7.append(cpu_best(lambda s=s, g=g, c=c: P.plan_route(s, g, c, turning_radius=RS), 3))
    return avoid, touch, float(np.mean(m7))


FIRST_PLAN = """
import time
t0 = time.process_time()
from usblkit.reproduce import paper_example
pb = paper_example()
t1 = time.process_time()
pb.plan(mode="avoid")
t2 = time.process_time()
pb.plan(mode="avoid")
t3 = time.process_time()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def first_plan(repeat: int = 3) -> tuple[float, float, float]:
    """Fresh process, CPU, best of ``repeat``: imports, the first §4.1 avoid plan (loading the
    compiled clearance loop), the second plan."""
    runs = []
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, "-c", FIRST_PLAN], capture_output=True, text=True, check=True
        )
        runs.append(tuple(float(v) for v in out.stdout.split()))
    return tuple(min(r[i] for r in runs) for i in range(3))  # type: ignore[return-value]


def cpu_rows(pb) -> list[str]:  # type: ignore[no-untyped-def]
    """The planner's CPU-time rows: the §4.1 example and m = 7 instances, one run."""
    _kernels.compile_all()  # the compiled clearance loop, as in a process that has planned once
    load0 = os.getloadavg()[0]
    numpy_t = _cpu_times(pb)
    imports, first, second = first_plan()
    load1 = os.getloadavg()[0]
    rows = [
        "### CPU time",
        "",
        "`time.process_time` of this process with the compiled kernels loaded, best of 7",
        "(m = 7: best of 3 per instance, the instances of the table below); load average (1 min,",
        f"2 cores) {load0:.1f} before, {load1:.1f} after.",
        "",
        "| case | CPU time | target |",
        "|---|---:|---:|",
    ]
    names = (
        "§4.1 example, avoid",
        "§4.1 example, touch",
        f"m = 7, avoid, mean of {N_INSTANCES[7]}",
    )
    targets = ("<= 40 ms", "", "<= 0.4 s")
    limits = (0.040, None, 0.4)
    for name, a, target, limit in zip(names, numpy_t, targets, limits, strict=True):
        unit, k = ("s", 1.0) if "m = 7" in name else ("ms", 1e3)
        fmt = ".2f" if unit == "s" else ".0f"
        rows.append(f"| {name} | {a * k:{fmt}} {unit} | {target} |")
        if limit is not None:
            status("planning", f"{name}, CPU (kernels loaded)", f"{a * k:{fmt}} {unit}",
                   target, a <= limit)  # fmt: skip
    rows += [
        "",
        "A fresh process (best of 3, CPU): imports "
        f"{imports * 1e3:.0f} ms, the first §4.1 avoid plan {first * 1e3:.0f} ms (it loads the "
        "compiled clearance loop, `usblkit._kernels`, from its cache: `import numba` and the "
        f"machine code), the second {second * 1e3:.0f} ms.",
    ]
    return rows + [""]


def main() -> None:
    lines = ["## Route planning (`usblkit.planning.plan_route`)", ""]
    pb = paper_example()
    lines += cpu_rows(pb)
    lines += [
        "### Paper example (§4.1)",
        "",
        "| mode | length [m] | order | contacts (circle: x, y, dir) | time (best of 5) | "
        "grid-only length | 720-sample brute force |",
        "|---|---|---|---|---|---|---|",
    ]
    for mode in ("avoid", "touch"):
        t, route = timed(lambda mode=mode: pb.plan(mode=mode), repeat=5)
        ref, ref_order = reference(
            np.array(pb.start), np.array(pb.goal), np.array(pb.circles), mode, 720
        )
        contacts = "; ".join(
            f"{k + 1}: ({p[0]:.2f}, {p[1]:.2f}, {'ccw' if d > 0 else 'cw'})"
            for k, p, d in zip(route.order, route.contacts, route.directions, strict=True)
        )
        order = "→".join(str(k + 1) for k in route.order)
        lines.append(
            f"| {mode} | {route.length:.4f} | {order} | {contacts} | {t * 1e3:.0f} ms | "
            f"{route.info['discrete_length_m']:.4f} | {ref:.4f} "
            f"({(route.length / ref - 1) * 100:+.4f} %) |"
        )
    lines += [
        "",
        "### Random instances vs the brute-force grid optimum",
        "",
        "Circles r̂ ∈ [2, 5] m, r_s = 3 m, box 20√m + 20 m, seeds 0, 1, …; gap = planner / "
        "reference − 1 (negative: the refined planner is shorter than the grid optimum).",
        "",
        "| m | mode | instances | reference grid | planner time mean / max | "
        "reference time mean | gap mean | gap worst | same order |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    worst_gap = -math.inf
    for m in (3, 5, 7):
        for mode in ("avoid", "touch"):
            rng = np.random.default_rng(1000 + m)
            times, rtimes, gaps, same = [], [], [], 0
            for _ in range(N_INSTANCES[m]):
                s, g, c = random_instance(rng, m)
                t, route = timed(
                    lambda s=s, g=g, c=c, mode=mode: P.plan_route(
                        s, g, c, turning_radius=RS, mode=mode
                    )
                )
                tr, (ref, ref_order) = timed(
                    lambda s=s, g=g, c=c, mode=mode, m=m: reference(s, g, c, mode, REF_SAMPLES[m])
                )
                times.append(t)
                rtimes.append(tr)
                gaps.append(route.length / ref - 1)
                same += route.order == tuple(ref_order)
            worst_gap = max(worst_gap, max(gaps))
            lines.append(
                f"| {m} | {mode} | {len(gaps)} | {REF_SAMPLES[m]} × 2 | "
                f"{np.mean(times):.2f} / {np.max(times):.2f} s | {np.mean(rtimes):.1f} s | "
                f"{np.mean(gaps) * 100:+.4f} % | {np.max(gaps) * 100:+.4f} % | "
                f"{same}/{len(gaps)} |"
            )
    status("planning", "random m = 3, 5, 7: worst gap to the brute-force grid optimum",
           f"{worst_gap * 100:+.4f} %", "<= +0.1 %", worst_gap <= 1e-3)  # fmt: skip
    lines += [
        "",
        "### Order heuristic vs exact search (avoid mode)",
        "",
        '`search="heuristic"` (nearest neighbour from every first circle, then 2-opt and or-opt'
        ' over orders, each order scored by the exact chain DP) against `search="exact"` '
        "(Held–Karp), both refined.",
        "",
        "| m | instances | heuristic = exact order | gap mean | gap worst | time heuristic / "
        "exact (mean) |",
        "|---|---|---|---|---|---|",
    ]
    for m in HEUR_M:
        rng = np.random.default_rng(2000 + m)
        gaps, eq, th, te = [], 0, [], []
        for _ in range(HEUR_INSTANCES):
            s, g, c = random_instance(rng, m)
            t1, ex = timed(
                lambda s=s, g=g, c=c: P.plan_route(
                    s, g, c, turning_radius=RS, options=P.PlannerOptions(search="exact")
                )
            )
            t2, he = timed(
                lambda s=s, g=g, c=c: P.plan_route(
                    s, g, c, turning_radius=RS, options=P.PlannerOptions(search="heuristic")
                )
            )
            gaps.append(he.length / ex.length - 1)
            eq += he.order == ex.order
            te.append(t1)
            th.append(t2)
        lines.append(
            f"| {m} | {HEUR_INSTANCES} | {eq}/{HEUR_INSTANCES} | {np.mean(gaps) * 100:+.4f} % | "
            f"{np.max(gaps) * 100:+.4f} % | {np.mean(th):.2f} / {np.mean(te):.2f} s |"
        )
    lines += [
        "",
        "The tables after the CPU-time one: wall clock on a shared 2-core machine (other jobs were "
        "running).",
    ]
    write_section("planning", "\n".join(lines))


if __name__ == "__main__":
    main()
