"""Dubins lengths: our scalar and batch functions against OMPL's ``DubinsStateSpace.distance``.

Measures, in one run, with the competitors interleaved and the best of several repeats kept:

* per call [us]: ``shortest_path`` vs OMPL ``distance`` on one pose pair (states already set);
* per pair [ns] on 10^5 pairs: ``shortest_lengths`` (one vectorized call) and
  ``all_word_lengths`` vs a Python loop of OMPL calls (six setters + ``distance`` per pair) and
  vs a loop of our scalar ``shortest_path``.

Two pair sets: "spread" (goal uniform in a 40 rho box around the start) and "close"
(d < 4 rho, where the CCC words are feasible and are evaluated too).
Targets: batch >= 2x faster per pair than the OMPL loop; scalar within 10x of OMPL.
"""

from __future__ import annotations

import math
import time
import timeit

import numpy as np
from ompl import base as ob

from _report import status, write_section
from usblkit.dubins import all_word_lengths, shortest_lengths, shortest_path

RHO = 1.5
N = 100_000


def pairs(rng: np.random.Generator, n: int, close: bool) -> tuple[np.ndarray, np.ndarray]:
    starts = np.column_stack([rng.uniform(-100, 100, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    if close:
        r = 4 * RHO * np.sqrt(rng.uniform(0, 1, n))
        a = rng.uniform(-math.pi, math.pi, n)
        off = np.column_stack([r * np.cos(a), r * np.sin(a)])
    else:
        off = rng.uniform(-20 * RHO, 20 * RHO, (n, 2))
    goals = np.column_stack([starts[:, :2] + off, rng.uniform(-math.pi, math.pi, n)])
    return starts, goals


def best_of(fn, number: int, repeat: int) -> float:
    """Best CPU time of this process per call [s] (the machine is shared: wall clock is not)."""
    return min(timeit.repeat(fn, number=number, repeat=repeat, timer=time.process_time)) / number


def bench_scalar() -> tuple[float, float]:
    start, goal = (0.0, 0.0, 0.3), (3.0, 4.0, 2.0)
    space = ob.DubinsStateSpace(RHO)
    a, b = space.allocState(), space.allocState()
    a.setX(start[0])
    a.setY(start[1])
    a.setYaw(start[2])
    b.setX(goal[0])
    b.setY(goal[1])
    b.setYaw(goal[2])
    assert abs(space.distance(a, b) - shortest_path(start, goal, turning_radius=RHO).length) < 1e-9
    ours, ompl = [], []
    for _ in range(15):  # interleaved, so both see the same machine load
        ours.append(best_of(lambda: shortest_path(start, goal, turning_radius=RHO), 20_000, 1))
        ompl.append(best_of(lambda: space.distance(a, b), 20_000, 1))
    return min(ours), min(ompl)


def ompl_loop(starts: list, goals: list) -> list[float]:
    space = ob.DubinsStateSpace(RHO)
    a, b = space.allocState(), space.allocState()
    out = [0.0] * len(starts)
    for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
        a.setX(s[0])
        a.setY(s[1])
        a.setYaw(s[2])
        b.setX(g[0])
        b.setY(g[1])
        b.setYaw(g[2])
        out[i] = space.distance(a, b)
    return out


def scalar_loop(starts: list, goals: list) -> list[float]:
    pairs = zip(starts, goals, strict=True)
    return [shortest_path(s, g, turning_radius=RHO).length for s, g in pairs]


def bench_batch(close: bool) -> dict[str, float]:
    S, G = pairs(np.random.default_rng(1), N, close)
    Sl, Gl = S.tolist(), G.tolist()
    lengths, _ = shortest_lengths(S, G, turning_radius=RHO)
    ref = np.array(ompl_loop(Sl, Gl))
    rel = float(np.max(np.abs(lengths - ref) / ref))
    t = {"batch": [], "all": [], "ompl": [], "scalar": []}
    for _ in range(3):
        t["batch"] += [best_of(lambda: shortest_lengths(S, G, turning_radius=RHO), 1, 3)]
        t["all"] += [best_of(lambda: all_word_lengths(S, G, turning_radius=RHO), 1, 3)]
        t["ompl"] += [best_of(lambda: ompl_loop(Sl, Gl), 1, 1)]
        t["scalar"] += [best_of(lambda: scalar_loop(Sl, Gl), 1, 1)]
    out = {k: min(v) / N * 1e9 for k, v in t.items()}
    out["maxrel"] = rel
    return out


def main() -> None:
    ours_s, ompl_s = bench_scalar()
    rows = {name: bench_batch(close) for name, close in (("spread", False), ("close", True))}
    lines = [
        "Dubins lengths, turning radius 1.5 m. OMPL is `ompl.base.DubinsStateSpace` (PyPI "
        "`ompl`), the test oracle. Timings: best of interleaved repeats, CPU time of the "
        "benchmark process (`time.process_time`; wall clock is unreliable on a shared machine).",
        "",
        "| single pair | time per call | ratio to OMPL | target |",
        "|---|---|---|---|",
        f"| `shortest_path` (plain `math`, returns a `DubinsPath`) | {ours_s * 1e6:.2f} us "
        f"| {ours_s / ompl_s:.1f}x slower | within 10x |",
        f"| OMPL `distance` (states preset) | {ompl_s * 1e6:.2f} us | 1 | |",
        "",
        f"Batches of {N:,} pairs (ns per pair; 'spread': goal in a 40 rho box, "
        "'close': d < 4 rho):",
        "",
        "| per pair | spread | close | speed-up over the OMPL loop (spread / close) | target |",
        "|---|---|---|---|---|",
    ]
    sp, cl = rows["spread"], rows["close"]
    for key, label, target in (
        ("batch", "`shortest_lengths` (one vectorized call)", ">= 2x faster"),
        ("all", "`all_word_lengths` (6 words x 3 segments)", ""),
        ("ompl", "loop of OMPL calls (6 setters + `distance`)", ""),
        ("scalar", "loop of our `shortest_path`", ""),
    ):
        lines.append(
            f"| {label} | {sp[key]:.0f} ns | {cl[key]:.0f} ns | "
            f"{sp['ompl'] / sp[key]:.2f}x / {cl['ompl'] / cl[key]:.2f}x | {target} |"
        )
    lines += [
        "",
        f"`shortest_lengths` is {sp['scalar'] / sp['batch']:.1f}x (spread) / "
        f"{cl['scalar'] / cl['batch']:.1f}x (close) faster per pair than a loop of our scalar "
        "`shortest_path`. Targets met: "
        f"batch {'yes' if min(sp['ompl'] / sp['batch'], cl['ompl'] / cl['batch']) >= 2 else 'NO'}"
        f", scalar {'yes' if ours_s / ompl_s <= 10 else 'NO'}.",
        "",
        f"Agreement on the benchmark pairs: max relative difference to OMPL "
        f"{max(sp['maxrel'], cl['maxrel']):.1e} over {2 * N:,} pairs.",
    ]
    batch = min(sp["ompl"] / sp["batch"], cl["ompl"] / cl["batch"])
    status("dubins", "batch `shortest_lengths` / OMPL loop (worst of spread, close)",
           f"{batch:.2f}× faster", ">= 2×", batch >= 2.0)  # fmt: skip
    status("dubins", "scalar `shortest_path` / OMPL `distance`", f"{ours_s / ompl_s:.1f}× slower",
           "within 10×", ours_s / ompl_s <= 10.0)  # fmt: skip
    lines.insert(0, "## Dubins curves")
    lines.insert(1, "")
    write_section("dubins", "\n".join(lines))


if __name__ == "__main__":
    main()
