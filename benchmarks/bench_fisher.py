"""Benchmark: det J maps.

* det J_4 of a fixed 4-AUV formation on a 1000 x 1000 grid of USV positions: the matrix path
  ``determinant(fisher_information(...))``, :func:`usblkit.fisher.information_determinant`
  (NumPy blocks, the only path), and a plain Python loop (``math``
  floats, SPEC §3 entries point by point, on a subset, extrapolated per point);
* lg det J_4 of the ring formation on a 1000 x 1000 (p, z) grid (the Fig. 5 maps): the matrix
  path ``log10_det(fisher_information_ring(...))``, the fused
  :func:`usblkit.fisher.log10_det_ring` (what ``analysis.fim_map``, ``fim-map`` and
  ``reproduce`` use) and, as the floor of any lg det map, ``det_equal_range`` (the closed form
  without the logarithm).

All paths are timed alternately (best of 7); the fused ones are bitwise equal to the matrix
paths (checked here and in tests/test_fisher.py).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from _report import status, write_section
from usblkit import fisher, formation
from usblkit.usbl import UsblArray

PAPER = {"array": UsblArray(frequency=10e3, spacing=0.04, sound_speed=1500.0), "phase_noise": 0.01}
K = 2 * math.pi * 10e3 * 0.04 / 1500.0
N = 1000
N_LOOP = 20_000
TARGET_NS = 20.0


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


def timed(fns: dict[str, object], repeat: int = 7) -> dict[str, float]:
    """Best-of-``repeat`` seconds per call of each function, the functions interleaved."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for key, fn in fns.items():
            t0 = time.perf_counter()
            fn()  # type: ignore[operator]
            times[key].append(time.perf_counter() - t0)
    return {k: min(v) for k, v in times.items()}


def main() -> None:
    load0 = os.getloadavg()[0]
    x = np.linspace(-3000.0, 3000.0, N)
    usv = np.stack(np.meshgrid(x, x, indexing="ij"), axis=-1)  # (N, N, 2)
    auv = formation.ring(
        azimuths=formation.optimal_azimuths(4), horizontal_distance=300.0, depth=800.0
    )
    grid = {
        "matrix": lambda: fisher.determinant(fisher.fisher_information(usv, auv, **PAPER)),
        "fused": lambda: fisher.information_determinant(usv, auv, **PAPER),
    }
    results = {k: f() for k, f in grid.items()}
    same_grid = all(np.array_equal(results["matrix"], r) for r in results.values())
    flat = usv.reshape(-1, 2)
    idx = np.random.default_rng(0).choice(flat.shape[0], N_LOOP, replace=False)
    ref = np.array(loop_det(flat[idx], auv))
    err = float(np.max(np.abs(results["fused"].reshape(-1)[idx] / ref - 1)))
    t_grid = timed(grid)
    t0 = time.perf_counter()
    loop_det(flat[idx], auv)
    ns_loop = (time.perf_counter() - t0) / N_LOOP * 1e9

    p = np.linspace(0.0, 3000.0, N)[:, None]
    z = np.linspace(1.0, 1000.0, N)[None, :]
    phi = formation.optimal_azimuths(4)
    F = float(formation.spread(phi))
    ring = {
        "matrix": lambda: fisher.log10_det(fisher.fisher_information_ring(p, z, phi, **PAPER)),
        "fused": lambda: fisher.log10_det_ring(p, z, phi, **PAPER),
        "floor": lambda: fisher.det_equal_range(
            horizontal_distance=p, depth=z, spread=F, n_auvs=4, **PAPER
        ),
    }
    same_ring = np.array_equal(ring["matrix"](), ring["fused"]())
    t_ring = timed(ring)
    load1 = os.getloadavg()[0]

    def ns(t: float) -> float:
        return t / (N * N) * 1e9

    grid_names = {
        "matrix": "`determinant(fisher_information(...))` (matrix path, before)",
        "fused": "**`information_determinant`** (blocked accumulators)",
    }
    ring_names = {
        "matrix": "`log10_det(fisher_information_ring(...))` (matrix path, before)",
        "fused": "**`log10_det_ring`** (fused blocks; `fim_map`, `fim-map`, `reproduce`)",
        "floor": "floor: `det_equal_range` (closed form, no logarithm)",
    }
    rows = [("USV grid", grid_names[k], t_grid[k]) for k in grid_names]
    rows += [("(p, z) ring", ring_names[k], t_ring[k]) for k in ring_names]
    table = "\n".join(
        f"| {g} | {name} | {t * 1e3:.1f} ms | {ns(t):.1f} ns | "
        f"{'**yes**' if ns(t) <= TARGET_NS else 'no'} |"
        for g, name, t in rows
    )
    md = f"""## Fisher information maps: det J_4 on 10⁶ points

det J_4 of a fixed 4-AUV formation (optimal, p = 300 m, z = 800 m) at a 1000 x 1000 grid of
USV positions, and lg det J_4 of the ring formation on a 1000 x 1000 (p, z) grid. Paths timed
alternately, best of 7; load average (1 min, 2 cores) {load0:.1f} before, {load1:.1f} after.

| grid | path | time for 10⁶ points | per point | <= {TARGET_NS:g} ns |
|---|---|---:|---:|---|
{table}

Speed-ups: USV grid fused **{t_grid["matrix"] / t_grid["fused"]:.1f}x** over the matrix
path; ring map fused
**{t_ring["matrix"] / t_ring["fused"]:.1f}x** over the matrix path, at
{t_ring["fused"] / t_ring["floor"]:.2f}x its closed-form floor. Bitwise equal to the matrix
paths: USV grid {"yes" if same_grid else "NO"}, ring map {"yes" if same_ring else "NO"}.
Plain Python loop: {ns_loop:.0f} ns per point ({ns_loop / ns(t_grid["fused"]):.0f}x the
fused blocks); largest relative difference to it {err:.1e}.

Both maps are NumPy only (one implementation each). The ring map stays in NumPy: its lg det
needs a logarithm per point, which NumPy vectorizes where a compiled loop calls libm per point
(and rounds differently in places, which would change the pinned golden values)."""
    status("fisher", "det J₄ USV grid: blocked accumulators vs the matrix path",
           f"{t_grid['matrix'] / t_grid['fused']:.2f}× faster ({ns(t_grid['fused']):.1f} ns/point)",
           f"<= {TARGET_NS:g} ns/point", ns(t_grid["fused"]) <= TARGET_NS)  # fmt: skip
    status("fisher", "lg det ring map: fused / its closed-form floor",
           f"{t_ring['fused'] / t_ring['floor']:.2f}× ({ns(t_ring['fused']):.1f} ns/point)",
           f"<= {TARGET_NS:g} ns/point", ns(t_ring["fused"]) <= TARGET_NS)  # fmt: skip
    write_section("fisher", md)


if __name__ == "__main__":
    main()
