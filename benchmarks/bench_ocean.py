"""Benchmark: eigenrays in a 500-layer profile, and ray-traced missions.

Targets: ``ocean.eigenray`` >= 1e5 rays per second for random source/receiver pairs on a
500-layer profile and <= 0.5 ms per single call; every arrival (``eigenrays`` /
``first_arrival``, the search over turned and reflected families) within 3x of a direct ray
(the headline), and read against the absolute budget: >= 3.3e4 queries per second and <= 1.5
ms per call (3x the direct ray's 1e5 rays/s and 0.5 ms); a ray-traced mission
(``paper-at-sea``) >= 1000x real time. Anchors measured in the same run: a straight ray (hypot
and a division, what isovelocity water costs) for the single call, the direct ray for the
arrival search. CPU time (``time.process_time``), best of repeats.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from _report import status, write_section
from usblkit import _kernels, mission, ocean
from usblkit.scenario import load_scenario


def best(fn: Callable[[], object], repeat: int) -> float:
    """Smallest CPU time of ``repeat`` calls [s]."""
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return min(times)


def main() -> None:
    _kernels.compile_all()
    z = np.linspace(0.0, 5000.0, 501)  # the Munk profile as 500 linear layers
    prof = ocean.SoundSpeedProfile(depth=z, speed=ocean.munk_speed(z))
    rng = np.random.default_rng(0)
    n, m = 10_000, 1_000
    zs, zr = rng.uniform(0.0, 2000.0, (2, n))
    zr = np.where(zr == zs, zr + 1.0, zr)
    X = rng.uniform(0.0, 5000.0, n)
    Xv = rng.uniform(0.0, 3000.0, 100_000)

    def direct_random() -> object:
        return ocean.eigenray(prof, source_depth=zs, receiver_depth=zr, horizontal_distance=X)

    def direct_one_pair() -> object:
        return ocean.eigenray(prof, source_depth=5.0, receiver_depth=800.0, horizontal_distance=Xv)

    def direct_single() -> object:
        return ocean.eigenray(prof, source_depth=5.0, receiver_depth=800.0,
                              horizontal_distance=1000.0)  # fmt: skip

    def straight_single() -> object:  # the anchor: a straight ray's range and time
        r = np.hypot(1000.0, 795.0)
        return r, r / 1500.0

    def first_random() -> object:
        return ocean.first_arrival(prof, source_depth=zs[:m], receiver_depth=zr[:m],
                                   horizontal_distance=X[:m])  # fmt: skip

    def first_single() -> object:
        return ocean.first_arrival(prof, source_depth=5.0, receiver_depth=800.0,
                                   horizontal_distance=1000.0)  # fmt: skip

    def first_one_pair() -> object:
        return ocean.first_arrival(prof, source_depth=5.0, receiver_depth=800.0,
                                   horizontal_distance=Xv[:m])  # fmt: skip

    load0 = os.getloadavg()[0]
    t_rand = best(direct_random, 3)
    t_pair = best(direct_one_pair, 3)
    t_one = best(direct_single, 20)
    t_line = best(lambda: [straight_single() for _ in range(1000)], 5) / 1000
    t_first = best(first_random, 3)
    t_first_pair = best(first_one_pair, 3)
    t_first_one = best(first_single, 20)
    r = ocean.eigenray(prof, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
    ok = r.status == ocean.RayStatus.OK
    x = ocean.trace_ray(prof, source_depth=zs[ok], launch_angle=r.launch_angle[ok],
                        receiver_depth=zr[ok]).horizontal_distance  # fmt: skip
    err = float(np.max(np.abs(x - X[ok])))

    sc = load_scenario("paper-at-sea")
    duration = 600.0
    mission.simulate_scenario(sc, seed=0, duration=60.0)  # imports and first calls
    t_mission = best(lambda: mission.simulate_scenario(sc, seed=0, duration=duration), 2)
    load1 = os.getloadavg()[0]

    rate_rand, per_first = n / t_rand, (t_first / m) / (t_rand / n)
    r_first = ocean.eigenray(prof, source_depth=zs[:m], receiver_depth=zr[:m],
                             horizontal_distance=X[:m])  # fmt: skip
    z_lo, z_hi = np.minimum(zs[:m], zr[:m]), np.maximum(zs[:m], zr[:m])
    first_ok, _, _ = ocean._direct_window(ocean._water(prof), r_first, z_lo, z_hi, X[:m])
    settled = int(np.sum(first_ok))
    per_first_pair = (t_first_pair / m) / (t_pair / Xv.size)
    realtime = duration / t_mission
    rows = [
        ("direct (`eigenray`), random pairs", n, f"{t_rand * 1e3:.0f} ms", f"{n / t_rand:.3g}", ""),
        ("direct, one pair, vector of distances", Xv.size, f"{t_pair * 1e3:.0f} ms",
         f"{Xv.size / t_pair:.3g}", ""),
        ("direct, one call", 1, f"{t_one * 1e3:.2f} ms", "",
         f"{t_one / t_line:.0f}× a straight ray ({t_line * 1e6:.1f} µs)"),
        ("first arrival (`first_arrival`), random pairs", m, f"{t_first * 1e3:.0f} ms",
         f"{m / t_first:.3g}", f"{per_first:.1f}× a direct ray"),
        ("first arrival, one pair", m, f"{t_first_pair * 1e3:.0f} ms", f"{m / t_first_pair:.3g}",
         f"{per_first_pair:.1f}× a direct ray"),
        ("first arrival, one call", 1, f"{t_first_one * 1e3:.2f} ms", "",
         f"{t_first_one / t_one:.1f}× a direct ray's call"),
    ]  # fmt: skip
    table = "\n".join("| " + " | ".join(str(v) for v in row) + " |" for row in rows)
    md = f"""## Ocean: eigenrays in a 500-layer profile, ray-traced missions

The Munk profile as 500 linear layers (0-5000 m). Random pairs: source and receiver depths
uniform in [0, 2000] m, horizontal distances in [0, 5000] m (some in the shadow). One pair:
array at 5 m, AUV at 800 m, distances in [0, 3000] m. CPU time, best of repeats, one
process:

| case | rays | CPU time | rays per second | ratio |
|---|---:|---:|---:|---:|
{table}

Mission `paper-at-sea` (every fix through the first arrival and its derivatives),
{duration:.0f} s simulated: {t_mission:.2f} s CPU, **{realtime:.0f}× real time**.

The path sums are compiled loops over each ray's layers (`usblkit._kernels.direct_sums`,
`ray_bounds`; their NumPy versions are the test oracles); Newton iterates only the rays not yet
converged. The first-arrival search skips the turned and reflected families where a lower
bound on their times from the direct ray shows that none can come first (one path-sum
evaluation per ray, and one of the part between the depths where a ray of the search can
turn: here {settled} of the {m} random pairs, every fix of the mission), else tabulates each
depth pair on one grid of rays per profile (running sums over the nodes: a table entry is the
partial layers at the two depths plus look-ups), bounds the time of a root in every table
cell from below and above, and solves caustics and roots only in the cells whose lower bound
is within reach of the direct ray and of every bracketed root's upper bound (here mostly the
direct ray's shadow zone). Largest |x(launch angle) - X| on re-tracing the random-pair rays:
{err:.1e} m. 1-min load average {load0:.1f} before the timings, {load1:.1f} after."""
    write_section("ocean", md)
    status("ocean", "`eigenray`, random pairs, 500 layers (CPU)", f"{rate_rand:.3g} rays/s",
           ">= 1e5 rays/s", rate_rand >= 1e5)  # fmt: skip
    status("ocean", "`eigenray`, one call, 500 layers (CPU)", f"{t_one * 1e3:.2f} ms",
           "<= 0.5 ms", t_one <= 5e-4)  # fmt: skip
    status("ocean", "`first_arrival` / `eigenray`, random pairs (CPU per ray)",
           f"{per_first:.1f}×", "<= 3×", per_first <= 3.0)  # fmt: skip
    status("ocean", "`first_arrival`, random pairs, 500 layers (CPU)",
           f"{m / t_first:.3g} queries/s", ">= 3.3e4 queries/s (3× the ray budget)",
           m / t_first >= 3.3e4)  # fmt: skip
    status("ocean", "`first_arrival`, one call, 500 layers (CPU)", f"{t_first_one * 1e3:.2f} ms",
           "<= 1.5 ms (3× the call budget)", t_first_one <= 1.5e-3)  # fmt: skip
    status("ocean", "mission `paper-at-sea` (CPU)", f"{realtime:.0f}× real time", ">= 1000×",
           realtime >= 1000.0)  # fmt: skip


if __name__ == "__main__":
    main()
