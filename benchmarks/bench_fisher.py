"""Benchmark: det J_4 over a 1000 x 1000 grid of USV positions, vectorized vs a Python loop.

The reference loop is plain Python floats (``math``) evaluating the per-AUV FIM entries of
SPEC §3 point by point; it runs on a subset of the grid and is extrapolated per point. Also
timed: the cheap ring form used for the Fig. 5 maps on a 1000 x 1000 (p, z) grid.
"""

from __future__ import annotations

import math
import timeit

import numpy as np

from _report import write_section
from usblkit import fisher, formation

PAPER = {"frequency": 10e3, "spacing": 0.04, "sound_speed": 1500.0, "phase_noise": 0.01}
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
N = 1000
N_LOOP = 20_000


def loop_det(points: np.ndarray, auv: np.ndarray) -> list[float]:
    kk = (K / PAPER["phase_noise"]) ** 2
    auvs = [tuple(map(float, a)) for a in auv]
    out = []
    for x, y in points.tolist():
        jxx = jxy = jyy = 0.0
        for xk, yk, zk in auvs:
            u, v = xk - x, yk - y
            S2 = u * u + v * v + zk * zk
            a = kk / S2
            b = a * (S2 + zk * zk) / (S2 * S2)
            jxx += a - b * u * u
            jxy -= b * u * v
            jyy += a - b * v * v
        out.append(jxx * jyy - jxy * jxy)
    return out


def main() -> None:
    x = np.linspace(-3000.0, 3000.0, N)
    usv = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1)  # (N, N, 2)
    auv = formation.ring(
        azimuths=formation.optimal_azimuths(4), horizontal_distance=300.0, depth=800.0
    )

    def vectorized() -> np.ndarray:
        return fisher.determinant(fisher.fisher_information(usv, auv, **PAPER))

    det = vectorized()
    flat = usv.reshape(-1, 2)
    idx = np.random.default_rng(0).choice(flat.shape[0], N_LOOP, replace=False)
    ref = np.array(loop_det(flat[idx], auv))
    err = float(np.max(np.abs(det.reshape(-1)[idx] / ref - 1)))
    t_vec = min(timeit.repeat(vectorized, number=3, repeat=5)) / 3
    t_loop = min(timeit.repeat(lambda: loop_det(flat[idx], auv), number=1, repeat=3)) / N_LOOP
    ns_vec = t_vec / (N * N) * 1e9
    ns_loop = t_loop * 1e9

    p = np.linspace(0.0, 3000.0, N)[:, None]
    z = np.linspace(1.0, 1000.0, N)[None, :]
    phi = formation.optimal_azimuths(4)

    def ring_map() -> np.ndarray:
        return fisher.log10_det(fisher.fisher_information_ring(p, z, phi, **PAPER))

    ring_map()
    t_ring = min(timeit.repeat(ring_map, number=3, repeat=5)) / 3

    rows = [
        (
            "`fisher_information` + `determinant` (blocked, in-place 2x2 accumulators)",
            f"{t_vec * 1e3:.1f} ms",
            f"{ns_vec:.0f} ns",
        ),
        (
            f"plain Python loop (math floats; {N_LOOP} points, extrapolated)",
            f"{t_loop * N * N:.2f} s",
            f"{ns_loop:.0f} ns",
        ),
        (
            "`fisher_information_ring` + `log10_det` on a (p, z) grid (Fig. 5 maps)",
            f"{t_ring * 1e3:.1f} ms",
            f"{t_ring / (N * N) * 1e9:.0f} ns",
        ),
    ]
    table = "\n".join(f"| {a} | {b} | {c} |" for a, b, c in rows)
    md = f"""## Fisher information: det J_4 on a 1000 x 1000 grid (issue 3)

det J_4 of a fixed 4-AUV formation (optimal, p = 300 m, z = 800 m) at 10⁶ USV positions
(best of 5 repeats; the machine's 2 cores were shared with other jobs, load ~2):

| method | time for 10⁶ points | per point |
|---|---:|---:|
{table}

Speed-up of the vectorized grid over the loop **{ns_loop / ns_vec:.0f}×** (target >= 15×);
{ns_vec:.0f} ns per point (target <= 100 ns). Largest relative difference between the two:
{err:.1e}."""
    write_section("fisher", md)


if __name__ == "__main__":
    main()
