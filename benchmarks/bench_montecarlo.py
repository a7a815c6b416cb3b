"""Benchmark: Monte Carlo throughput, 500 samples x 10^4 points.

Measures :func:`usblkit.montecarlo.run_trials` for each estimator, with its compiled kernels
(:mod:`usblkit._kernels`, the library's) and with the whole-array NumPy oracles of the tests
(``tests/oracles/montecarlo_numpy.py``, swapped into the driver), against

* the floor: drawing the same number of standard normal variates alone, from one Generator,
  into a reused buffer of one block (the least work any implementation must do);
* a plain Python loop (per sample: draw, invert, accumulate) for known-depth and range, and a
  ``scipy.optimize.least_squares`` loop for shared-offset, timed on a subset and extrapolated;

plus the split of the vectorized time between drawing, the estimator kernel and the statistics
(cProfile over the per-block functions) and the speed-up from two threads.
"""

from __future__ import annotations

import cProfile
import dataclasses
import math
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from _report import status, write_section
from usblkit import fisher, usbl
from usblkit import montecarlo as mc
from usblkit.formation import optimal_azimuths, ring
from usblkit.montecarlo import trials

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from oracles.montecarlo_numpy import oracle_sums  # noqa: E402

#: The paper estimators with their NumPy oracle in place of the compiled sums (the at-sea
#: models have no NumPy oracle and are not timed here).
ORACLE_MODELS = {
    name: dataclasses.replace(mc.estimator_model(name), sums=oracle_sums(name))
    for name in mc.ESTIMATORS
}

PAPER = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0}
SIGMA = 0.01
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
N_SAMPLES, N_POINTS, DEPTH = 500, 10_000, 800.0
P = np.linspace(0.0, 3000.0, N_POINTS)
TOTAL = N_SAMPLES * N_POINTS
CASES = [("known-depth", 1), ("known-depth", 4), ("range", 1), ("range", 4)]
CASES += [("shared-offset", 2), ("shared-offset", 4)]


def best(fn, repeat: int = 3, clock=time.perf_counter) -> float:
    """Best of ``repeat`` runs of ``fn`` by ``clock`` (wall by default) [s]."""
    times = []
    for _ in range(repeat):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def run(estimator: str, m: int, n_jobs: int = 1, engine: str = "numpy") -> mc.TrialResult:
    """The run with the compiled kernels (``engine="compiled"``) or the NumPy oracles."""
    library = trials.estimator_model
    if engine == "numpy":
        trials.estimator_model = ORACLE_MODELS.__getitem__  # type: ignore[assignment]
    try:
        return _run(estimator, m, n_jobs)
    finally:
        trials.estimator_model = library  # type: ignore[assignment]


def _run(estimator: str, m: int, n_jobs: int) -> mc.TrialResult:
    return mc.run_trials(
        mc.TrialGeometry.ring(P, DEPTH, n_auv=m),
        array=usbl.UsblArray(**PAPER),
        noise=usbl.MeasurementNoise(phase=SIGMA),
        estimator=estimator,  # type: ignore[arg-type]
        design=mc.TrialDesign(n_samples=N_SAMPLES, seed=1, n_jobs=n_jobs),
    )


COMPILE_SNIPPET = (
    "import time; t0 = time.perf_counter(); from usblkit import _kernels; "
    "t = _kernels.compile_all(); print(t, time.perf_counter() - t0)"
)


def compile_times() -> tuple[float, float]:
    """(cold compile, cached load) of every kernel, each in a fresh process [s].

    Cold: a new, empty ``NUMBA_CACHE_DIR`` (what the first run after an install pays); cached:
    the same directory again (every later run). Includes ``import numba``.
    """
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = []
        for _ in range(2):
            res = subprocess.run(
                [sys.executable, "-c", COMPILE_SNIPPET],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            out.append(float(res.stdout.split()[1]))
    return out[0], out[1]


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


def interleaved(estimator: str, m: int, repeat: int = 5) -> tuple[float, float, float]:
    """Best-of-``repeat`` CPU times of the NumPy run, the compiled run and their floor, one
    thread each, measured alternately (so a change of machine load hits all three alike)."""
    draw = floor_fn(m)
    t_np, t_c, t_floor = [], [], []
    for _ in range(repeat):
        t_floor.append(best(draw, 1, time.process_time))
        t_np.append(best(lambda: run(estimator, m), 1, time.process_time))
        t_c.append(best(lambda: run(estimator, m, engine="compiled"), 1, time.process_time))
    return min(t_np), min(t_c), min(t_floor)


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
    array = usbl.UsblArray(**PAPER)
    xyz = ring(azimuths=optimal_azimuths(m), horizontal_distance=1500.0, depth=DEPTH)
    dphi = usbl.phase_differences(np.zeros(2), xyz, array=array)
    t0 = time.perf_counter()
    for _ in range(n_samples):
        Z = dphi + SIGMA * rng.standard_normal(dphi.shape)

        def resid(d, Z=Z):
            moved = xyz + np.array([d[0], d[1], 0.0])
            return (usbl.phase_differences(np.zeros(2), moved, array=array) - Z).ravel()

        def jac(d):
            moved = xyz + np.array([d[0], d[1], 0.0])
            return -fisher.measurement_jacobian(np.zeros(2), moved, array=array).reshape(-1, 2)

        least_squares(resid, np.zeros(2), jac=jac, method="lm")
    return time.perf_counter() - t0


def split(estimator: str, m: int) -> tuple[float, float]:
    """Fractions of the compiled run in (drawing + block overhead, compiled kernel + stats)."""
    prof = cProfile.Profile()
    prof.enable()
    run(estimator, m, engine="compiled")
    prof.disable()
    st = pstats.Stats(prof)
    # cumulative time of the compiled kernels' wrappers (usblkit/_kernels.py) and of the blocks
    kern = sum(
        v[3]
        for k, v in st.stats.items()  # type: ignore[attr-defined]
        if k[0].endswith("_kernels.py") and k[2] in ("per_auv_sums", "shared_offset_sums")
    )
    block = sum(
        v[3]
        for k, v in st.stats.items()  # type: ignore[attr-defined]
        if k[0].endswith("trials.py") and k[2] == "_run_block"
    )
    block = block or 1.0
    return (block - kern) / block, kern / block


def main() -> None:
    load0 = os.getloadavg()[0]
    cold, cached = compile_times()
    rows = []
    for estimator, m in CASES:
        run(estimator, m)  # warm up
        run(estimator, m, engine="compiled")
        t_np, t_c, fl = interleaved(estimator, m)
        draw, kern = split(estimator, m)
        # the thread speed-up is a wall-clock ratio: one thread against two, best of 3 each
        t1 = best(lambda estimator=estimator, m=m: run(estimator, m, 1, "compiled"))
        t2 = best(lambda estimator=estimator, m=m: run(estimator, m, 2, "compiled"))
        rows.append((estimator, m, t_np, t_c, fl, draw, kern, (t1, t2)))
    loops = {
        "known-depth": loop_per_auv("known-depth", 20) * (N_POINTS / 20),
        "range": loop_per_auv("range", 20) * (N_POINTS / 20),
    }
    n_ls = 300
    ls4 = loop_least_squares(4, n_ls) * TOTAL / n_ls
    res = run("shared-offset", 4, engine="compiled")
    vec = {(e, m): t for e, m, _, t, *_ in rows}
    target = {"known-depth": 1.4, "range": 1.4, "shared-offset": 2.5}
    met = all(t_c / fl <= target[e] for e, _, _, t_c, fl, *_ in rows)

    lines = [
        "## Monte Carlo",
        "",
        f"`run_trials`: {N_SAMPLES} samples x {N_POINTS} points = {TOTAL / 1e6:g} M samples "
        f"(p in [0, 3000] m, z = {DEPTH:g} m, paper settings, sigma = {SIGMA} rad), one "
        "core unless noted. **Floor**: drawing the same 2m normals per sample alone (one "
        "Generator, block-sized reused buffer). The floor, the NumPy run and the compiled run "
        "are timed alternately, best of 5, in CPU time (`time.process_time`: the wall clock "
        "would time the machine's other jobs); the two-thread column is wall time, one thread "
        "against two, best of 3. Split: cProfile of the compiled run's blocks. "
        f"Load average (1 min; a shared 2-core machine): {load0:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after.",
        "",
        "| estimator | m | NumPy / floor | **compiled / floor** | target | compiled "
        "| M samples/s | floor | draw + overhead / kernel + stats | compiled, 2 threads |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for estimator, m, t_np, t_c, fl, draw, kern, (t1, t2) in rows:
        lines.append(
            f"| {estimator} | {m} | {t_np / fl:.2f}x | **{t_c / fl:.2f}x** | "
            f"<= {target[estimator]}x | {t_c:.3f} s | {TOTAL / t_c / 1e6:.1f} | {fl:.3f} s | "
            f"{draw:.0%} / {kern:.0%} | {t2:.3f} s ({t1 / t2:.2f}x) |"
        )
    lines += [
        "",
        f"Targets met: {'yes' if met else 'no'}. The compiled kernels (the library's) and the "
        "NumPy oracles give bitwise the same `TrialResult` (tests/test_kernels.py). "
        "First-call cost of the compiled kernels "
        f"(fresh process, `import numba` included): **{cold:.1f} s** to compile all of them "
        f"into an empty cache (once per install), **{cached:.2f} s** to load them from the "
        "cache afterwards (once per process: every run takes the compiled kernels). For the "
        "per-AUV estimators, already near the floor in NumPy, the gain is mostly the thread "
        "scaling (the kernels release the GIL).",
        "",
        "Against plain loops (timed on a subset, extrapolated to the same 5 M samples; "
        "compiled engine):",
        "",
        "| estimator | loop | compiled | speed-up |",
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
    for estimator, m, _t_np, t_c, fl, *_ in rows:
        status("montecarlo", f"{estimator}, m = {m}: compiled / RNG floor", f"{t_c / fl:.2f}×",
               f"<= {target[estimator]}×", t_c / fl <= target[estimator])  # fmt: skip
    write_section("montecarlo", "\n".join(lines))


if __name__ == "__main__":
    main()
