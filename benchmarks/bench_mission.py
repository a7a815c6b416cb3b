"""Benchmark: mission simulation speed, 4 AUVs over a 2-hour mission at 1 s steps.

Target: >= 1000 simulated seconds per CPU second. Also reports how the CPU time splits between
the route planner (the re-plans) and the rest, and the accuracy headline; and ``usblkit
simulate --out`` on the 2-hour ``paper`` preset: as a user runs it (fresh processes, with and
without the outputs, alternated: target <= 1.5x), and split into simulation / CSVs / PNG / GIF
in this process, with the GIF also written the previous way (matplotlib's ``PillowWriter``, a
``savefig`` per frame) as the anchor; and the floor of the outputs, what writing them costs
with no drawing at all (Matplotlib's import, the CSVs, PNG-encoding the figure's pixels,
mapping the GIF's frames onto one palette and encoding them).
"""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

from _report import status, write_section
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
    """CPU time of one run (this process) and the part of it spent in plan_route."""
    spent = [0.0]
    original = planning.plan_route

    def counting(*args, **kwargs):
        t = time.process_time()
        try:
            return original(*args, **kwargs)
        finally:
            spent[0] += time.process_time() - t

    planning.plan_route = counting
    try:
        t0 = time.process_time()
        result = mission.simulate_scenario(sc, seed=seed, duration=7200.0)
        wall = time.process_time() - t0
    finally:
        planning.plan_route = original
    return wall, spent[0], result


class PillowShim:
    """The previous GIF writer behind BlitGifWriter's interface: ``savefig`` per frame (its
    layout engine runs on every frame, so :meth:`lay_out` has nothing to do)."""

    def __init__(self, fig, path, *, fps, dpi, moving=(), growing=()):  # type: ignore[no-untyped-def]
        self.canvas = FigureCanvasAgg(fig)
        self.writer = PillowWriter(fps=fps)
        self.ctx = self.writer.saving(fig, str(path), dpi)

    def __enter__(self):  # type: ignore[no-untyped-def]
        self.ctx.__enter__()
        return self

    def __exit__(self, *exc):  # type: ignore[no-untyped-def]
        return self.ctx.__exit__(*exc)

    def lay_out(self) -> None:
        pass

    def grab_frame(self) -> None:
        self.writer.grab_frame()


def cpu_of(fn, *args, **kwargs) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    """CPU seconds of ``fn(*args, **kwargs)`` in this process, and its result."""
    t0 = time.process_time()
    out = fn(*args, **kwargs)
    return time.process_time() - t0, out


def _pillow_gif(r: mission.MissionResult, path: Path, frames: int = 60) -> None:
    blit = mission_fig.BlitGifWriter
    mission_fig.BlitGifWriter = PillowShim  # type: ignore[misc,assignment]
    try:
        mission_fig.animate_mission(r, path, frames=frames)
    finally:
        mission_fig.BlitGifWriter = blit  # type: ignore[misc]


def _csvs(r: mission.MissionResult) -> None:
    from usblkit.cli.simulate import slots_csv, tracks_csv, usv_csv

    tracks_csv(r), slots_csv(r), usv_csv(r)


def _png(r: mission.MissionResult, path: Path) -> None:
    save_figure(mission_fig.plot_mission(r, title="bench"), path)


def _pixels(png: Path, gif: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    """The written PNG's pixels and the GIF's frames (RGB)."""
    with Image.open(png) as im:
        rgba = np.asarray(im.convert("RGBA"))
    frames = []
    with Image.open(gif) as im:
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")))
    return rgba, frames


def _encode_png(rgba: np.ndarray, path: Path) -> None:
    Image.fromarray(rgba).save(path, format="png")


def _encode_gif(frames: list[np.ndarray], path: Path) -> None:
    """The frames onto one palette (of the first, no dithering) and into a GIF."""
    first = Image.fromarray(frames[0]).quantize(colors=255, dither=Image.Dither.NONE)
    rest = [Image.fromarray(f).quantize(palette=first, dither=Image.Dither.NONE)
            for f in frames[1:]]  # fmt: skip
    first.save(path, format="GIF", save_all=True, append_images=rest, duration=100, loop=0)


def output_stages(repeat: int = 2) -> dict[str, float]:
    """CPU seconds (best of ``repeat``) of simulate / CSVs / PNG / GIF (and with PillowWriter),
    and of encoding the PNG's and the GIF's pixels alone (the floor)."""
    sc = load_scenario("paper")
    keys = ("sim", "csv", "png", "gif", "gif_pillow", "png_encode", "gif_encode", "png_w", "png_h")
    out: dict[str, list[float]] = {k: [] for k in keys}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            t, r = cpu_of(mission.simulate_scenario, sc, seed=0)
            out["sim"].append(t)
            out["csv"].append(cpu_of(_csvs, r)[0])
            out["png"].append(cpu_of(_png, r, Path(tmp, "m.png"))[0])
            gif = cpu_of(mission_fig.animate_mission, r, Path(tmp, "m.gif"), frames=60)[0]
            out["gif"].append(gif)
            out["gif_pillow"].append(cpu_of(_pillow_gif, r, Path(tmp, "p.gif"))[0])
            png, frames = _pixels(Path(tmp, "m.png"), Path(tmp, "m.gif"))
            out["png_h"].append(png.shape[0])
            out["png_w"].append(png.shape[1])
            out["png_encode"].append(cpu_of(_encode_png, png, Path(tmp, "e.png"))[0])
            out["gif_encode"].append(cpu_of(_encode_gif, frames, Path(tmp, "e.gif"))[0])
    return {k: min(v) for k, v in out.items()}


def matplotlib_import() -> float:
    """CPU seconds [s] of importing the figure modules in a fresh process (usblkit's models
    imported first, as ``simulate`` has them)."""
    code = (
        "import time; import usblkit.mission; t = time.process_time(); "
        "import usblkit.figures.mission; print(time.process_time() - t)"
    )
    runs = [
        float(
            subprocess.run(
                [sys.executable, "-c", code], check=True, capture_output=True, text=True
            ).stdout
        )  # fmt: skip
        for _ in range(3)
    ]
    return min(runs)


def children_cpu() -> float:
    """CPU time [s] (user + sys) of every finished child process so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def cli_simulate(repeat: int = 3) -> dict[str, tuple[float, float]]:
    """Best (wall, CPU) [s] of ``usblkit simulate`` on the paper preset, as a fresh process,
    with and without ``--out`` (every output), the two runs alternated."""
    exe = Path(sys.executable).with_name("usblkit")
    base = [str(exe)] if exe.exists() else [sys.executable, "-m", "usblkit"]
    best = {"plain": (math.inf, math.inf), "out": (math.inf, math.inf)}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            for kind in ("plain", "out"):
                cmd = [*base, "simulate", "-s", "paper"]
                if kind == "out":
                    cmd += ["--out", str(Path(tmp, f"r{i}"))]
                c0, t0 = children_cpu(), time.perf_counter()
                subprocess.run(cmd, check=True, capture_output=True)
                wall, cpu = time.perf_counter() - t0, children_cpu() - c0
                w, c = best[kind]
                best[kind] = (min(w, wall), min(c, cpu))
    return best


def main() -> None:
    from usblkit import _kernels

    _kernels.compile_all()  # the planner's clearance loop: loaded once per process
    load0 = os.getloadavg()[0]
    cli = cli_simulate()
    st = output_stages()
    mpl_import = matplotlib_import()
    load1 = os.getloadavg()[0]
    rows = []
    for model in ("constant", "snr"):
        sc = scenario(model)
        mission.simulate_scenario(sc, seed=0, duration=60.0)  # warm up
        runs = [timed_run(sc, seed) for seed in range(3)]
        cpu, plan, _ = min(runs, key=lambda r: r[0])  # the speed: the fastest of the runs
        res = runs[0][2]  # the accuracy and counts: seed 0's mission, whichever ran fastest
        s = res.summary()
        slots_per_step = s["slots"] / res.times.size
        rows.append((model, cpu, plan, 7200.0 / cpu, s["replans"], s["fixes"], s["rms_error_m"],
                     s["pcrlb_rms_m"], float(np.median([r[0] for r in runs]))))  # fmt: skip
        print(f"sigma_model={model}: {cpu:.2f} s CPU ({plan:.2f} s planning)")
    table = "\n".join(
        f"| `{m}` | {w:.2f} | {med:.2f} | {p:.2f} ({100 * p / w:.0f} %) | **{x:.0f}×** | {n} "
        f"| {f} | {rms:.3f} | {b:.3f} |"
        for m, w, p, x, n, f, rms, b, med in rows
    )
    header = (
        "| phase σ model | CPU [s] best | CPU [s] median | of which `plan_route` [s] "
        "| speed (sim s / CPU s) | plans | fixes | RMS error [m] | PCRLB RMS [m] |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    (pw, pc), (ow, oc) = cli["plain"], cli["out"]
    ratio_cpu, ratio_wall = oc / pc, ow / pw
    outputs = st["csv"] + st["png"] + st["gif"]
    fixed = mpl_import + st["csv"] + st["png"]
    floor = mpl_import + st["csv"] + st["png_encode"] + st["gif_encode"]
    png_px = f"{st['png_w']:.0f} × {st['png_h']:.0f}"
    status("mission", "mission API, 2 h, 4 AUVs (`constant`)", f"{rows[0][3]:.0f}× real time (CPU)",
           ">= 1000×", rows[0][3] >= 1000.0)  # fmt: skip
    status("mission", "`simulate --out` / `simulate` (fresh processes, CPU)",
           f"{ratio_cpu:.2f}× (wall {ratio_wall:.2f}×)", "<= 1.5×", ratio_cpu <= 1.5)  # fmt: skip
    status("mission", "`simulate --out`: the outputs' floor (no drawing) / what the target leaves",
           f"{floor:.2f} s / {0.5 * pc:.2f} s")  # fmt: skip
    status("mission", "GIF, 60 frames: `BlitGifWriter` vs `PillowWriter` (CPU)",
           f"{st['gif_pillow'] / st['gif']:.1f}× less ({st['gif']:.2f} s)")  # fmt: skip
    md = f"""## Mission simulation

`usblkit.mission.simulate_scenario`: 4 AUVs (the `paper-realistic-sl` preset plus a fourth AUV),
a 2-hour mission at 1 s steps (7201 steps), GPS 0.5 m, heading 0.1°, depth 0.2 m noise; CPU time
of this process (the compiled kernels loaded), best of 3 seeds (median also shown); plans,
fixes and errors are seed 0's mission (the same numbers in every run). Target: ≥ 1000
simulated seconds per CPU second.

{header}
{table}

### `usblkit simulate --out`

The 2-hour `paper` preset (7200 s) as a user runs it, a fresh process each time (imports
included), with every output (`--out`: CSVs, JSON, PNG, 60-frame GIF) and without (the summary
table only), alternated, best of 3: **{oc:.2f} s CPU with the outputs against {pc:.2f} s
without, {ratio_cpu:.2f}×** (wall {ow:.2f} s / {pw:.2f} s, {ratio_wall:.2f}×; target ≤ 1.5×).

In this process (CPU, best of 2): simulation {st["sim"]:.2f} s; outputs {outputs:.2f} s:
CSVs {st["csv"]:.2f} s (formatted column-wise), PNG {st["png"]:.2f} s (300 dpi: the layout
in a draw without rendering, a draw, PNG encoding), GIF **{st["gif"]:.2f} s**
(`figures._animation.BlitGifWriter`: layout
once; legends, labels, scale bar and the right panel's axes drawn once, as background or as
overlay layers blended over the moving data; the error and 2σ curves grow, only their new
points drawn, the dashes continued; the left panel's x or y axis composited from its last
rendering while its limits hold; frames copied from the Agg buffer; one palette) against
**{st["gif_pillow"]:.2f} s** with `PillowWriter` (two full draws with constrained layout per
frame): {st["gif_pillow"] / st["gif"]:.1f}× less. What is left of a GIF frame is what moves:
the left panel follows the formation, so its ticks and tick labels are drawn anew when its
limits change (Matplotlib's `Axis.draw`: text layout and glyphs), its title and data every
frame; then the GIF encoding (Pillow: palette, frame differences, LZW). The target leaves
{0.5 * pc:.2f} s for every output together; Matplotlib's import ({mpl_import:.2f} s in a fresh
process), the CSVs and the PNG are {fixed:.2f} s of that before the GIF. **The floor**, what
the same files cost with nothing drawn at all: Matplotlib's import, the CSVs, PNG-encoding
the figure's {png_px} pixels ({st["png_encode"]:.2f} s) and mapping the GIF's 60 frames
onto one palette and encoding them ({st["gif_encode"]:.2f} s): **{floor:.2f} s**, against the
{0.5 * pc:.2f} s the target leaves. Load average (1 min, 2 cores) {load0:.1f} before,
{load1:.1f} after these runs.

The per-step work is the batched EKF/PCRLB prediction and {slots_per_step:.2f} TDMA slots per
step (one `usbl.simulate_measurements` call and two Kalman updates per fix); the geometry,
link budget and the PCRLB's measurement Jacobians are computed for the whole (step, AUV) grid
in single vectorized calls. The re-plans (`plan_route` in avoid mode, 12 contact angles, no
refinement, one every `replan_distance_m` = 100 m of formation motion) are the largest single
cost.
"""
    write_section("mission", md)


if __name__ == "__main__":
    main()
