"""The explorer's editing, messages, history and files without a browser: each against an
independent evaluation (hand geometry, the scenario loader, the CLI's own output)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from _format_checks import check_rfc7946, geojson_errors, kml_schema_errors
from usblkit import planning
from usblkit.cli import app
from usblkit.explorer import state as st
from usblkit.explorer.files import Workspace
from usblkit.explorer.history import History
from usblkit.scenario import ScenarioError, load_scenario

pytest.importorskip("tomli_w", reason="tomli-w (the [explore] extra) is not installed")


@pytest.fixture(scope="module")
def paper() -> st.Scenario:
    return load_scenario("paper")


def test_lengths_are_shown_in_m_or_km() -> None:
    assert st.fmt_length(67.28175) == "67.28 m"
    assert st.fmt_length(999.4) == "999.4 m"
    assert st.fmt_length(111777.3) == "111.8 km"
    assert st.fmt_length(4578.77) == "4.579 km"
    assert st.fmt_length(-1500.0) == "-1.5 km"
    assert st.fmt_length(67.28175, 7) == "67.28175 m"
    assert st.fmt_length(math.nan) == "n/a"


def test_auvs_are_numbered_from_one(paper: st.Scenario) -> None:
    unnamed = paper.to_dict()
    for table in unnamed["auv"]:
        table.pop("name", None)
    sc = st.build(unnamed, source="x")
    assert [st.auv_label(sc, k) for k in range(3)] == ["AUV 1", "AUV 2", "AUV 3"]
    assert st.vehicle_keys(sc) == ["start", "goal", 0, 1, 2]
    assert st.vehicle_label(sc, "goal") == "USV goal"


def test_one_vehicle_moves_and_the_others_stay(paper: st.Scenario) -> None:
    moved = st.move_vehicle(paper, 1, (30.0, 25.0))
    assert (moved.auvs[1].x, moved.auvs[1].y) == (30.0, 25.0)
    assert moved.auvs[0] == paper.auvs[0]
    assert moved.auvs[2] == paper.auvs[2]
    assert moved.usv == paper.usv
    goal = st.set_vehicle(paper, "goal", north_m=22.5, heading_deg=-30.0)
    assert goal.usv.goal is not None
    assert (goal.usv.goal.x, goal.usv.goal.y) == (45.0, 22.5)  # east kept
    assert goal.usv.goal.heading == pytest.approx(math.radians(-30.0))
    deep = st.set_vehicle(paper, 2, depth_m=650.0)
    assert deep.auvs[2].depth == 650.0
    with pytest.raises(ValueError, match="USV start is at the surface"):
        st.set_vehicle(paper, "start", depth_m=5.0)
    with pytest.raises(ValueError, match="AUV 1 has no heading"):
        st.set_vehicle(paper, 0, heading_deg=5.0)
    with pytest.raises(ScenarioError, match=r"#3.depth_m = 13000.0 is invalid"):
        st.set_vehicle(paper, 2, depth_m=13000.0)


def test_latitude_and_longitude_read_back_as_the_same_metres(paper: st.Scenario) -> None:
    sc = st.set_origin(paper, 43.2, 5.35)
    # an AUV placed by degrees goes through the loader (lat_deg/lon_deg -> x_m/y_m)
    placed = st.set_vehicle(sc, 2, latitude_deg=43.25, longitude_deg=5.41)
    assert placed.to_dict()["auv"][2]["lat_deg"] == 43.25  # the file keeps the form given
    xy = np.array([[placed.auvs[2].x, placed.auvs[2].y]])
    assert 4000.0 < xy[0, 0] < 6000.0
    assert 5000.0 < xy[0, 1] < 6000.0
    back = st.vehicle_latlon(placed, xy)
    np.testing.assert_allclose(back, [[43.25, 5.41]], atol=1e-10)
    # and a drag afterwards writes metres (never both forms)
    dragged = st.move_vehicle(placed, 2, (100.0, 200.0))
    table = dragged.to_dict()["auv"][2]
    assert "lat_deg" not in table
    assert (table["x_m"], table["y_m"]) == (100.0, 200.0)
    with pytest.raises(ValueError, match=r"need the scenario's \[origin\]"):
        st.set_vehicle(paper, 0, latitude_deg=43.0)


def test_typed_values_are_refused_with_the_allowed_range() -> None:
    kw = {"label": "AUV 2 depth [m]", "section": "auv", "key": "depth_m"}
    assert st.parse_field(" 650 ", **kw) == 650.0
    with pytest.raises(st.FieldRefused) as exc:
        st.parse_field("abc", **kw)
    assert str(exc.value) == "AUV 2 depth [m]: 'abc' refused: expected a number in [0, 12000] m"
    with pytest.raises(st.FieldRefused, match=r"13000 refused: expected a number in \[0, 12000\]"):
        st.parse_field("13000", **kw)
    with pytest.raises(st.FieldRefused, match="a value is needed"):
        st.parse_field("", **kw)
    heading = {"label": "USV start heading [°]", "section": "pose", "key": "heading_deg"}
    with pytest.raises(st.FieldRefused, match=r"'north' refused: expected a number in \[-360"):
        st.parse_field("north", **heading)
    m = {"label": "AUVs m [-]", "section": "formation", "key": "m"}
    assert st.parse_field("4", **m) == 4
    with pytest.raises(st.FieldRefused, match=r"'3.5' refused: expected an integer in \[1, 64\]"):
        st.parse_field("3.5", **m)
    step = {"label": "step", "section": "formation", "key": "azimuth_step_deg"}
    assert st.parse_field("", optional=True, **step) is None


def test_a_drop_onto_a_vehicle_is_moved_beside_it(paper: st.Scenario) -> None:
    gap = 1.5
    assert st.crowding(paper, 2, (30.0, 30.0), gap) is None
    assert st.snap_apart(paper, 2, (30.0, 30.0), gap) == (30.0, 30.0)
    name, dist = st.crowding(paper, 2, (25.0, 23.3), gap) or ("", 0.0)
    assert name == "AUV 2"
    assert dist == pytest.approx(0.3)
    x, y = st.snap_apart(paper, 2, (25.0, 23.3), gap)
    # the nearest free point: on AUV 2's ring, in the direction of the drop (north), within
    # one 5° step of it; every vehicle at least `gap` away
    assert math.hypot(x - 25.0, y - 23.0) == pytest.approx(1.02 * gap)
    assert math.atan2(y - 23.0, x - 25.0) == pytest.approx(math.pi / 2, abs=math.radians(5))
    others = [st.vehicle_xy(paper, k) for k in st.vehicle_keys(paper) if k != 2]
    assert min(math.hypot(x - a, y - b) for a, b in others) >= gap


def test_auvs_beyond_the_link_range_from_the_start_are_flagged() -> None:
    sc = load_scenario("paper-realistic-sl")
    rc = st.detection_range(sc)
    assert rc == pytest.approx(sc.link_budget().detection_range())
    assert st.range_flags(sc) == ()
    far = st.move_vehicle(sc, 2, (6000.0, 40.0))
    (flag,) = st.range_flags(far)
    a, s = far.auvs[2], far.usv.start
    assert s is not None
    assert flag.auv == 2
    assert flag.slant_range == pytest.approx(math.sqrt((a.x - s.x) ** 2 + a.y**2 + a.depth**2))
    assert flag.slant_range > rc
    line = st.range_message(far, (flag,))
    assert line.startswith("AUV 3 (6.033 km) is beyond the link range r_c = 4.579 km")
    m = st.usv_map(far, n_points=11, half_width=6000.0, centre=(3000.0, 0.0))
    auv = np.array([[b.x, b.y, b.depth] for b in far.auvs])
    for i, j in ((0, 0), (5, 5), (5, 10), (10, 0)):
        slant = np.sqrt((m.x[j] - auv[:, 0]) ** 2 + (m.y[i] - auv[:, 1]) ** 2 + auv[:, 2] ** 2)
        assert m.out_of_range[i, j] == bool(np.any(slant > rc))
    assert m.out_of_range.any()
    assert not m.out_of_range.all()


def test_circles_are_the_planners_for_the_current_inputs(paper: st.Scenario) -> None:
    wide = st.edit(paper, {"usv.turning_radius_m": 20.0})
    c = st.circles_view(wide)
    np.testing.assert_array_equal(c.radii, [20.0, 20.0, 20.0])  # max(r̂_k, r_m, r_s)
    with pytest.raises(planning.PlanningError) as exc:
        st.plan_view(wide)
    assert exc.value.kind == "inside"
    assert exc.value.pose == "start"
    assert exc.value.circle == 0
    line = st.plan_message(wide, exc.value)
    # the message names the circle that is drawn (20 m), AUV 1 (from 1), and the page's control
    assert line == (
        "usblkit: error: the USV start (20 m, 0 m) lies inside the circle of AUV 1 (r = 20 m "
        f"around (25 m, 10 m)): move it out of the circle, or set the {st.CONTROL_MODE} to "
        "'touch'"
    )
    assert "mode='touch'" not in line
    assert "circle 0" not in line


def test_planner_failures_name_the_auv_and_the_pages_controls(paper: st.Scenario) -> None:
    xy = paper.circles()[:, :2].copy()
    xy[0] = xy[1]  # AUV 1 (3 m) onto AUV 2 (4 m): its circle lies inside the other
    stacked = st.move_vehicles(paper, auv_xy=xy)
    with pytest.raises(planning.PlanningError) as exc:
        st.plan_view(stacked)
    assert exc.value.kind == "enclosed"
    assert exc.value.circle == 0
    line = st.plan_message(stacked, exc.value)
    assert "the circle of AUV 1 (r = 3 m around (25 m, 23 m)) lies entirely inside" in line
    assert f"{st.CONTROL_MODE} to 'touch'" in line
    blocked = planning.PlanningError("x", kind="blocked")
    assert st.CONTROL_TURNING in st.plan_message(paper, blocked)
    assert st.plan_message(paper, ValueError("plain")) == "usblkit: error: plain"


def test_route_exports_are_the_cli_exports_of_the_same_scenario(
    paper: st.Scenario, tmp_path: Path
) -> None:
    sc = st.set_origin(paper, 43.2, 5.35)
    plan = st.plan_view(sc)
    scenario_file = tmp_path / "sc.toml"
    scenario_file.write_text(st.scenario_toml(sc))
    for fmt, suffix in (("qgc-plan", ".plan"), ("geojson", ".geojson"), ("kml", ".kml")):
        text = st.route_export_text(sc, plan, fmt)
        out = tmp_path / f"cli{suffix}"
        res = CliRunner().invoke(
            app, ["plan", "--scenario", str(scenario_file), "--export", str(out)]
        )
        assert res.exit_code == 0, res.output
        cli = out.read_text()
        if fmt == "qgc-plan":
            page_items, cli_items = (json.loads(t)["mission"] for t in (text, cli))
            assert page_items == cli_items  # every waypoint, bit for bit
            assert json.loads(text)["usblkit"]["command"] == "explore"
        elif fmt == "geojson":
            check_rfc7946(json.loads(text))
            geojson_errors(text)
            page_f, cli_f = (json.loads(t)["features"] for t in (text, cli))
            assert [f["geometry"] for f in page_f] == [f["geometry"] for f in cli_f]
        else:
            assert kml_schema_errors(text) == ""
    with pytest.raises(ValueError, match="needs the local frame's origin"):
        st.route_export_text(paper, st.plan_view(paper), "kml")


def test_history_undoes_and_redoes_more_than_fifty_edits(paper: st.Scenario) -> None:
    h: History[st.Scenario] = History(paper)
    states = [paper]
    for i in range(60):
        states.append(st.move_vehicle(states[-1], 2, (36.0 + 0.1 * (i + 1), 40.0)))
        assert h.push(states[-1], f"move AUV 3 #{i + 1}")
    assert h.depth == 60
    for i in range(60, 0, -1):
        assert h.undo_label == f"move AUV 3 #{i}"
        step = h.undo()
        assert step is not None
        assert step.state is states[i - 1]
    assert h.undo() is None
    assert h.current is paper
    for i in range(1, 61):
        step = h.redo()
        assert step is not None
        assert step.state is states[i]
    assert h.redo() is None
    h.undo()
    h.push(st.move_vehicle(h.current, 0, (20.0, 12.0)), "move AUV 1")  # drops the redo branch
    assert not h.can_redo
    assert h.undo_label == "move AUV 1"


def test_history_forgets_only_beyond_its_limit_and_ignores_no_ops(paper: st.Scenario) -> None:
    h: History[int] = History(0, limit=50, same=lambda a, b: a == b)
    for i in range(1, 81):
        h.push(i, str(i))
    assert h.depth == 50
    assert h.current == 80
    assert not h.push(80, "again")  # no change, no edit
    while h.undo():
        pass
    assert h.current == 30


class _Sink:
    """Records what the workspace hands to the writer; refuses 'foreign.toml'."""

    def __init__(self) -> None:
        self.written: dict[Path, str] = {}

    def check(self, path: Path) -> bool:
        if path.name == "foreign.toml":
            raise ValueError(f"file {str(path)!r} exists and was not written by usblkit")
        return path in self.written

    def write(self, path: Path, text: str) -> None:
        self.check(path)
        self.written[path] = text
        path.write_text(text)


def test_the_workspace_writes_only_inside_its_folder(tmp_path: Path) -> None:
    root = tmp_path / "work"
    root.mkdir()
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (root / "link").symlink_to(outside)
    ws = Workspace(root, _Sink())
    ok = ws.resolve("sub/deeper/a.toml", suffixes=(".toml",), what="scenario file")
    assert ok == root / "sub/deeper/a.toml"
    for name in ("../x.toml", str(tmp_path / "x.toml"), "link/x.toml", "/etc/x.toml"):
        with pytest.raises(ValueError, match="lies outside the explorer's folder"):
            ws.resolve(name, suffixes=(".toml",), what="scenario file")
    with pytest.raises(ValueError, match=r"must end in \.plan"):
        ws.resolve("route.txt", suffixes=(".plan",), what="route file")
    with pytest.raises(ValueError, match="give a file name"):
        ws.resolve("  ", suffixes=(".toml",), what="scenario file")
    ws.write(ok, "x = 1\n")
    assert ok.read_text() == "x = 1\n"
    assert ws.exists_as_ours(ok)
    # a refused write creates no folder
    refused = ws.resolve("new/foreign.toml", suffixes=(".toml",), what="scenario file")
    with pytest.raises(ValueError, match="not written by usblkit"):
        ws.write(refused, "y = 2\n")
    assert not (root / "new").exists()
    assert sorted(os.listdir(outside)) == []


def test_every_legend_entry_has_a_swatch_before_its_data_exists(paper: st.Scenario) -> None:
    """Bokeh draws a legend entry's swatch from its renderer's first row, so an entry whose
    source is empty (no route yet, no AUV beyond r_c, no Monte Carlo run) shows a bare label
    (seen in a screenshot). Every entry's renderers must hold a row from the start."""
    from bokeh.document import Document
    from bokeh.models import Legend

    from usblkit.explorer.app import Explorer

    doc = Document()
    ex = Explorer(doc, paper, map_points=11)
    try:
        legends = [m for m in doc.select({"type": Legend})]
        assert len(legends) >= 3  # the plan, the map, the Monte Carlo plot
        labels = []
        for legend in legends:
            for item in legend.items:
                label = item.label["value"]
                labels.append(label)
                rows = [len(next(iter(r.data_source.data.values()))) for r in item.renderers]
                assert rows, label
                assert min(rows) >= 1, (label, rows)
        for expected in ("route", "beyond r_c", "bound √tr J⁻¹", "ε̂_p"):
            assert expected in labels, labels
    finally:
        ex.cancel.set()
        ex.mc_pool.shutdown(wait=False)


@pytest.mark.parametrize("order", ["route first", "map first"])
def test_the_route_details_show_whichever_result_runs_first(paper: st.Scenario, order: str) -> None:
    """The worker's two results (the route, then its map) reach the page as Bokeh callbacks;
    those queued before the browser's session exists are kept in a set and may run in either
    order (the page showed a route with no length, for good, when the map's ran first)."""
    import time

    from bokeh.document import Document

    from usblkit.explorer.app import Explorer

    doc = Document()
    queued: list[Any] = []
    doc.add_next_tick_callback = queued.append  # type: ignore[method-assign,assignment]
    ex = Explorer(doc, paper, map_points=11)
    try:
        end = time.monotonic() + 60.0
        while len(queued) < 2 and time.monotonic() < end:
            time.sleep(0.01)
        assert len(queued) == 2, queued
        for callback in queued if order == "route first" else queued[::-1]:
            callback()
        assert "id='route-length'>" in ex.route_info.text, ex.route_info.text
        assert len(ex.route_src.data["x"]) > 1, "no route drawn"
        np.testing.assert_array_equal(ex.map_route_src.data["x"], ex.route_src.data["x"])
    finally:
        ex.close()
        ex.mc_pool.shutdown(wait=False)
