"""Benchmark: eigenrays in a 50-layer profile (direct: goal >= 1e5 per second; every arrival
as a ratio to the direct ray)."""

from __future__ import annotations

import os
import timeit

import numpy as np

from _report import write_section
from usblkit import ocean


def main() -> None:
    z = np.linspace(0.0, 1000.0, 51)  # 50 linear layers of the Munk profile
    prof = ocean.SoundSpeedProfile(depth=z, speed=ocean.munk_speed(z))
    n = 100_000
    X = np.random.default_rng(0).uniform(0.0, 3000.0, n)

    def one_pair() -> ocean.Eigenray:
        return ocean.eigenray(prof, source_depth=5.0, receiver_depth=800.0, horizontal_distance=X)

    depths = np.random.default_rng(1).uniform(100.0, 950.0, n // 10)

    def per_ray_depths() -> ocean.Eigenray:
        return ocean.eigenray(
            prof, source_depth=5.0, receiver_depth=depths, horizontal_distance=X[: n // 10]
        )

    m1, m2 = n // 100, n // 1000

    def all_one_pair() -> ocean.Eigenrays:
        return ocean.eigenrays(prof, source_depth=5.0, receiver_depth=800.0,
                               horizontal_distance=X[:m1])  # fmt: skip

    def all_random_pairs() -> ocean.Eigenrays:
        return ocean.eigenrays(prof, source_depth=5.0, receiver_depth=depths[:m2],
                               horizontal_distance=X[:m2])  # fmt: skip

    r = one_pair()
    x = ocean.trace_ray(
        prof, source_depth=5.0, launch_angle=r.launch_angle, receiver_depth=800.0
    ).horizontal_distance
    err = float(np.max(np.abs(x - X)))
    t1 = min(timeit.repeat(one_pair, number=1, repeat=5))
    t2 = min(timeit.repeat(per_ray_depths, number=1, repeat=3))
    t3 = min(timeit.repeat(all_one_pair, number=1, repeat=3))
    t4 = min(timeit.repeat(all_random_pairs, number=1, repeat=3))
    md = f"""## Ocean: eigenrays in a 50-layer profile

Direct eigenrays (launch angle, arrival angle, travel time) in the Munk profile sampled as 50
linear layers (0-1000 m), array at 5 m, AUV at 800 m, horizontal distances uniform in
[0, 3000] m; one core, best of repeats:

| case | rays | time | rays per second |
|---|---:|---:|---:|
| one depth pair, vector of distances | {n} | {t1 * 1e3:.0f} ms | {n / t1:.3g} |
| a depth per ray (general path) | {n // 10} | {t2 * 1e3:.0f} ms | {n // 10 / t2:.3g} |
| every arrival (`eigenrays`), one depth pair | {m1} | {t3 * 1e3:.0f} ms | {m1 / t3:.3g} |
| every arrival, a depth per ray | {m2} | {t4 * 1e3:.0f} ms | {m2 / t4:.3g} |

Every arrival costs {(t3 / m1) / (t1 / n):.0f}x a direct ray for one depth pair and
{(t4 / m2) / (t2 / (n // 10)):.0f}x for a depth per ray (the family tables are built per depth
pair: ~70 grazing angles x the nodes, then the caustics and the roots).

Goal >= 1e5 eigenrays per second (load average while measuring: {os.getloadavg()[0]:.1f} on
{os.cpu_count()} cores). Largest |x(launch angle) - X| on re-tracing the rays:
{err:.1e} m. The one-pair path shares sin(theta) between adjacent layers and starts Newton
from x(u) tabulated on 64 rays (3-4 iterations); the general path clips every layer per
ray."""
    write_section("ocean", md)
    print(md)


if __name__ == "__main__":
    main()
