"""Benchmark: Monte Carlo throughput, 500 samples x 10^4 points (issue 4).

Measures :func:`usblkit.montecarlo.run_trials` for each estimator against

* the floor: drawing the same number of standard normal variates alone, from one Generator,
  into a reused buffer of one block (the least work any implementation must do);
* a plain Python loop (per sample: draw, invert, accumulate) for known-depth and range, and a
  ``scipy.optimize.least_squares`` loop for shared-offset, timed on a subset and extrapolated;

plus the split of the vectorized time between drawing, the estimator kernel and the statistics
(cProfile over the per-block functions) and the speed-up from two threads.
"""

from __future__ import annotations

import cProfile
import math
import os
import pstats
import time

import numpy as np
from scipy.optimize import least_squares

from _report import write_section
from usblkit import fisher, usbl
from usblkit import montecarlo as mc
from usblkit.formation import optimal_azimuths, ring

PAPER = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0}
SIGMA = 0.01
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
N_SAMPLES, N_POINTS, DEPTH = 500, 10_000, 800.0
P = np.linspace(0.0, 3000.0, N_POINTS)
TOTAL = N_SAMPLES * N_POINTS
CASES = [("known-depth", 1), ("known-depth", 4), ("range", 1), ("range", 4)]
CASES += [("shared-offset", 2), ("shared-offset", 4)]


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def run(estimator: str, m: int, n_jobs: int = 1) -> mc.TrialResult:
    return mc.run_trials(
        P,
        DEPTH,
        **PAPER,
        phase_noise=SIGMA,
        estimator=estimator,  # type: ignore[arg-type]
        n_auv=m,
        n_samples=N_SAMPLES,
        seed=1,
        n_jobs=n_jobs,
    )


def floor_fn(m: int):
    """Drawing 2 m TOTAL normals from one Generator, one block-sized buffer at a time."""
    block = (16_384 // N_SAMPLES) * N_SAMPLES
    buf = np.zeros((2, m, block))
    rng = np.random.default_rng(0)
    n_blocks = -(-TOTAL // block)

    def draw() -> None:
        for _ in range(n_blocks):
            rng.standard_normal(out=buf)

    return draw


def interleaved(estimator: str, m: int, repeat: int = 5) -> tuple[float, float]:
    """Best-of-``repeat`` times of the run and of its floor, measured alternately."""
    draw = floor_fn(m)
    t_run, t_floor = [], []
    for _ in range(repeat):
        t_floor.append(best(draw, 1))
        t_run.append(best(lambda: run(estimator, m), 1))
    return min(t_run), min(t_floor)


def loop_per_auv(estimator: str, n_points: int) -> float:
    """Plain Python loop, m = 1, over n_points x N_SAMPLES samples; returns seconds."""
    rng = np.random.default_rng(0)
    sc = SIGMA / K
    t0 = time.perf_counter()
    for p in P[:: N_POINTS // n_points][:n_points]:
        u, v, z = float(p), 0.0, DEPTH
        S = math.sqrt(u * u + v * v + z * z)
        gx, gy = u / S, v / S
        s = [0.0] * 5
        for _ in range(N_SAMPLES):
            wx, wy = rng.standard_normal(2)
            a, b = gx + sc * wx, gy + sc * wy
            if estimator == "known-depth":
                f = z / math.sqrt(1.0 - a * a - b * b)
            else:
                f = S
            ex, ey = f * a - u, f * b - v
            s[0] += ex
            s[1] += ey
            s[2] += ex * ex
            s[3] += ex * ey
            s[4] += ey * ey
    return time.perf_counter() - t0


def loop_least_squares(m: int, n_samples: int) -> float:
    """scipy.optimize.least_squares per sample (analytic Jacobian) at p = 1500 m."""
    rng = np.random.default_rng(0)
    xyz = ring(azimuths=optimal_azimuths(m), horizontal_distance=1500.0, depth=DEPTH)
    dphi = usbl.phase_differences(np.zeros(2), xyz, **PAPER)
    t0 = time.perf_counter()
    for _ in range(n_samples):
        Z = dphi + SIGMA * rng.standard_normal(dphi.shape)

        def resid(d, Z=Z):
            moved = xyz + np.array([d[0], d[1], 0.0])
            return (usbl.phase_differences(np.zeros(2), moved, **PAPER) - Z).ravel()

        def jac(d):
            moved = xyz + np.array([d[0], d[1], 0.0])
            return -fisher.measurement_jacobian(np.zeros(2), moved, **PAPER).reshape(-1, 2)

        least_squares(resid, np.zeros(2), jac=jac, method="lm")
    return time.perf_counter() - t0


def split(estimator: str, m: int) -> tuple[float, float, float]:
    """Fractions of the run in (drawing + block overhead, estimator kernel, statistics)."""
    prof = cProfile.Profile()
    prof.enable()
    run(estimator, m)
    prof.disable()
    st = pstats.Stats(prof)
    tot = {k[2]: v[3] for k, v in st.stats.items()}  # cumulative time per function name
    kern = sum(t for name, t in tot.items() if name.startswith("_kernel_"))
    stats = tot.get("_cell_sums", 0.0)
    block = tot.get("_run_block", 1.0)
    return (block - kern - stats) / block, kern / block, stats / block


def main() -> None:
    load0 = os.getloadavg()[0]
    rows = []
    for estimator, m in CASES:
        run(estimator, m)  # warm up
        t, fl = interleaved(estimator, m)
        draw, kern, stats = split(estimator, m)
        t2 = best(lambda estimator=estimator, m=m: run(estimator, m, n_jobs=2))
        rows.append((estimator, m, t, fl, draw, kern, stats, t2))
    loops = {
        "known-depth": loop_per_auv("known-depth", 20) * (N_POINTS / 20),
        "range": loop_per_auv("range", 20) * (N_POINTS / 20),
    }
    n_ls = 300
    ls4 = loop_least_squares(4, n_ls) * TOTAL / n_ls
    res = run("shared-offset", 4)
    vec = {(e, m): t for e, m, t, *_ in rows}

    lines = [
        "## Monte Carlo (issue 4)",
        "",
        f"`run_trials`: {N_SAMPLES} samples x {N_POINTS} points = {TOTAL / 1e6:g} M samples "
        f"(p in [0, 3000] m, z = {DEPTH:g} m, paper settings, sigma = {SIGMA} rad), one "
        "core unless noted, best of 3. Floor: drawing the same 2m normals per sample alone "
        "(one Generator, block-sized reused buffer), timed alternately with the run. Split: "
        "cProfile of the per-block work. Load average during the run (a shared 2-core "
        f"machine): {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end.",
        "",
        "| estimator | m | time | M samples/s | floor | time / floor "
        "| draw + overhead / kernel / stats | 2 threads |",
        "|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for estimator, m, t, fl, draw, kern, stats, t2 in rows:
        lines.append(
            f"| {estimator} | {m} | {t:.3f} s | {TOTAL / t / 1e6:.1f} | {fl:.3f} s | "
            f"**{t / fl:.2f}x** | {draw:.0%} / {kern:.0%} / {stats:.0%} | {t2:.3f} s |"
        )
    lines += [
        "",
        "Against plain loops (timed on a subset, extrapolated to the same 5 M samples):",
        "",
        "| estimator | loop | vectorized | speed-up |",
        "|---|---:|---:|---:|",
        f"| known-depth, m = 1, Python loop | {loops['known-depth']:.0f} s | "
        f"{vec[('known-depth', 1)]:.3f} s | "
        f"{loops['known-depth'] / vec[('known-depth', 1)]:.0f}x |",
        f"| range, m = 1, Python loop | {loops['range']:.0f} s | {vec[('range', 1)]:.3f} s | "
        f"{loops['range'] / vec[('range', 1)]:.0f}x |",
        f"| shared-offset, m = 4, `scipy.optimize.least_squares` per sample | {ls4:.0f} s | "
        f"{vec[('shared-offset', 4)]:.3f} s | {ls4 / vec[('shared-offset', 4)]:.0f}x |",
        "",
        f"Gauss-Newton failures in the shared-offset m = 4 run: {int(res.n_failed.sum())}.",
    ]
    write_section("montecarlo", "\n".join(lines))


if __name__ == "__main__":
    main()
