"""``usblkit explore`` in a real browser: Debian's Chromium driven by Selenium.

The server runs as a subprocess bound to 127.0.0.1 on a free port and stops by itself
(``--stop-after``); the browser is the system Chromium with the system chromedriver (nothing is
downloaded). Skips with the reason where either is missing.
"""

from __future__ import annotations

import math
import os
import re
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from usblkit import acoustics
from usblkit.cli import app

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
pytest.importorskip("bokeh", reason="bokeh (the [explore] extra) is not installed")

from selenium.webdriver.common.actions.action_builder import ActionBuilder  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402

from usblkit.explorer import state as st  # noqa: E402

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = (
    "--headless --no-sandbox --disable-gpu --disable-background-networking "
    "--disable-component-update --disable-sync --no-first-run"
).split()

# Finds the BokehJS view of the model called `name` (views live under nested shadow roots).
_FIND_VIEW = """
const m = Bokeh.documents[0].get_model_by_name(arguments[0]);
function find(v) {
  if (v.model === m) return v;
  for (const c of (v.child_views ?? [])) { const r = find(c); if (r) return r; }
  return null;
}
const roots = typeof Bokeh.index.roots === 'function' ? Bokeh.index.roots() : Bokeh.index.roots;
let view = null;
for (const r of roots) { view = view ?? find(r); }
"""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    if not (os.access(CHROMIUM, os.X_OK) and os.access(DRIVER, os.X_OK)):
        pytest.skip(
            f"no Chromium/chromedriver at {CHROMIUM} / {DRIVER} "
            "(tools/ensure-chromium installs Debian's chromium and chromium-driver)"
        )
    cwd = tmp_path_factory.mktemp("explore")
    cmd = [sys.executable, "-c", "from usblkit.cli import main; main()", "explore"]
    proc = subprocess.Popen(
        [*cmd, "--port", "0", "--host", "127.0.0.1", "--stop-after", "300"],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    url = None
    deadline = time.monotonic() + 90
    while url is None and time.monotonic() < deadline and proc.poll() is None:
        if sel.select(timeout=1.0):
            found = re.search(r"serving (http://127\.0\.0\.1:\d+/)", proc.stdout.readline())
            url = found.group(1) if found else None
    if url is None:
        proc.kill()
        pytest.fail(f"the explorer did not start: {proc.stderr.read() if proc.stderr else ''}")
    yield url, cwd
    proc.terminate()
    proc.wait(timeout=30)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


@pytest.fixture(scope="module")
def driver() -> Iterator[Any]:
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS:
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="usblkit-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    opts.add_argument("--window-size=1300,1500")
    d = webdriver.Chrome(service=webdriver.ChromeService(DRIVER), options=opts)
    yield d
    d.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _wait(cond: Callable[[], Any], timeout: float = 30.0, what: str = "") -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _text(d: Any, name: str) -> str:
    return str(d.execute_script(f"return Bokeh.documents[0].get_model_by_name('{name}').text"))


def _route_length(d: Any) -> float | None:
    found = re.search(r"route length: <b id='route-length'>([0-9.]+) m", _text(d, "route_info"))
    return float(found.group(1)) if found else None


@pytest.fixture
def page(server: tuple[str, Path], driver: Any) -> Any:
    driver.get(server[0])
    _wait(
        lambda: driver.execute_script("return window.Bokeh?.documents?.length > 0"),
        what="BokehJS",
    )
    _wait(lambda: _route_length(driver), what="the first route")
    return driver


def _data_to_viewport(d: Any, plot: str, x: float, y: float) -> tuple[float, float]:
    sx, sy = d.execute_script(
        _FIND_VIEW + "const r = view.canvas_view.el.getBoundingClientRect();"
        "return [r.left + view.frame.x_scale.compute(arguments[1]),"
        " r.top + view.frame.y_scale.compute(arguments[2])];",
        plot,
        x,
        y,
    )
    return float(sx), float(sy)


def _drag(d: Any, start: tuple[float, float], end: tuple[float, float], steps: int = 8) -> None:
    actions = ActionBuilder(d)
    pointer = actions.pointer_action
    pointer.move_to_location(round(start[0]), round(start[1]))
    pointer.pointer_down()
    for i in range(1, steps + 1):
        t = i / steps
        x, y = start[0] + t * (end[0] - start[0]), start[1] + t * (end[1] - start[1])
        pointer.move_to_location(round(x), round(y))
    pointer.pointer_up()
    actions.perform()


def _widget(d: Any, name: str, element: str) -> Any:
    return d.execute_script(_FIND_VIEW + f"return view.{element};", name)


def _type_into(d: Any, name: str, text: str) -> None:
    el = _widget(d, name, "input_el")
    el.click()
    el.send_keys(Keys.END, *([Keys.BACKSPACE] * 40), text, Keys.ENTER)


def test_page_loads_and_screenshot_is_not_blank(page: Any, tmp_path: Path) -> None:
    from matplotlib.image import imread

    assert "usblkit explore" in page.title
    assert _text(page, "status").endswith(">ok</span>")
    assert _route_length(page) == pytest.approx(
        st.plan_view(st.load_state("paper")).length, abs=1e-3
    )
    shot = tmp_path / "explore.png"
    page.save_screenshot(str(shot))
    img = imread(shot)[..., :3]
    colours = np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    assert img.std() > 0.05
    assert len(colours) > 200


def test_drag_replans_and_shows_the_library_length(page: Any) -> None:
    before = _route_length(page)
    xy0 = _data_to_viewport(page, "plan", 36.0, 40.0)  # AUV 3 of the paper
    xy1 = _data_to_viewport(page, "plan", 40.0, 44.0)
    _drag(page, xy0, xy1)
    t0 = time.perf_counter()
    after = _wait(lambda: (v := _route_length(page)) != before and v, what="a new route length")
    latency_ms = (time.perf_counter() - t0) * 1e3
    src = page.execute_script(
        "const d = Bokeh.documents[0].get_model_by_name('auv_source').data;"
        "return [Array.from(d.x), Array.from(d.y)];"
    )
    moved = np.column_stack(src)
    assert np.hypot(*(moved[2] - [36.0, 40.0])) > 2.0  # the drag moved AUV 3
    expected = st.plan_view(st.move_vehicles(st.load_state("paper"), auv_xy=moved)).length
    assert after == pytest.approx(expected, abs=1e-3)
    print(f"drag -> new route length shown after {latency_ms:.0f} ms")  # noqa: T201


def test_slider_sets_rc_to_the_library_value(page: Any) -> None:
    handle = _widget(page, "source_level_db", "shadow_el.querySelector('.noUi-handle')")
    rect = page.execute_script(
        "const r = arguments[0].getBoundingClientRect();"
        "return [r.x + r.width / 2, r.y + r.height / 2];",
        handle,
    )
    _drag(page, (rect[0], rect[1]), (rect[0] - 120, rect[1]))

    def smaller_rc() -> str | None:
        found = re.search(r"r_c = <b><span id='rc'>([0-9.]+)</span>", _text(page, "link_info"))
        return found.group(1) if found and float(found.group(1)) < 1e5 else None

    rc_text = _wait(smaller_rc, what="a smaller r_c")
    sl = float(
        page.execute_script("return Bokeh.documents[0].get_model_by_name('source_level_db').value")
    )
    assert sl < 500.0
    kw = asdict(st.load_state("paper").link_budget()) | {"source_level": sl}
    assert float(rc_text) == pytest.approx(
        float(acoustics.detection_range(link=acoustics.LinkBudget(**kw))), abs=0.051
    )


def test_invalid_depth_shows_the_cli_message_and_recovers(page: Any) -> None:
    result = CliRunner().invoke(app, ["formation", "--depth-m", "-5"])
    assert result.exit_code == 2
    # the CLI names its flag first (`--depth-m: `); the explorer has no flags: the rest is equal
    cli_line = result.stderr.strip().replace("--depth-m: ", "", 1)
    _type_into(page, "depth", "-5")
    _wait(lambda: cli_line in _text(page, "status"), what="the CLI's error message")
    _type_into(page, "depth", "700")
    _wait(lambda: _text(page, "status").endswith(">ok</span>"), what="recovery")
    assert "ε_p" in _text(page, "formation_info")


def test_start_inside_a_circle_shows_the_message(page: Any) -> None:
    xy0 = _data_to_viewport(page, "plan", 20.0, 0.0)  # the USV start
    xy1 = _data_to_viewport(page, "plan", 25.0, 9.0)  # inside AUV 1's circle (r = 3 m)
    _drag(page, xy0, xy1)
    _wait(lambda: "lies inside circle 0" in _text(page, "status"), what="the planner's message")
    assert "usblkit: error: start (" in _text(page, "status")
    assert "n/a" in _text(page, "route_info")


def test_saved_toml_validates_and_loads_back(page: Any, server: tuple[str, Path]) -> None:
    target = server[1] / "saved.toml"
    _type_into(page, "depth", "650")
    _wait(lambda: "z = 650 m)" in _text(page, "formation_info"), what="the depth edit")
    _type_into(page, "scenario_path", str(target))
    _widget(page, "save", "button_el").click()
    _wait(lambda: "saved" in _text(page, "file_info"), what="the save")
    result = CliRunner().invoke(app, ["scenario", "validate", str(target)])
    assert result.exit_code == 0, result.output
    assert "valid (3 AUVs" in result.stdout
    loaded = st.load_state(target)
    assert loaded.formation.depth == pytest.approx(650.0)  # the state the page holds
    assert math.isfinite(loaded.sonar.source_level)
