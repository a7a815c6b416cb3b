"""Benchmark: mission simulation speed, 4 AUVs over a 2-hour mission at 1 s steps.

Target (issue 9): >= 1000 simulated seconds per wall second. Also reports how the wall time
splits between the route planner (the re-plans) and the rest, and the accuracy headline.
"""

from __future__ import annotations

import time

import numpy as np

from _report import write_section
from usblkit import mission, planning
from usblkit.scenario import loads, preset_text

FOURTH_AUV = """
[[auv]]
name = "AUV 4"
x_m = 10.0
y_m = 30.0
depth_m = 800.0
min_spacing_m = 3.0
"""


def scenario(sigma_model: str):
    sc = loads(preset_text("paper-realistic-sl") + FOURTH_AUV)
    return sc.with_overrides(
        {
            "usbl.sigma_model": sigma_model,
            "usbl.gps_noise_m": 0.5,
            "usbl.heading_noise_deg": 0.1,
            "usbl.depth_noise_m": 0.2,
        }
    )


def timed_run(sc, seed: int) -> tuple[float, float, mission.MissionResult]:
    """Wall time of one run and the part of it spent in plan_route."""
    spent = [0.0]
    original = planning.plan_route

    def counting(*args, **kwargs):
        t = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t

    planning.plan_route = counting
    try:
        t0 = time.perf_counter()
        result = mission.simulate_scenario(sc, seed=seed, duration=7200.0)
        wall = time.perf_counter() - t0
    finally:
        planning.plan_route = original
    return wall, spent[0], result


def main() -> None:
    rows = []
    for model in ("constant", "snr"):
        sc = scenario(model)
        runs = [timed_run(sc, seed) for seed in range(3)]
        best = min(runs, key=lambda r: r[0])
        wall, plan, res = best
        s = res.summary()
        rows.append(
            (
                model,
                wall,
                plan,
                7200.0 / wall,
                s["replans"],
                s["fixes"],
                s["rms_error_m"],
                s["pcrlb_rms_m"],
                float(np.median([r[0] for r in runs])),
            )
        )
        print(
            f"sigma_model={model}: {wall:.2f} s wall ({plan:.2f} s planning), "
            f"{7200.0 / wall:.0f}x real time"
        )
    table = "\n".join(
        f"| `{m}` | {w:.2f} | {med:.2f} | {p:.2f} ({100 * p / w:.0f} %) | **{x:.0f}×** | {n} "
        f"| {f} | {rms:.3f} | {b:.3f} |"
        for m, w, p, x, n, f, rms, b, med in rows
    )
    header = (
        "| phase σ model | wall [s] best | wall [s] median | of which `plan_route` [s] "
        "| speed (sim s / wall s) | plans | fixes | RMS error [m] | PCRLB RMS [m] |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    md = f"""## Mission simulation (issue 9)

`usblkit.mission.simulate_scenario`: 4 AUVs (the `paper-realistic-sl` preset plus a fourth AUV),
a 2-hour mission at 1 s steps (7201 steps), GPS 0.5 m, heading 0.1°, depth 0.2 m noise; best of
3 seeds (median also shown). Target: ≥ 1000 simulated seconds per wall second.

{header}
{table}

The per-step work is the batched EKF/PCRLB prediction and ~0.8 TDMA slots (one
`usbl.simulate_measurements` call and two Kalman updates per fix); the geometry, link budget and
the PCRLB's measurement Jacobians are computed for the whole (step, AUV) grid in single
vectorized calls. The re-plans (`plan_route` in avoid mode, 12
contact angles, no refinement, one every `replan_distance_m` = 100 m of formation motion) are
the largest single cost.
"""
    write_section("mission", md)


if __name__ == "__main__":
    main()
