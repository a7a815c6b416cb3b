"""Benchmark: the station policy's optimum, the costliest part of the guidance study.

``StationKeeper.optimum`` (a 41 x 41 grid of the expected summed FIM, then Nelder-Mead from the
8 best grid points) on the survey's station/adaptive mission (30 min, the guidance study's
costliest policy pair): the library's searches run side by side
(``mission.policies.nelder_mead_batch``) against the anchor, the optimum as it was computed
before, one ``scipy.optimize.minimize(method="Nelder-Mead")`` per start
(``tests/oracles/station_optimum.py``). Both in this process, alternated: objective calls
(``StationKeeper.log_det``), the points they evaluate, CPU time of the whole mission, and
whether the two missions are the same (USV track bit for bit).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from _report import status, write_section

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from oracles.station_optimum import scipy_optimum  # noqa: E402
from usblkit import _kernels, mission  # noqa: E402
from usblkit.mission import policies  # noqa: E402
from usblkit.scenario import load_scenario  # noqa: E402

DURATION = 1800.0


def run(kind: str, sc) -> tuple[float, int, int, int, mission.MissionResult]:  # type: ignore[no-untyped-def]
    """(CPU [s], objective calls, points evaluated, formation shapes, result) of one mission."""
    calls, points = [0], [0]
    log_det = policies.StationKeeper.log_det
    optimum = policies.StationKeeper.optimum

    def counted(self, offsets, shape, depth):  # type: ignore[no-untyped-def]
        calls[0] += 1
        points[0] += int(np.asarray(offsets).size // 2)
        return log_det(self, offsets, shape, depth)

    def oracle(self, shape, depth):  # type: ignore[no-untyped-def]
        key = ("scipy", np.round(np.concatenate([shape.ravel(), depth]), 6).tobytes())
        if key not in policies._OPTIMA:
            policies._OPTIMA[key] = scipy_optimum(self, shape, depth)[0]
        return policies._OPTIMA[key].copy()

    policies.StationKeeper.log_det = counted  # type: ignore[method-assign]
    if kind == "scipy":
        policies.StationKeeper.optimum = oracle  # type: ignore[method-assign]
    policies._OPTIMA.clear()
    try:
        t0 = time.process_time()
        r = mission.simulate_scenario(sc, seed=0, duration=DURATION)
        cpu = time.process_time() - t0
    finally:
        policies.StationKeeper.log_det = log_det  # type: ignore[method-assign]
        policies.StationKeeper.optimum = optimum  # type: ignore[method-assign]
    return cpu, calls[0], points[0], len(policies._OPTIMA), r


def main() -> None:
    _kernels.compile_all()
    sc = load_scenario("survey").with_overrides(
        {"mission.guidance": "station", "mission.formation_policy": "adaptive"}
    )
    mission.simulate_scenario(sc, seed=0, duration=60.0)  # warm up
    best: dict[str, tuple[float, int, int, int, mission.MissionResult]] = {}
    for _ in range(2):
        for kind in ("scipy", "batched"):
            out = run(kind, sc)
            if kind not in best or out[0] < best[kind][0]:
                best[kind] = out
    (sc_cpu, sc_calls, sc_pts, shapes, r0), (b_cpu, b_calls, b_pts, _, r1) = (
        best["scipy"],
        best["batched"],
    )
    same = np.array_equal(r0.usv_pose, r1.usv_pose) and np.array_equal(r0.estimate, r1.estimate)
    fewer = sc_calls / b_calls
    status("guidance", "station optimum: objective calls, SciPy per start / batched",
           f"{sc_calls:,} / {b_calls:,} = {fewer:.1f}×", ">= 5× fewer", fewer >= 5.0)  # fmt: skip
    status("guidance", "station/adaptive survey mission (30 min), CPU, SciPy / batched",
           f"{sc_cpu / b_cpu:.2f}×")  # fmt: skip
    status("guidance", "same mission (USV track and estimates bit for bit)",
           "yes" if same else "NO", "same optimum", same)  # fmt: skip
    md = f"""## Guidance: the station policy's optimum

The survey's station/adaptive mission ({DURATION / 60:.0f} min, {shapes} formation shapes, each
searched once: `StationKeeper.optimum` is memoised per shape), in this process, CPU time, best
of 2 alternated runs. Anchor: the optimum as computed before, a
`scipy.optimize.minimize(method="Nelder-Mead")` per start (8 starts), a scalar objective call
per vertex move (`tests/oracles/station_optimum.py`). The library runs the 8 searches side by
side (`mission.policies.nelder_mead_batch`: SciPy's steps, one vectorized call per step for all
searches, with one search left also the candidates of its next step).

| optimum | objective calls | points evaluated | mission CPU |
|---|---:|---:|---:|
| SciPy, one search at a time (before) | {sc_calls:,} | {sc_pts:,} | {sc_cpu:.2f} s |
| **batched searches** | **{b_calls:,}** | {b_pts:,} | **{b_cpu:.2f} s** |

**{fewer:.1f}× fewer objective calls** (target ≥ 5×), the mission {sc_cpu / b_cpu:.2f}× faster;
the same mission: {"yes, bit for bit (USV track and estimates)" if same else "NO"}. Each call
costs a fixed overhead (the measurement model's argument handling) plus a little per point, so
the calls, not the points, set the cost. The grid (1681 points) is one call in both.
"""
    write_section("guidance", md)


if __name__ == "__main__":
    main()
