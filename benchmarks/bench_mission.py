"""Benchmark: mission simulation speed, 4 AUVs over a 2-hour mission at 1 s steps.

Target: >= 1000 simulated seconds per wall second. Also reports how the wall time
splits between the route planner (the re-plans) and the rest, and the accuracy headline; and
``usblkit simulate --out`` on the 2-hour ``paper`` preset with its PNG and GIF, in a
fresh process as a user runs it, split into simulation / PNG / GIF in this process, with the
GIF also written the previous way (matplotlib's ``PillowWriter``, a ``savefig`` per frame) as
the anchor.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter

from _report import write_section
from usblkit import mission, planning
from usblkit.figures import mission as mission_fig
from usblkit.figures._common import save_figure
from usblkit.scenario import load_scenario, loads, preset_text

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


class PillowShim:
    """The previous GIF writer behind BlitGifWriter's interface: ``savefig`` per frame."""

    def __init__(self, fig, path, *, fps, dpi, moving=(), redrawn_axes=()):  # type: ignore[no-untyped-def]
        self.writer = PillowWriter(fps=fps)
        self.ctx = self.writer.saving(fig, str(path), dpi)

    def __enter__(self):  # type: ignore[no-untyped-def]
        self.ctx.__enter__()
        return self.writer

    def __exit__(self, *exc):  # type: ignore[no-untyped-def]
        return self.ctx.__exit__(*exc)


def output_stages(repeat: int = 2) -> dict[str, float]:
    """Wall seconds (best of ``repeat``) of simulate / PNG / GIF (blitted and PillowWriter)."""
    sc = load_scenario("paper")
    out: dict[str, list[float]] = {k: [] for k in ("sim", "png", "gif", "gif_pillow")}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = mission.simulate_scenario(sc, seed=0)
            out["sim"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            save_figure(mission_fig.plot_mission(res, title="bench"), Path(tmp, "m.png"))
            out["png"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            mission_fig.animate_mission(res, Path(tmp, "m.gif"), frames=60)
            out["gif"].append(time.perf_counter() - t0)
            blit = mission_fig.BlitGifWriter
            mission_fig.BlitGifWriter = PillowShim  # type: ignore[misc,assignment]
            try:
                t0 = time.perf_counter()
                mission_fig.animate_mission(res, Path(tmp, "p.gif"), frames=60)
                out["gif_pillow"].append(time.perf_counter() - t0)
            finally:
                mission_fig.BlitGifWriter = blit  # type: ignore[misc]
    return {k: min(v) for k, v in out.items()}


def cli_simulate(repeat: int = 2) -> float:
    """Wall seconds (best of ``repeat``) of ``usblkit simulate --out`` on the paper preset."""
    exe = Path(sys.executable).with_name("usblkit")
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            cmd = [str(exe), "simulate", "-s", "paper", "--out", str(Path(tmp, f"r{i}"))]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    load0 = os.getloadavg()[0]
    t_cli = cli_simulate()
    st = output_stages()
    load1 = os.getloadavg()[0]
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
    md = f"""## Mission simulation

`usblkit.mission.simulate_scenario`: 4 AUVs (the `paper-realistic-sl` preset plus a fourth AUV),
a 2-hour mission at 1 s steps (7201 steps), GPS 0.5 m, heading 0.1°, depth 0.2 m noise; best of
3 seeds (median also shown). Target: ≥ 1000 simulated seconds per wall second.

{header}
{table}

### `usblkit simulate --out`

The 2-hour `paper` preset (7200 s) with every output (CSVs, JSON, PNG, 60-frame GIF), as a
user runs it (fresh process, imports included): **{t_cli:.2f} s, {7200.0 / t_cli:.0f}×
real time** (target ≥ 1000×). In this process (best of 2): simulation {st["sim"]:.2f} s, PNG
{st["png"]:.2f} s, GIF **{st["gif"]:.2f} s** blitted (layout drawn once, only the following
panel and the growing curves redrawn, frames copied from the Agg buffer, one palette) against
**{st["gif_pillow"]:.2f} s** with `PillowWriter` (two full draws with constrained layout per
frame): {st["gif_pillow"] / st["gif"]:.1f}× faster. Simulation + PNG + GIF:
{7200.0 / (st["sim"] + st["png"] + st["gif"]):.0f}× real time. Load average (1 min, 2 cores)
{load0:.1f} before, {load1:.1f} after. The per-fix measurement no longer validates its
arguments (`usbl.MeasurementConstants` checked once, `usbl.measure_one` per fix, bitwise
`simulate_measurements`).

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
