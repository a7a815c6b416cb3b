"""Benchmark: CLI start-up and the rates behind the cost estimates of usblkit.budget.

Start-up: wall and CPU time of ``usblkit --help`` (target < 0.5 s) and ``usblkit scenario
list`` (target <= 0.3 s) as a fresh process, best of several runs, next to a bare ``python -c
pass``. Rates: a short run of
each computation whose cost usblkit.budget estimates, measured work units per second next to the
rate the budget assumes (an estimate within a factor ~2 is what the budget needs).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _report import status, write_section
from usblkit import analysis, budget, mission, planning, sweep
from usblkit.scenario import load_scenario

SCRIPT = Path(sys.executable).with_name("usblkit")


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def best_wall(cmd: list[str], repeats: int = 7) -> tuple[float, float]:
    """Best wall and best CPU time [s] of ``cmd`` as a fresh process."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeats):
        c0, t0 = children_cpu(), time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, children_cpu() - c0)
    return best, best_cpu


def timed(fn: object, *args: object, **kw: object) -> float:
    t0 = time.perf_counter()
    fn(*args, **kw)  # type: ignore[operator]
    return time.perf_counter() - t0


def rates() -> list[tuple[str, float, float]]:
    sc = load_scenario("paper")
    rows = []
    for est in ("known-depth", "shared-offset"):
        s = sc.with_overrides({"montecarlo.samples": 20000, "montecarlo.estimator": est})
        work = 20000 * sum(s.montecarlo.m_values) * len(s.montecarlo.horizontal_distances)
        dt = timed(analysis.run_scenario_trials, s, seed=0)
        rows.append((f"Monte Carlo, {est} [AUV-samples/s]", work / dt, budget.RATE_MC[est]))
    s = sc.with_overrides({"mission.duration_s": 1200.0})
    dt = timed(mission.simulate_scenario, s, seed=0)
    rows.append(("mission [AUV-steps/s]", 1200 * len(s.auvs) / dt, budget.RATE_MISSION))
    phi = analysis.azimuths_from_step(8, None)
    dt = timed(analysis.fim_map, phi, max_distance=3000.0, max_depth=1000.0, n_points=1001,
               array=sc.array(), phase_noise=0.01)  # fmt: skip
    rows.append(("lg det map, m = 8 [grid points/s]", 1001**2 / dt, budget.RATE_FIM))
    rng = np.random.default_rng(1)
    for n, exact in ((6, True), (10, False)):
        c = np.column_stack([rng.uniform(0, 200, n), rng.uniform(0, 200, n), np.full(n, 3.0)])
        options = planning.PlannerOptions(angle_samples=72)
        dt = timed(planning.plan_route, [-20.0, -20.0, 0.0], [250.0, 250.0, 0.0], c,
                   turning_radius=3.0, options=options)  # fmt: skip
        cost = budget.plan_cost(n_circles=n, angle_samples=72, exact=exact)
        rate = budget.RATE_PLAN_EXACT if exact else budget.RATE_PLAN_HEURISTIC
        rows.append((f"planner, {n} circles, {'exact' if exact else 'heuristic'} [units/s]",
                     cost.work / dt, rate))  # fmt: skip
    from usblkit.sweep.missions import MissionSweep, run_mission_sweep

    spec = MissionSweep(load_scenario("paper"), n_missions=100, duration=20.0)
    dt = timed(run_mission_sweep, spec, scheduler="synchronous")
    per = spec.cost(parallel=1).seconds / spec.n_cells
    rows.append(("short missions (paper, 20 s) [missions/s]", spec.n_cells / dt, 1.0 / per))
    tiny = sweep.loads_sweep(
        "[axes]\nm = [1, 2]\nhorizontal_distance_m = { start = 0.0, "
        "stop = 3000.0, num = 1000 }\n[run]\ncells_per_task = 1\n"
    )
    dt = timed(sweep.run_sweep, tiny, scheduler="synchronous", max_seconds=None)
    rows.append(("sweep, one-cell tasks [tasks/s]", 2000 / dt, 1.0 / budget.TASK_S))
    return rows


def main() -> None:
    usblkit = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "usblkit"]
    load0 = os.getloadavg()[0]
    bare = best_wall([sys.executable, "-c", "pass"])
    helps = best_wall([*usblkit, "--help"])
    lists = best_wall([*usblkit, "scenario", "list"])
    load1 = os.getloadavg()[0]
    status("cli", "`usblkit --help`, fresh process (best of 7, wall)", f"{helps[0] * 1e3:.0f} ms",
           "< 500 ms", helps[0] < 0.5)  # fmt: skip
    status("cli", "`usblkit scenario list`, fresh process (best of 7, wall)",
           f"{lists[0] * 1e3:.0f} ms (CPU {lists[1] * 1e3:.0f} ms)", "<= 300 ms",
           lists[0] <= 0.3)  # fmt: skip
    lines = [
        "## CLI start-up and cost estimates",
        "",
        "Fresh process, best of 7, wall clock and CPU time (user + sys) of each; load average",
        f"(1 min, 2 cores) {load0:.1f} before, {load1:.1f} after. Models, NumPy, SciPy,",
        "Matplotlib, Rich and Dask are imported only inside the commands that need them.",
        "",
        "| command | wall time | CPU time | target |",
        "|---|---:|---:|---:|",
        f"| `python -c pass` (interpreter alone) | {bare[0] * 1e3:.0f} ms | "
        f"{bare[1] * 1e3:.0f} ms | |",
        f"| `usblkit --help` | {helps[0] * 1e3:.0f} ms | {helps[1] * 1e3:.0f} ms | < 500 ms |",
        "| `usblkit scenario list` (the presets' TOML alone: no NumPy, no models) | "
        f"{lists[0] * 1e3:.0f} ms | {lists[1] * 1e3:.0f} ms | <= 300 ms |",
        "",
        "Rates behind `usblkit.budget` (one short run each; the budget refuses an estimate above",
        "2 min or 4 GB without `--force`, so a factor of ~2 either way is harmless):",
        "",
        "| computation | measured rate | rate assumed |",
        "|---|---|---|",
    ]
    for name, measured, assumed in rates():
        lines.append(f"| {name} | {measured:.3g} | {assumed:.3g} |")
    write_section("cli", "\n".join(lines))


if __name__ == "__main__":
    main()
