"""``usblkit explore`` in a real browser: Debian's Chromium driven by Selenium.

The server runs as a subprocess bound to 127.0.0.1 on a free port and stops by itself
(``--stop-after``); the browser is the system Chromium with the system chromedriver (nothing is
downloaded). Skips with the reason where either is missing. Every check drives the page as a
user does (pointer drags, typing, keys, buttons) and compares what the page then holds with
the library (the planner, the scenario loader, the CLI's own commands and readers).
"""

from __future__ import annotations

import json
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

from _format_checks import check_rfc7946, geojson_errors, kml_schema_errors
from usblkit import acoustics
from usblkit.cli import app

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
pytest.importorskip("bokeh", reason="bokeh (the [explore] extra) is not installed")

from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.actions.action_builder import ActionBuilder  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402

from usblkit.explorer import state as st  # noqa: E402

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = (
    "--headless --no-sandbox --disable-gpu --disable-background-networking "
    "--disable-component-update --disable-sync --no-first-run"
).split()
PAPER_AUVS = [(25.0, 10.0), (25.0, 23.0), (36.0, 40.0)]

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


def start_server(cwd: Path, *args: str) -> tuple[subprocess.Popen[str], str]:
    """``usblkit explore --port 0`` in ``cwd`` (stops by itself after 300 s); (process, URL)."""
    cmd = [sys.executable, "-c", "from usblkit.cli import main; main()", "explore"]
    proc = subprocess.Popen(
        [*cmd, "--port", "0", "--host", "127.0.0.1", "--stop-after", "300", *args],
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
    return proc, url


def stop_server(proc: subprocess.Popen[str]) -> None:
    proc.terminate()
    proc.wait(timeout=30)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    if not (os.access(CHROMIUM, os.X_OK) and os.access(DRIVER, os.X_OK)):
        pytest.skip(
            f"no Chromium/chromedriver at {CHROMIUM} / {DRIVER} "
            "(tools/ensure-chromium installs Debian's chromium and chromium-driver)"
        )
    cwd = tmp_path_factory.mktemp("explore")
    proc, url = start_server(cwd)
    yield url, cwd
    stop_server(proc)


def new_driver(width: int = 1280, height: int = 1500) -> Any:
    """Headless Chromium with a fresh profile (removed by :func:`quit_driver`)."""
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in FLAGS:
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="usblkit-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    opts.add_argument(f"--window-size={width},{height}")
    d = webdriver.Chrome(service=webdriver.ChromeService(DRIVER), options=opts)
    d.usblkit_profile = profile
    return d


def quit_driver(d: Any) -> None:
    d.quit()
    shutil.rmtree(d.usblkit_profile, ignore_errors=True)


@pytest.fixture(scope="module")
def driver() -> Iterator[Any]:
    d = new_driver()
    yield d
    quit_driver(d)


def _wait(cond: Callable[[], Any], timeout: float = 30.0, what: str = "") -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _model(d: Any, name: str, prop: str) -> Any:
    return d.execute_script(
        f"return Bokeh.documents[0].get_model_by_name('{name}')?.{prop} ?? null"
    )


def _text(d: Any, name: str) -> str:
    return str(_model(d, name, "text") or "")


def _route_length(d: Any) -> float | None:
    """The route length the page shows [m] (it writes m or km)."""
    found = re.search(r"id='route-length'>(-?[0-9.]+) (k?m)<", _text(d, "route_info"))
    if not found:
        return None
    return float(found.group(1)) * (1e3 if found.group(2) == "km" else 1.0)


def _source(d: Any, name: str, *columns: str) -> list[list[Any]]:
    return list(
        d.execute_script(
            "const d = Bokeh.documents[0].get_model_by_name(arguments[0]).data;"
            "return arguments[1].map((c) => Array.from(d[c] ?? []));",
            name,
            list(columns),
        )
    )


def _auvs(d: Any) -> np.ndarray:
    x, y = _source(d, "auv_source", "x", "y")
    return np.column_stack([x, y]).astype(float)


def _usv(d: Any) -> np.ndarray:
    x, y = _source(d, "usv_source", "x", "y")
    return np.column_stack([x, y]).astype(float)


def open_page(d: Any, url: str) -> Any:
    d.get(url)
    _wait(lambda: d.execute_script("return window.Bokeh?.documents?.length > 0"), what="BokehJS")
    _wait(lambda: _route_length(d), what="the first route")
    _wait(lambda: d.execute_script(_FIND_VIEW + "return view?.frame != null;", "plan"), what="plot")
    return d


@pytest.fixture
def page(server: tuple[str, Path], driver: Any) -> Any:
    return open_page(driver, server[0])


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


def _drag(
    d: Any,
    start: tuple[float, float],
    end: tuple[float, float],
    steps: int = 8,
    pause: float = 0.0,
) -> None:
    """Press at ``start``, move in ``steps`` (``pause`` seconds between moves), release."""
    actions = ActionBuilder(d)
    pointer = actions.pointer_action
    pointer.move_to_location(round(start[0]), round(start[1]))
    pointer.pointer_down()
    for i in range(1, steps + 1):
        t = i / steps
        x, y = start[0] + t * (end[0] - start[0]), start[1] + t * (end[1] - start[1])
        if pause:
            pointer.pause(pause)
        pointer.move_to_location(round(x), round(y))
    pointer.pointer_up()
    actions.perform()


def _drag_data(d: Any, a: tuple[float, float], b: tuple[float, float], **kw: Any) -> None:
    d.execute_script(_FIND_VIEW + "view.canvas_view.el.scrollIntoView({block: 'center'});", "plan")
    _drag(d, _data_to_viewport(d, "plan", *a), _data_to_viewport(d, "plan", *b), **kw)


def _widget(d: Any, name: str, element: str) -> Any:
    return d.execute_script(_FIND_VIEW + f"return view.{element};", name)


def _type_into(d: Any, name: str, text: str) -> None:
    el = _widget(d, name, "input_el")
    el.click()
    el.send_keys(Keys.END, *([Keys.BACKSPACE] * 40), text, Keys.ENTER)


def _click(d: Any, name: str) -> None:
    _widget(d, name, "button_el").click()


def _edits(d: Any) -> str:
    return _text(d, "history_info")


def _ok(d: Any) -> bool:
    return _text(d, "status").endswith(">ok</span>")


# -- the page as it opens -----------------------------------------------------------------------
def test_the_default_page_opens_with_no_error_and_fits_1280_px(page: Any, tmp_path: Path) -> None:
    from matplotlib.image import imread

    assert "usblkit explore" in page.title
    assert _ok(page)  # no "snr_db must be in [-300, 300] dB" anywhere
    assert _route_length(page) == pytest.approx(
        st.plan_view(st.load_state("paper")).length, abs=1e-4
    )
    assert "must be in" not in _text(page, "link_info")
    assert "SNR 356.1 dB is above the σ model's 300 dB" in _text(page, "link_info")
    assert "(111.8 km)" in _text(page, "link_info")  # r_c in km as well
    assert "AUV 1 · z 800 m" in _source(page, "auv_source", "label")[0]  # depth shown
    width, inner = page.execute_script(
        "return [document.documentElement.scrollWidth, window.innerWidth]"
    )
    assert width <= inner  # no sideways scrolling at 1280 px
    shot = tmp_path / "explore.png"
    page.save_screenshot(str(shot))
    img = imread(shot)[..., :3]
    colours = np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0)
    assert img.std() > 0.05
    assert len(colours) > 200


# -- editing ----------------------------------------------------------------------------------
def test_a_drag_moves_only_the_nearest_vehicle_and_replans(page: Any) -> None:
    before = _route_length(page)
    _drag_data(page, (36.0, 40.0), (40.0, 44.0))  # AUV 3 of the paper
    after = _wait(lambda: (v := _route_length(page)) != before and v, what="a new route length")
    moved = _auvs(page)
    assert np.hypot(*(moved[2] - [36.0, 40.0])) > 4.0
    np.testing.assert_array_equal(moved[:2], PAPER_AUVS[:2])  # the others stay
    np.testing.assert_array_equal(_usv(page), [[20.0, 0.0], [45.0, 20.0]])
    expected = st.plan_view(st.move_vehicles(st.load_state("paper"), auv_xy=moved)).length
    assert after == pytest.approx(expected, abs=1e-4)
    # its circle moved with it (the server's circles of the new state: the same)
    cx, cy = _source(page, "circle_source", "x", "y")
    np.testing.assert_allclose(np.column_stack([cx, cy]), moved)
    # the table follows the drag
    assert float(_model(page, "cell-2-east", "value")) == pytest.approx(moved[2, 0], abs=1e-6)
    assert float(_model(page, "cell-2-north", "value")) == pytest.approx(moved[2, 1], abs=1e-6)


def test_a_slow_drag_is_registered(page: Any) -> None:
    # 25 px in 10 steps of 2.5 px, 250 ms apart: below Bokeh's 5 px / 300 ms pan threshold
    sx, sy = _data_to_viewport(page, "plan", 25.0, 10.0)  # AUV 1
    _drag(page, (sx, sy), (sx + 25.0, sy), steps=10, pause=0.25)
    _wait(lambda: "move AUV 1" in _edits(page), what="the slow drag")
    moved = _auvs(page)
    per_px = 1.0 / (_data_to_viewport(page, "plan", 26.0, 10.0)[0] - sx)
    assert moved[0, 0] - 25.0 == pytest.approx(25.0 * per_px, rel=0.1)
    np.testing.assert_array_equal(moved[1:], PAPER_AUVS[1:])


def test_vehicles_cannot_be_stacked(page: Any) -> None:
    _drag_data(page, (36.0, 40.0), (25.0, 23.0))  # AUV 3 dropped onto AUV 2
    _wait(lambda: "dropped onto AUV 2" in _text(page, "plan_msg"), what="the snap message")
    a = _auvs(page)
    gap_px = np.hypot(*np.subtract(_data_to_viewport(page, "plan", *a[2]),
                                   _data_to_viewport(page, "plan", *a[1])))  # fmt: skip
    assert gap_px >= 12.0  # apart by the pick radius: each can still be grabbed
    # a later drag of AUV 2 moves AUV 2 alone (and never the USV start)
    _drag_data(page, tuple(a[1]), (20.0, 28.0))
    _wait(lambda: "move AUV 2" in _edits(page), what="the second drag")
    b = _auvs(page)
    np.testing.assert_allclose(b[2], a[2])
    np.testing.assert_array_equal(b[0], PAPER_AUVS[0])
    np.testing.assert_array_equal(_usv(page), [[20.0, 0.0], [45.0, 20.0]])
    # typed onto another vehicle: refused in the field, nothing moves
    _type_into(page, "cell-0-north", str(b[1, 1]))
    _type_into(page, "cell-0-east", str(b[1, 0]))
    _wait(lambda: "refused: it would put AUV 1" in _text(page, "vehicles_msg"), what="refusal")


def test_typed_positions_and_drags_are_one_state(page: Any) -> None:
    _type_into(page, "cell-2-east", "30.5")
    _wait(lambda: _auvs(page)[2, 0] == 30.5, what="the typed east")
    _wait(lambda: "set AUV 3 east" in _edits(page), what="the edit")
    sc = st.set_vehicle(st.load_state("paper"), 2, east_m=30.5)
    _wait(lambda: _route_length(page) == pytest.approx(st.plan_view(sc).length, abs=1e-4),
          what="the route of the typed position")  # fmt: skip
    _type_into(page, "cell-start-heading", "75")
    _wait(lambda: "set USV start heading" in _edits(page), what="the heading edit")
    hx, hy = _source(page, "usv_source", "hx", "hy")
    assert math.degrees(math.atan2(hy[0] - 0.0, hx[0] - 20.0)) == pytest.approx(75.0)
    _type_into(page, "cell-1-depth", "650")
    _wait(lambda: "z 650 m" in _source(page, "auv_source", "label")[0][1], what="the depth")
    # and a drag shows up in the fields
    _drag_data(page, (30.5, 40.0), (32.0, 44.0))
    _wait(lambda: "move AUV 3" in _edits(page), what="the drag")
    assert float(_model(page, "cell-2-east", "value")) == pytest.approx(_auvs(page)[2, 0])


def test_bad_typed_values_are_refused_in_the_field(page: Any) -> None:
    _type_into(page, "cell-1-depth", "abc")
    _wait(lambda: "'abc' refused" in _text(page, "vehicles_msg"), what="the refusal")
    assert "AUV 2 depth [m]: 'abc' refused: expected a number in [0, 12000] m" in _text(
        page, "vehicles_msg"
    )
    assert _model(page, "cell-1-depth", "css_classes") == ["refused"]
    assert "z 800 m" in _source(page, "auv_source", "label")[0][1]  # the state is unchanged
    _type_into(page, "cell-goal-heading", "north")
    _wait(lambda: "USV goal heading [°]: 'north' refused" in _text(page, "vehicles_msg"),
          what="the heading refusal")  # fmt: skip
    assert "expected a number in [-360, 360] deg" in _text(page, "vehicles_msg")
    _type_into(page, "depth", "-5")  # the formation panel: the scenario rule's range
    _wait(lambda: "-5 refused: expected a number in [0, 12000] m" in _text(page, "formation_msg"),
          what="the formation refusal")  # fmt: skip
    _type_into(page, "depth", "700")
    _wait(lambda: "z = 700 m" in _text(page, "formation_info"), what="recovery")
    assert _model(page, "depth", "css_classes") == []


def test_undo_and_redo_by_keys_and_buttons(page: Any) -> None:
    for i, east in enumerate(("30", "31", "32")):
        _type_into(page, "cell-2-east", east)
        _wait(lambda e=east: _auvs(page)[2, 0] == float(e), what=f"edit {i}")
    page.find_element("tag name", "body").click()  # keys go to the page, not a field
    chord = ActionChains(page).key_down(Keys.CONTROL).send_keys("z").key_up(Keys.CONTROL)
    chord.perform()
    _wait(lambda: _auvs(page)[2, 0] == 31.0, what="Ctrl-Z")
    _click(page, "undo")
    _wait(lambda: _auvs(page)[2, 0] == 30.0, what="the Undo button")
    ActionChains(page).key_down(Keys.CONTROL).key_down(Keys.SHIFT).send_keys("z").key_up(
        Keys.SHIFT
    ).key_up(Keys.CONTROL).perform()
    _wait(lambda: _auvs(page)[2, 0] == 31.0, what="Ctrl-Shift-Z")
    _click(page, "redo")
    _wait(lambda: _auvs(page)[2, 0] == 32.0, what="the Redo button")
    assert _model(page, "redo", "disabled") is True
    for _ in range(3):
        _click(page, "undo")
    _wait(lambda: _auvs(page)[2, 0] == 36.0, what="back to the start")
    assert _model(page, "undo", "disabled") is True
    _wait(lambda: _route_length(page) == pytest.approx(67.28175, abs=1e-4), what="the route")


# -- honest states ----------------------------------------------------------------------------
def test_a_planning_error_leaves_nothing_stale_and_names_real_controls(page: Any) -> None:
    _type_into(page, "turning_radius", "20")
    _wait(lambda: "lies inside the circle of AUV 1 (r = 20 m" in _text(page, "status"),
          what="the planner's message")  # fmt: skip
    status = _text(page, "status")
    assert "circle 0" not in status
    assert "mode='touch'" not in status
    assert _source(page, "route_source", "x") == [[]]  # no stale route
    (radii,) = _source(page, "circle_source", "r")
    assert radii == [20.0, 20.0, 20.0]  # the drawn circles are the ones the message names
    assert "no route" in _text(page, "route_info")
    # the message names the planner mode control; it exists, and 'touch' resolves the error
    assert st.CONTROL_MODE in status
    assert _model(page, "mode", "labels") == ["avoid", "touch"]
    assert _model(page, "turning_radius", "title") == st.CONTROL_TURNING
    _widget(page, "mode", "shadow_el.querySelectorAll('button')[1]").click()
    _wait(lambda: _ok(page) and _route_length(page), what="a touch-mode route")
    assert _source(page, "route_source", "x") != [[]]


def test_an_auv_beyond_the_link_range_is_flagged(page: Any) -> None:
    _type_into(page, "scenario_path", "paper-realistic-sl")
    _click(page, "load")
    _wait(lambda: "loaded paper-realistic-sl" in _text(page, "file_info"), what="the preset")
    _wait(lambda: _ok(page) and _route_length(page), what="its route")
    assert _source(page, "flag_source", "x") == [[]]
    _type_into(page, "cell-2-east", "6000")
    _wait(lambda: "beyond the link range" in _text(page, "status"), what="the flag")
    assert "AUV 3 (6.033 km) is beyond the link range r_c = 4.579 km" in _text(page, "status")
    assert _source(page, "flag_source", "x") == [[6000.0]]  # the ✕ on the plan and the map
    # the plan view was framed to show it; the map shades where some AUV is out of range
    lo, hi = _model(page, "plan", "x_range.start"), _model(page, "plan", "x_range.end")
    assert lo < 6000.0 < hi
    # r_c is drawn as the arcs of its circle around the USV start near the view (NaN between)
    rc = st.detection_range(st.load_state("paper-realistic-sl"))
    x, y = (np.array(c, dtype=float) for c in _source(page, "rc_source", "x", "y"))
    ok = np.isfinite(x)
    np.testing.assert_allclose(np.hypot(x[ok] - 20.0, y[ok] - 0.0), rc, rtol=1e-9)
    assert np.any(ok & (x > lo) & (x < hi))  # the circle crosses the view: drawn there
    _wait(lambda: "grey: some AUV beyond r_c" in _text(page, "map_info"), what="the map shade")
    assert _source(page, "map_flag_source", "x") == [[6000.0]]  # drawn with the map
    assert _source(page, "map_auv_source", "x")[0] == [25.0, 25.0, 6000.0]


# -- files ------------------------------------------------------------------------------------
def test_save_never_replaces_a_file_usblkit_did_not_write(
    page: Any, server: tuple[str, Path]
) -> None:
    cwd = server[1]
    foreign = cwd / "pyproject.toml"
    foreign.write_text("[project]\nname = 'mine'\n")
    _type_into(page, "scenario_path", "pyproject.toml")
    _click(page, "save")
    _wait(lambda: "file-error" in _text(page, "file_info"), what="the refusal")
    assert "was not written by usblkit" in _text(page, "file_info")
    assert foreign.read_text() == "[project]\nname = 'mine'\n"
    # outside the explorer's folder, or into a new top-level folder: refused, nothing created
    top = Path(tempfile.gettempdir()) / f"usblkit-no-such-{os.getpid()}"
    for name in (str(top / "x.toml"), "../x.toml"):
        _type_into(page, "scenario_path", name)
        _click(page, "save")
        _wait(lambda: "outside the explorer's folder" in _text(page, "file_info"),
              what="the outside refusal")  # fmt: skip
    assert not top.exists()
    assert not (cwd.parent / "x.toml").exists()
    # a new file inside: written; again: a confirmation first; "Keep it" keeps it
    _type_into(page, "scenario_path", "runs/mine.toml")
    _click(page, "save")
    _wait(lambda: "saved scenario" in _text(page, "file_info"), what="the save")
    target = cwd / "runs" / "mine.toml"
    first = target.read_text()
    _type_into(page, "depth", "650")
    _wait(lambda: "z = 650 m" in _text(page, "formation_info"), what="an edit")
    _click(page, "save")
    _wait(lambda: _model(page, "confirm", "visible") is True, what="the dialog")
    assert "mine.toml</b> exists (usblkit wrote it" in _text(page, "confirm_text")
    _click(page, "confirm_keep")
    _wait(lambda: "nothing written" in _text(page, "file_info"), what="keep")
    assert target.read_text() == first
    _click(page, "save")
    _wait(lambda: _model(page, "confirm", "visible") is True, what="the dialog again")
    _click(page, "confirm_replace")
    _wait(lambda: "saved scenario" in _text(page, "file_info"), what="the replace")
    result = CliRunner().invoke(app, ["scenario", "validate", str(target)])
    assert result.exit_code == 0, result.output
    assert st.load_state(target).formation.depth == pytest.approx(650.0)
    # a file usblkit wrote but someone changed since is the user's now: refused
    target.write_text(target.read_text() + "# my note\n")
    _click(page, "save")
    _wait(lambda: "changed since" in _text(page, "file_info"), what="the changed-file refusal")
    assert target.read_text().endswith("# my note\n")


def test_the_route_exports_and_the_scenario_pass_the_clis_readers(
    page: Any, server: tuple[str, Path]
) -> None:
    cwd = server[1]
    _type_into(page, "export_path", "route.plan")
    _click(page, "export")
    _wait(lambda: "needs the local frame's origin" in _text(page, "file_info"), what="no origin")
    _type_into(page, "origin_lat", "43.2")
    _type_into(page, "origin_lon", "5.35")
    _wait(lambda: "set the origin" in _edits(page), what="the origin")
    _drag_data(page, (36.0, 40.0), (38.0, 42.0))
    _wait(lambda: "move AUV 3" in _edits(page), what="a drag")
    _type_into(page, "scenario_path", "exported.toml")
    _click(page, "save")
    _wait(lambda: "saved scenario" in _text(page, "file_info"), what="the save")
    scenario = cwd / "exported.toml"
    assert CliRunner().invoke(app, ["scenario", "validate", str(scenario)]).exit_code == 0
    texts = {}
    for fmt, name in (("qgc-plan", "out.plan"), ("geojson", "out.geojson"), ("kml", "out.kml")):
        page.execute_script(
            "Bokeh.documents[0].get_model_by_name('export_format').value = arguments[0]", fmt
        )
        _type_into(page, "export_path", name)
        _click(page, "export")
        _wait(lambda n=name: f"{n}</span>" in _text(page, "file_info"), what=f"the {fmt} export")
        texts[fmt] = (cwd / name).read_text()
    check_rfc7946(json.loads(texts["geojson"]))
    geojson_errors(texts["geojson"])
    assert kml_schema_errors(texts["kml"]) == ""
    # the page's mission is the CLI's for the scenario the page saved, waypoint for waypoint
    cli_plan = cwd / "cli.plan"
    res = CliRunner().invoke(app, ["plan", "--scenario", str(scenario), "--export", str(cli_plan)])
    assert res.exit_code == 0, res.output
    assert json.loads(texts["qgc-plan"])["mission"] == json.loads(cli_plan.read_text())["mission"]
    assert json.loads(texts["qgc-plan"])["usblkit"]["command"] == "explore"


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
    sl = float(_model(page, "source_level_db", "value"))
    assert sl < 500.0
    kw = asdict(st.load_state("paper").link_budget()) | {"source_level": sl}
    assert float(rc_text) == pytest.approx(
        float(acoustics.detection_range(link=acoustics.LinkBudget(**kw))), abs=0.051
    )
