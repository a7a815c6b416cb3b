"""Latency of the explorer: pointer-up -> route drawn, in the page's own clock, for m = 3 and 5.

Browser part (needs Chromium + chromedriver + selenium): starts ``usblkit explore`` on a free
127.0.0.1 port (the server and the headless browser on the same machine, the same cores), drags
AUV 3 back and forth and times, **in the page's clock**, pointer-up -> the new route's data in
the page -> the end of the next frame drawn after it (a ``pointerup`` listener on the document;
a listener on the route's data source, then requestAnimationFrame + setTimeout 0 marks the end
of the frame that paints it). Both AUV counts run in one process, one after the other, with
the machine's load (``os.getloadavg``) before and after: on a shared machine only numbers of
one run compare. The target is the 90th percentile of "route drawn" ≤ 200 ms for m ≤ 5.

Model part (no browser): ``state.plan_view`` and ``state.usv_map`` on the same scenarios.
Also saves the page's screenshots at 1280 and 1920 px to docs/figures/explore-*.png.

Run: ``.venv/bin/python benchmarks/bench_explore.py`` (``--model-only``: no browser;
``--drags N``: drags per AUV count, default 20).
"""

from __future__ import annotations

import copy
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from _report import write_section
from usblkit.explorer import state as st

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
#: Two more AUVs for the m = 5 scenario (east, north) [m]: clear of the paper's three.
EXTRA_AUVS = ((10.0, 30.0), (48.0, 36.0))


def scenario(m: int) -> st.Scenario:
    """The paper scenario with ``m`` (3..5) AUVs."""
    data = st.load_state("paper").to_dict()
    for k, (x, y) in enumerate(EXTRA_AUVS[: m - 3]):
        table = copy.deepcopy(data["auv"][0])
        table.update(name=f"AUV {4 + k}", x_m=x, y_m=y)
        data["auv"].append(table)
    return st.build(data, source=f"paper, m = {m}")


def percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs, dtype=float), q))


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def model_times(n: int = 9) -> None:
    for m in (3, 5):
        sc = scenario(m)
        st.plan_view(sc)
        plans = [st.plan_view(sc).elapsed_ms for _ in range(n)]
        maps = [st.usv_map(sc, n_points=121).elapsed_ms for _ in range(n)]
        print(
            f"m = {m}: plan_view median {statistics.median(plans):.0f} ms "
            f"(p90 {percentile(plans, 90):.0f}); usv_map 121x121 median "
            f"{statistics.median(maps):.1f} ms"
        )


#: In-page timestamps [ms, performance.now()]: every pointerup, and per change of the route's
#: data source (its time, the end of the next frame).
_PAGE_CLOCK = """
window._up = []; window._drawn = [];
document.addEventListener('pointerup', () => window._up.push(performance.now()), true);
const route = Bokeh.documents[0].get_model_by_name('route_source');
route.properties.data.change.connect(() => {
  const t = performance.now();
  requestAnimationFrame(() => setTimeout(() => window._drawn.push([t, performance.now()]), 0));
});
"""


def browser_times(drags: int) -> dict[int, list[float]]:
    import test_explorer_browser as tb

    results: dict[int, list[float]] = {}
    d = tb.new_driver(1280, 1500)
    try:
        for m in (3, 5):
            cwd = Path(tempfile.mkdtemp(prefix="bench-explore-"))
            (cwd / "scenario.toml").write_text(st.scenario_toml(scenario(m)))
            proc, url = tb.start_server(cwd, "--scenario", "scenario.toml")
            try:
                results[m] = _drag_series(tb, d, url, m, drags)
            finally:
                tb.stop_server(proc)
        _screenshots(tb)
    finally:
        tb.quit_driver(d)
    return results


def _drag_series(tb, d, url: str, m: int, drags: int) -> list[float]:  # type: ignore[no-untyped-def]
    tb.open_page(d, url)
    time.sleep(1.0)
    d.execute_script(_PAGE_CLOCK)
    data, drawn = [], []
    points = [(36.0, 40.0), (40.0, 44.0)]
    for i in range(drags + 1):  # the first drag warms up (not counted)
        a, b = points[i % 2], points[(i + 1) % 2]
        n_before = d.execute_script("return window._drawn.length")
        tb._drag_data(d, a, b)
        tb._wait(lambda n=n_before: d.execute_script("return window._drawn.length") > n,  # type: ignore[misc]
                 what="the route drawn")  # fmt: skip
        up = d.execute_script("return window._up[window._up.length - 1]")
        t_data, t_drawn = d.execute_script("return window._drawn[window._drawn.length - 1]")
        if i:
            data.append(t_data - up)
            drawn.append(t_drawn - up)
        time.sleep(0.3)
    print(f"m = {m} ({drags} drags):")
    for what, xs in (("route data in the page", data), ("route drawn", drawn)):
        print(
            f"  pointer-up -> {what}: median {statistics.median(xs):.0f} ms, "
            f"p90 {percentile(xs, 90):.0f} ms, max {max(xs):.0f} ms"
        )
    print("  drawn [ms]: " + ", ".join(f"{x:.0f}" for x in drawn))
    return drawn


def _screenshots(tb) -> None:  # type: ignore[no-untyped-def]
    cwd = Path(tempfile.mkdtemp(prefix="bench-explore-shots-"))
    proc, url = tb.start_server(cwd)
    try:
        for width, height, name in (
            (1280, 1700, "explore-paper.png"),
            (1920, 1300, "explore-1920.png"),
        ):
            d = tb.new_driver(width, height)
            try:
                tb.open_page(d, url)
                time.sleep(1.0)
                if width == 1280:
                    tb._drag_data(d, (36.0, 40.0), (40.0, 44.0))
                    tb._wait(lambda d=d: "move AUV 3" in tb._edits(d), what="drag")
                    time.sleep(1.0)
                d.save_screenshot(str(FIGURES / name))
                scroll = d.execute_script(
                    "return [document.documentElement.scrollWidth, window.innerWidth]"
                )
                print(f"screenshot {name}: page width {scroll[0]} px in a {scroll[1]} px window")
            finally:
                tb.quit_driver(d)
        d = tb.new_driver(1280, 1000)
        try:
            tb.open_page(d, url)
            tb._type_into(d, "turning_radius", "20")
            tb._wait(lambda: "lies inside" in tb._text(d, "status"), what="error")
            time.sleep(1.0)
            d.save_screenshot(str(FIGURES / "explore-error.png"))
        finally:
            tb.quit_driver(d)
    finally:
        tb.stop_server(proc)


if __name__ == "__main__":
    drags = int(sys.argv[sys.argv.index("--drags") + 1]) if "--drags" in sys.argv else 20
    print(f"before: {load()} ({os.cpu_count()} CPUs)")
    model_times()
    if "--model-only" not in sys.argv:
        before = load()
        res = browser_times(drags)
        rows = []
        for m, xs in res.items():
            verdict = "meets" if percentile(xs, 90) <= 200.0 else "misses"
            print(f"m = {m}: route drawn p90 {percentile(xs, 90):.0f} ms ({verdict} 200 ms)")
            rows.append(
                f"| {m} | {len(xs)} | {statistics.median(xs):.0f} | {percentile(xs, 90):.0f} | "
                f"{max(xs):.0f} | {verdict} |"
            )
        write_section(
            "explore",
            "## Explorer: pointer-up -> route drawn (`bench_explore.py`)\n\n"
            "Page clock, headless Chromium and the server on the same machine; "
            f"{before} before, {load()} after.\n\n"
            "| AUVs m | drags | median [ms] | p90 [ms] | max [ms] | p90 ≤ 200 ms |\n"
            "|---:|---:|---:|---:|---:|---|\n" + "\n".join(rows),
        )
    print(f"after: {load()}")
