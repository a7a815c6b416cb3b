"""Latency of the explorer: model time of a re-plan and a map, and drag -> new route.

Model part (no browser): ``state.plan_view`` and ``state.usv_map`` on the paper scenario.
Browser part (needs Chromium + chromedriver + selenium): starts ``usblkit explore`` on a free
127.0.0.1 port, drags AUV 3 back and forth and times, in the page's own clock, pointer-up -> the
new route's data in the page -> the next frame drawn after it (a ``pointerup`` listener and a
listener on the route's data source; requestAnimationFrame + setTimeout 0 marks the end of the
frame that paints it). Also reported: the time until Selenium's 20 ms polling sees the new
route length (an upper bound: each poll is a WebDriver round trip that waits for the page).
Saves screenshots to docs/figures/explore-*.png.
Run: ``.venv/bin/python benchmarks/bench_explore.py`` (``--model-only``: no browser).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from usblkit.explorer import state as st


def model_times(n: int = 7) -> None:
    sc = st.load_state("paper")
    st.plan_view(sc)
    plans = [st.plan_view(sc).elapsed_ms for _ in range(n)]
    maps = [st.usv_map(sc, n_points=121).elapsed_ms for _ in range(n)]
    print(f"plan_view (m = 3): median {statistics.median(plans):.0f} ms, max {max(plans):.0f} ms")
    print(f"usv_map 121x121: median {statistics.median(maps):.1f} ms, max {max(maps):.1f} ms")


#: In-page timestamps [ms, Date.now()]: every pointerup, and per change of the route's data
#: source (its time, the end of the next frame).
_PAGE_CLOCK = """
window._up = []; window._drawn = [];
document.addEventListener('pointerup', () => window._up.push(Date.now()), true);
const route = Bokeh.documents[0].get_model_by_name('route_source');
route.properties.data.change.connect(() => {
  const t = Date.now();
  requestAnimationFrame(() => setTimeout(() => window._drawn.push([t, Date.now()]), 0));
});
"""


def browser_times(n: int = 10) -> None:
    import test_explorer_browser as tb

    out = Path(__file__).resolve().parents[1] / "docs" / "figures"

    class _Tmp:
        def mktemp(self, name: str) -> Path:
            return Path(tempfile.mkdtemp(prefix=name))

    tmp = _Tmp()
    srv_gen = tb.server.__wrapped__(tmp)  # type: ignore[attr-defined]
    url, _cwd = next(srv_gen)
    drv_gen = tb.driver.__wrapped__()  # type: ignore[attr-defined]
    d = next(drv_gen)
    d.get(url)
    tb._wait(lambda: d.execute_script("return window.Bokeh?.documents?.length > 0"), what="JS")
    tb._wait(lambda: tb._route_length(d), what="route")
    time.sleep(1.0)
    d.save_screenshot(str(out / "explore-paper.png"))
    d.execute_script(_PAGE_CLOCK)
    lat, drawn, data = [], [], []
    points = [(36.0, 40.0), (40.0, 44.0)]
    for i in range(n):
        a, b = points[i % 2], points[(i + 1) % 2]
        before = tb._route_length(d)
        tb._drag(d, tb._data_to_viewport(d, "plan", *a), tb._data_to_viewport(d, "plan", *b))
        t0 = time.perf_counter()  # the pointer is up when perform() returns
        tb._wait(lambda: (v := tb._route_length(d)) and v != before, what="new route")  # noqa: B023
        lat.append((time.perf_counter() - t0) * 1e3)
        tb._wait(lambda: d.execute_script("return window._drawn.length") > i, what="frame")  # noqa: B023
        up = d.execute_script("return window._up[window._up.length - 1]")
        t_data, t_drawn = d.execute_script("return window._drawn[window._drawn.length - 1]")
        data.append(t_data - up)
        drawn.append(t_drawn - up)
        if i == 0:
            d.save_screenshot(str(out / "explore-dragged.png"))
        timing = tb._text(d, "timing")
        print(f"  drag {i}: data {data[-1]:.0f} ms, drawn {drawn[-1]:.0f} ms ({timing})")
        time.sleep(0.5)
    for what, xs in (("route data in the page", data), ("route drawn", drawn)):
        print(f"pointer-up -> {what} [ms]: " + ", ".join(f"{x:.0f}" for x in xs))
        print(f"  median {statistics.median(xs):.0f} ms, max {max(xs):.0f} ms")
    print("Selenium polling sees the new length [ms]: " + ", ".join(f"{x:.0f}" for x in lat))
    print(f"  median {statistics.median(lat):.0f} ms; page timing: {tb._text(d, 'timing')}")
    tb._widget(d, "mc_run", "button_el").click()
    tb._wait(lambda: "done in" in tb._text(d, "mc_progress"), timeout=120, what="MC")
    d.save_screenshot(str(out / "explore-montecarlo.png"))
    tb._type_into(d, "depth", "-5")
    tb._wait(lambda: "error" in tb._text(d, "status"), what="error")
    d.save_screenshot(str(out / "explore-error.png"))
    for gen in (drv_gen, srv_gen):
        next(gen, None)


if __name__ == "__main__":
    model_times()
    if "--model-only" not in sys.argv:
        browser_times()
