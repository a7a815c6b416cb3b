"""The explorer's Bokeh layout: widgets and plots wired to :mod:`usblkit.explorer.state`.

Thin on purpose: every number comes from :mod:`usblkit.explorer.state` (the package's models);
this module only turns widget events into state edits and the returned views into data sources.
Work runs off the Bokeh event loop in worker threads: re-planning and the map in one
"latest wins" worker (a drag that arrives while a plan runs replaces the queued request, so the
screen always converges on the last position), the Monte Carlo in its own thread with a
progress bar and a cancel event. Results come back through ``doc.add_next_tick_callback``
(Bokeh's thread-safe way to touch a document).
"""

from __future__ import annotations

import base64
import math
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColorBar,
    ColumnDataSource,
    Div,
    FileInput,
    LinearColorMapper,
    PointDrawTool,
    RadioButtonGroup,
    Range1d,
    Slider,
    Spinner,
    TextInput,
    Whisker,
)
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from usblkit.explorer import state as st
from usblkit.scenario import Scenario

HEAVY_PLAN = 6  #: plan in a cancellable process from this many AUVs on
MAP_AFTER_ROUTE_MS = 60  #: the map follows the route by this much [ms] (its budget: 500 ms)
PLANNING_NOTE_MS = 250  #: show "planning…" only for re-plans slower than this [ms]
_OK = "color:#1a5e20"
_ERR = "color:#b00020;font-weight:bold"


def _fmt(value: float | None, unit: str, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}g} {unit}".strip()


class LatestWins:
    """Run ``work(request, cancel)`` in one worker thread, newest request first.

    A request submitted while one runs replaces any queued one and sets the running one's
    ``cancel`` event (work that can stop early, such as a planning process, then does).
    """

    def __init__(self, work: Callable[[Any, threading.Event], None]) -> None:
        self._work = work
        self._lock = threading.Lock()
        self._pending: Any = None
        self._busy = False
        self.cancel = threading.Event()  #: the running request's cancel event
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="usblkit-explore")

    def submit(self, request: Any) -> None:
        with self._lock:
            self._pending = request
            self.cancel.set()
            if self._busy:
                return
            self._busy = True
        self._pool.submit(self._drain)

    def _drain(self) -> None:
        while True:
            with self._lock:
                request, self._pending = self._pending, None
                if request is None:
                    self._busy = False
                    return
                self.cancel = threading.Event()
                cancel = self.cancel
            self._work(request, cancel)


class Explorer:
    """One browser session: the scenario state, the widgets, the plots and their callbacks."""

    def __init__(self, doc: Document, scenario: Scenario, map_points: int = 121) -> None:
        self.doc = doc
        self.sc = scenario
        self.map_points = map_points
        self.cancel = threading.Event()
        self.mc_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="usblkit-mc")
        self.worker = LatestWins(self._compute)
        self._syncing = False
        self._plan_token = 0  #: counts re-plans; the "planning…" note is for the newest only
        self._shown_token = -1  #: the re-plan whose route is on the page
        self._build_plan()
        self._build_map()
        self._build_formation()
        self._build_link()
        self._build_montecarlo()
        self._build_files()
        self.status = Div(name="status", text="", width=1200, height=44)
        self.timing = Div(name="timing", text="", width=1200, height=24)
        doc.title = "usblkit explore"
        doc.add_root(
            column(
                Div(text=f"<h2>usblkit explore: {scenario.name or scenario.source}</h2>"),
                self.status,
                row(
                    column(self.plan_fig, row(self.route_info, self.plan_cancel), self.pose_row),
                    column(self.map_fig, self.map_choice, self.map_info),
                ),
                row(self.formation_box, self.link_box, self.mc_box),
                self.files_box,
                self.timing,
            )
        )
        self.refresh()

    # -- layout -----------------------------------------------------------------------------
    def _build_plan(self) -> None:
        self.auv_src = ColumnDataSource(data={"x": [], "y": [], "name": []}, name="auv_source")
        self.usv_src = ColumnDataSource(
            data={"x": [], "y": [], "label": [], "hx": [], "hy": []}, name="usv_source"
        )
        self.circ_src = ColumnDataSource(data={"x": [], "y": [], "r": []})
        self.route_src = ColumnDataSource(data={"x": [], "y": []}, name="route_source")
        self.rc_src = ColumnDataSource(data={"x": [], "y": [], "r": []})
        f = figure(
            name="plan",
            title="Plan view: drag the AUVs (dots) or the USV start/goal (squares)",
            frame_width=480,
            frame_height=480,
            x_range=Range1d(0, 1),
            y_range=Range1d(0, 1),
            x_axis_label="x (east) [m]",
            y_axis_label="y (north) [m]",
            tools="pan,wheel_zoom,reset,save",
        )
        f.circle("x", "y", radius="r", source=self.circ_src, fill_alpha=0.12, line_width=1.5)
        f.circle(
            "x", "y", radius="r", source=self.rc_src, fill_alpha=0.0,
            line_dash="dashed", line_color="#c0392b", legend_label="r_c (link range)",
        )  # fmt: skip
        f.line(
            "x", "y", source=self.route_src, line_width=2.5, color="#e67e22", legend_label="route"
        )
        auv_r = f.scatter(
            "x", "y", source=self.auv_src, size=12, color="#1f77b4", legend_label="AUV"
        )
        usv_r = f.scatter(
            "x", "y", source=self.usv_src, marker="square", size=12, color="#2c3e50",
            legend_label="USV start / goal (heading)",
        )  # fmt: skip
        f.segment("x", "y", "hx", "hy", source=self.usv_src, line_width=3, color="#2c3e50")
        tool = PointDrawTool(renderers=[auv_r, usv_r], add=False, drag=True)
        f.add_tools(tool)
        f.toolbar.active_tap = tool
        f.toolbar.active_drag = tool
        f.legend.location = "bottom_right"
        f.legend.background_fill_alpha = 0.6
        self.plan_fig = f
        self._frame_plan()
        self.route_info = Div(name="route_info", width=520, height=64)  # fixed: no re-layout
        self.plan_cancel = Button(label="Cancel plan", width=100, name="plan_cancel")
        self.plan_cancel.on_click(lambda: self.worker.cancel.set())
        self.auv_src.on_change("data", self._on_drag)
        self.usv_src.on_change("data", self._on_drag)
        self.start_heading = Spinner(title="start heading [deg, CCW from +x]", step=5, width=200)
        self.goal_heading = Spinner(title="goal heading [deg, CCW from +x]", step=5, width=200)
        self.turning = Spinner(title="USV turning radius r_s [m]", step=0.5, width=200)
        for w, key in (
            (self.start_heading, "start"),
            (self.goal_heading, "goal"),
        ):
            w.on_change("value", partial(self._on_heading, key))
        self.turning.on_change("value", self._edit_cb("usv.turning_radius_m"))
        self.pose_row = row(self.start_heading, self.goal_heading, self.turning)

    def _frame_plan(self) -> None:
        """Fixed, equal-aspect plan ranges around the vehicles (a drag must not move the axes)."""
        sc = self.sc
        pts = [(a.x, a.y, a.min_spacing) for a in sc.auvs]
        pts += [(p.x, p.y, 0.0) for p in (sc.usv.start, sc.usv.goal) if p is not None]
        xyr = np.array(pts, dtype=float).reshape(-1, 3)
        r = np.maximum(xyr[:, 2], sc.usv.turning_radius)
        lo = (xyr[:, :2] - r[:, None]).min(axis=0)
        hi = (xyr[:, :2] + r[:, None]).max(axis=0)
        half = 0.6 * float(np.max(hi - lo)) + 2.0 * sc.usv.turning_radius
        cx, cy = (lo + hi) / 2.0
        x_range, y_range = self.plan_fig.x_range, self.plan_fig.y_range
        x_range.start, x_range.end = x_range.reset_start, x_range.reset_end = cx - half, cx + half
        y_range.start, y_range.end = y_range.reset_start, y_range.reset_end = cy - half, cy + half

    def _build_map(self) -> None:
        self.map_src = ColumnDataSource(data={"image": [], "x": [], "y": [], "dw": [], "dh": []})
        self.map_usv = ColumnDataSource(data={"x": [], "y": []})
        self.map_auv = ColumnDataSource(data={"x": [], "y": []})
        self.mapper = LinearColorMapper(palette=Viridis256)
        f = figure(
            name="map",
            title="Bound over USV positions for the AUVs of the plan view",
            width=620,
            height=560,
            match_aspect=True,
            x_axis_label="USV x [m]",
            y_axis_label="USV y [m]",
            tools="pan,wheel_zoom,reset,save,hover",
        )
        f.image(
            "image", x="x", y="y", dw="dw", dh="dh", source=self.map_src, color_mapper=self.mapper
        )
        f.scatter("x", "y", source=self.map_auv, size=8, color="white", line_color="black")
        f.scatter(
            "x", "y", source=self.map_usv, marker="triangle", size=16, color="#e74c3c",
            line_color="white", legend_label="USV (start)",
        )  # fmt: skip
        f.circle("x", "y", radius="r", source=self.rc_src, fill_alpha=0.0, line_dash="dashed",
                 line_color="#e74c3c")  # fmt: skip
        self.colorbar = ColorBar(color_mapper=self.mapper, title="lg det J_m [lg(1/m⁴)]")
        f.add_layout(self.colorbar, "right")
        f.x_range.renderers = f.y_range.renderers = [f.renderers[0]]
        self.map_fig = f
        self.map_choice = RadioButtonGroup(labels=["lg det J_m", "ε_p [m]"], active=0)
        self.map_choice.on_change("active", lambda _a, _o, _n: self._draw_map())
        self.map_info = Div(name="map_info", width=620, height=44)
        self._map: st.UsvMap | None = None

    def _build_formation(self) -> None:
        f = self.sc.formation
        self.m_in = Spinner(title="AUVs m [-]", low=1, high=64, step=1, value=f.m, width=140)
        self.step_in = Spinner(
            title="azimuth step [deg] (empty: optimal)", low=0, high=360, step=5, width=220,
            value=None if f.azimuth_step is None else math.degrees(f.azimuth_step),
        )  # fmt: skip
        self.depth_in = Spinner(
            title="depth z [m]", step=50, value=f.depth, width=140, name="depth"
        )
        self.dist_in = Spinner(
            title="horizontal distance p [m]", step=50, value=f.horizontal_distance, width=180
        )
        for w in (self.m_in, self.step_in, self.depth_in, self.dist_in):
            w.on_change("value", lambda _a, _o, _n: self._on_formation())
        self.formation_info = Div(name="formation_info", width=420)
        self.formation_box = column(
            Div(text="<b>Formation (§3.3)</b>"),
            row(self.m_in, self.step_in),
            row(self.depth_in, self.dist_in),
            self.formation_info,
        )

    def _build_link(self) -> None:
        s, e = self.sc.sonar, self.sc.environment
        spec = [  # (key, title, start, end, step, value)
            ("sonar.source_level_db", "SL [dB re 1 µPa at 1 m]", 100, 600, 1, s.source_level),
            ("sonar.frequency_khz", "f [kHz]", 1, 50, 0.5, s.frequency / 1e3),
            ("sonar.bandwidth_hz", "B [Hz]", 1, 5000, 1, s.bandwidth),
            ("sonar.spreading", "spreading k [-]", 1, 3, 0.1, s.spreading),
            ("environment.wind_speed_m_s", "wind [m/s]", 0, 30, 0.1, e.wind_speed),
            ("environment.shipping", "shipping [0-1]", 0, 1, 0.05, e.shipping),
        ]
        self.sliders: dict[str, Slider] = {}
        for key, title, lo, hi, step, value in spec:
            name = key.split(".")[1]
            w = Slider(
                title=title, start=lo, end=hi, step=step, value=min(max(value, lo), hi),
                width=330, name=name, css_classes=[f"slider-{name}"],
            )  # fmt: skip
            w.on_change("value_throttled", self._edit_cb(key))
            self.sliders[key] = w
        self.link_info = Div(name="link_info", width=360)
        self.link_box = column(
            Div(text="<b>Link budget (Eqs. 1-9)</b>"), *self.sliders.values(), self.link_info
        )

    def _build_montecarlo(self) -> None:
        self.mc_run = Button(
            label="Run Monte Carlo", button_type="primary", width=160, name="mc_run"
        )
        self.mc_cancel = Button(label="Cancel", button_type="warning", width=100, disabled=True)
        self.mc_samples = Spinner(
            title="samples per point [-]", low=2, step=500, value=self.sc.montecarlo.samples,
            width=160,
        )  # fmt: skip
        self.mc_progress = Div(name="mc_progress", width=420, text="")
        self.mc_src = ColumnDataSource(data={"p": [], "eps": [], "lo": [], "hi": [], "bound": []})
        f = figure(
            name="mc",
            title="Monte Carlo ε̂_p (±1 SE) vs the bound",
            width=440,
            height=300,
            x_axis_label="horizontal distance p [m]",
            y_axis_label="ε_p [m]",
            tools="pan,wheel_zoom,reset,save",
        )
        f.line("p", "bound", source=self.mc_src, color="black", legend_label="bound √tr J⁻¹")
        f.scatter("p", "eps", source=self.mc_src, size=7, color="#d35400", legend_label="ε̂_p")
        f.add_layout(Whisker(source=self.mc_src, base="p", lower="lo", upper="hi"))
        f.legend.location = "top_left"
        self.mc_fig = f
        self.mc_run.on_click(self._on_mc_run)
        self.mc_cancel.on_click(lambda: self.cancel.set())
        self.mc_box = column(
            Div(text="<b>Monte Carlo (§4.2)</b>"),
            row(self.mc_samples, self.mc_run, self.mc_cancel),
            self.mc_progress,
            self.mc_fig,
        )

    def _build_files(self) -> None:
        self.path_in = TextInput(
            title="scenario file (.toml)", value="explore.toml", width=400, name="scenario_path"
        )
        save = Button(label="Save scenario", width=140, name="save")
        load = Button(label="Load scenario", width=140)
        upload = FileInput(accept=".toml", title="or upload a TOML file")
        self.file_info = Div(name="file_info", width=600)
        save.on_click(self._on_save)
        load.on_click(self._on_load)
        upload.on_change("value", self._on_upload)
        self.files_box = row(self.path_in, save, load, upload, self.file_info)

    # -- events -----------------------------------------------------------------------------
    def _error(self, exc: BaseException) -> None:
        self.status.text = f"<span style='{_ERR}'>{st.error_line(exc)}</span>"

    def _apply(self, edit: Callable[[Scenario], Scenario], *, moved_only: bool = False) -> None:
        """Apply an edit; on a bad value show the CLI's message and keep the last state."""
        try:
            self.sc = edit(self.sc)
        except ValueError as exc:
            self._error(exc)
            return
        self.refresh(moved_only=moved_only)

    def _edit_cb(self, key: str) -> Callable[[str, Any, Any], None]:
        def cb(_attr: str, _old: Any, new: Any) -> None:
            if not self._syncing and new is not None:
                self._apply(lambda sc: st.edit(sc, {key: new}))

        return cb

    def _on_heading(self, name: str, _attr: str, _old: Any, new: Any) -> None:
        if not self._syncing and new is not None:
            self._apply(lambda sc: st.set_pose_heading(sc, name, float(new)))

    def _on_formation(self) -> None:
        if self._syncing:
            return
        step = self.step_in.value
        self._apply(
            lambda sc: st.set_formation(
                sc,
                m=int(self.m_in.value if self.m_in.value is not None else 0),
                azimuth_step_deg=None if step in (None, 0) else float(step),
                depth_m=float(self.depth_in.value if self.depth_in.value is not None else -1),
                horizontal_distance_m=float(
                    self.dist_in.value if self.dist_in.value is not None else -1
                ),
            )
        )

    def _on_drag(self, _attr: str, _old: Any, _new: Any) -> None:
        if self._syncing:
            return
        auv = np.column_stack([self.auv_src.data["x"], self.auv_src.data["y"]])
        u = self.usv_src.data
        self._apply(
            lambda sc: st.move_vehicles(
                sc,
                auv_xy=auv,
                start_xy=(float(u["x"][0]), float(u["y"][0])),
                goal_xy=(float(u["x"][1]), float(u["y"][1])),
            ),
            moved_only=True,
        )

    # -- recompute and redraw ----------------------------------------------------------------
    def refresh(self, *, moved_only: bool = False) -> None:
        """Re-plan and re-map in the worker thread, then redraw the cheap panels.

        ``moved_only`` (a drag): the formation and link panels do not depend on positions and
        the browser already shows the dragged points, so only the USV heading ticks follow. The
        "planning…" note appears only when a plan takes longer than :data:`PLANNING_NOTE_MS`:
        each text change re-lays out the page in the browser, which a fast re-plan should not
        pay for twice.
        """
        self.worker.submit(self.sc)
        self._plan_token += 1
        token = self._plan_token
        self.doc.add_timeout_callback(lambda: self._planning_note(token), PLANNING_NOTE_MS)
        self.status.text = f"<span style='{_OK}'>ok</span>"
        if moved_only:
            self._sync_usv()
            return
        self._sync_widgets()
        self._draw_formation()
        self._draw_link()

    def _planning_note(self, token: int) -> None:
        if token == self._plan_token and self._shown_token != token:
            self.route_info.text = "<i>planning…</i>"

    def _compute(self, sc: Scenario, cancel: threading.Event) -> None:
        """Plan, show the route at once (the drag budget), then the map (its own budget)."""
        try:
            # m >= 6: a process that Cancel (or the next edit) terminates; else this thread
            heavy = len(sc.auvs) >= HEAVY_PLAN
            plan: st.PlanView | Exception = (
                st.plan_in_process(sc, cancel) if heavy else st.plan_view(sc)
            )
        except st.Cancelled:
            if self.worker.cancel is cancel:  # the Cancel button, not a newer edit
                self.doc.add_next_tick_callback(self._plan_cancelled)
            return
        except (ValueError, RuntimeError) as exc:
            plan = exc
        self.doc.add_next_tick_callback(partial(self._show_plan, sc, plan))
        if cancel.is_set():  # a newer edit is waiting: its map supersedes this one
            return
        try:
            umap: st.UsvMap | Exception = st.usv_map(sc, n_points=self.map_points)
        except ValueError as exc:
            umap = exc
        # one frame after the route: the browser draws the route before it re-colours the map
        later = partial(self.doc.add_timeout_callback, partial(self._show_map, sc, plan, umap))
        self.doc.add_next_tick_callback(partial(later, MAP_AFTER_ROUTE_MS))

    def _show_plan(self, sc: Scenario, plan: st.PlanView | Exception) -> None:
        if sc is not self.sc:
            return  # superseded by a newer edit; its own result follows
        self._shown_token = self._plan_token
        if isinstance(plan, Exception):
            self._error(plan)
            self.route_src.data = {"x": [], "y": []}
            self.route_info.text = "route length: n/a (see the error above)"
        else:
            self._draw_plan(plan)

    def _show_map(
        self, sc: Scenario, plan: st.PlanView | Exception, umap: st.UsvMap | Exception
    ) -> None:
        if sc is not self.sc:
            return
        if isinstance(umap, Exception):
            self._error(umap)
        else:
            self._map = umap
            self._draw_map()
        t_plan = "" if isinstance(plan, Exception) else f"plan {plan.elapsed_ms:.0f} ms"
        t_map = "" if isinstance(umap, Exception) else f"map {umap.elapsed_ms:.0f} ms"
        self.timing.text = f"model time: {t_plan}  {t_map}"

    def _plan_cancelled(self) -> None:
        self.route_info.text = "planning cancelled: edit to re-plan"

    def _sync_usv(self) -> None:
        """The USV start/goal points and their heading ticks (1.5 r_s long) from the state."""
        sc = self.sc
        poses = [p for p in (sc.usv.start, sc.usv.goal) if p is not None]
        self._syncing, syncing = True, self._syncing
        try:
            self.usv_src.data = {
                "x": [p.x for p in poses],
                "y": [p.y for p in poses],
                "label": ["start", "goal"][: len(poses)],
                "hx": [p.x + 1.5 * sc.usv.turning_radius * math.cos(p.heading) for p in poses],
                "hy": [p.y + 1.5 * sc.usv.turning_radius * math.sin(p.heading) for p in poses],
            }
        finally:
            self._syncing = syncing

    def _sync_widgets(self) -> None:
        """Put the state's values into the widgets (without re-triggering the edits)."""
        sc = self.sc
        self._syncing = True
        try:
            self.auv_src.data = {
                "x": [a.x for a in sc.auvs],
                "y": [a.y for a in sc.auvs],
                "name": [a.name or f"AUV {i + 1}" for i, a in enumerate(sc.auvs)],
            }
            self._sync_usv()
            if sc.usv.start is not None:
                self.start_heading.value = round(math.degrees(sc.usv.start.heading), 6)
            if sc.usv.goal is not None:
                self.goal_heading.value = round(math.degrees(sc.usv.goal.heading), 6)
            self.turning.value = sc.usv.turning_radius
            for key, w in self.sliders.items():
                section, name = key.split(".")
                w.value = min(max(float(sc.data[section][name]), w.start), w.end)
            f = sc.formation
            self.m_in.value, self.depth_in.value = f.m, f.depth
            self.dist_in.value = f.horizontal_distance
            self.step_in.value = None if f.azimuth_step is None else math.degrees(f.azimuth_step)
            self.mc_samples.value = sc.montecarlo.samples
        finally:
            self._syncing = False

    def _draw_plan(self, plan: st.PlanView) -> None:
        self.route_src.data = {"x": plan.route_x, "y": plan.route_y}
        self.circ_src.data = {"x": plan.centres[:, 0], "y": plan.centres[:, 1], "r": plan.radii}
        self.rc_src.data = {"x": [plan.start[0]], "y": [plan.start[1]], "r": [plan.detection_range]}
        names = [a.name or f"AUV {i + 1}" for i, a in enumerate(self.sc.auvs)]
        radii = ", ".join(f"{names[k]}: {plan.radii[k]:.3g} m" for k in range(len(names)))
        self.route_info.text = (
            f"route length: <b id='route-length'>{plan.length:.3f} m</b> · order "
            f"{' → '.join(names[k] for k in plan.order)} · r_k {radii} · r_m = "
            f"{plan.r_m:.3g} m ({self.sc.planner.r_m_policy}) · r_c = {plan.detection_range:.1f} m"
        )

    def _draw_map(self) -> None:
        m = self._map
        if m is None:
            return
        eps = self.map_choice.active == 1
        img = np.log10(m.point_error) if eps else m.lg_det
        self.colorbar.title = "lg ε_p [lg m]" if eps else "lg det J_m [lg(1/m⁴)]"
        dx, dy = m.x[1] - m.x[0], m.y[1] - m.y[0]
        self.map_src.data = {
            "image": [img],
            "x": [m.x[0] - dx / 2],
            "y": [m.y[0] - dy / 2],
            "dw": [m.x[-1] - m.x[0] + dx],
            "dh": [m.y[-1] - m.y[0] + dy],
        }
        finite = img[np.isfinite(img)]
        if finite.size:
            self.mapper.low, self.mapper.high = float(finite.min()), float(finite.max())
        self.map_usv.data = {"x": [m.usv_xy[0]], "y": [m.usv_xy[1]]}
        self.map_auv.data = {"x": [a.x for a in self.sc.auvs], "y": [a.y for a in self.sc.auvs]}
        self.map_info.text = (
            f"at the USV ({m.usv_xy[0]:.1f} m, {m.usv_xy[1]:.1f} m): lg det J_m = "
            f"{m.usv_lg_det:.4f} lg(1/m⁴), ε_p = {_fmt(m.usv_point_error, 'm')} "
            f"({m.x.size}×{m.y.size} grid, σ model {self.sc.usbl.sigma_model!r})"
        )

    def _draw_formation(self) -> None:
        try:
            v = st.formation_view(self.sc)
        except ValueError as exc:
            self.formation_info.text = f"<span style='{_ERR}'>{st.error_line(exc)}</span>"
            return
        c, o = v.current, v.optimum
        bearings = ", ".join(f"{d:.1f}°" for d in np.degrees(c.azimuths))
        self.formation_info.text = (
            f"ring at (p = {c.horizontal_distance:g} m, z = {c.depth:g} m)<br>"
            f"bearings: {bearings}<br>spread F = {c.spread:.4f} [-] (max m²/4 = "
            f"{c.spread_max:g})<br>det J_m = {c.determinant:.4g} 1/m⁴ · lg det J_m = "
            f"{c.lg_det:.4f}<br>ε_p = <b>{_fmt(c.point_error_bound, 'm')}</b><br>optimum "
            f"(bearings k·180°/m): F = {o.spread:.4f}, ε_p = {_fmt(o.point_error_bound, 'm')}"
        )

    def _draw_link(self) -> None:
        v = st.link_view(self.sc)
        s = v.summary
        sigma = (
            f"{v.phase_noise:.4g} rad"
            if v.phase_noise is not None
            else f"n/a ({v.phase_noise_message})"
        )
        self.link_info.text = (
            f"r_c = <b><span id='rc'>{s['detection_range_m']:.1f}</span> m</b><br>NL = "
            f"{s['noise_level_db']:.2f} dB re 1 µPa²/Hz (in band: "
            f"{s['noise_level_in_band_db']:.2f} dB)<br>α = {s['absorption_db_per_km']:.4f} dB/km"
            f"<br>SNR at S = {v.slant_range:.1f} m: {v.snr_db:.1f} dB<br>σ_φ from SNR "
            f"(N = {self.sc.usbl.snr_samples}): {sigma}"
        )

    # -- Monte Carlo --------------------------------------------------------------------------
    def _on_mc_run(self) -> None:
        samples = self.mc_samples.value
        try:
            sc = st.edit(self.sc, {"montecarlo.samples": int(samples or 0)})
        except ValueError as exc:
            self._error(exc)
            return
        self.sc = sc
        self.cancel.clear()
        self.mc_run.disabled, self.mc_cancel.disabled = True, False
        self.mc_progress.text = "starting…"
        self.mc_pool.submit(self._mc_work, sc)

    def _mc_work(self, sc: Scenario) -> None:
        def progress(done: int, total: int) -> None:
            self.doc.add_next_tick_callback(partial(self._mc_progress, done, total))

        try:
            result: st.MonteCarloView | BaseException = st.monte_carlo(
                sc, progress=progress, cancel=self.cancel
            )
        except (ValueError, st.Cancelled) as exc:
            result = exc
        self.doc.add_next_tick_callback(partial(self._mc_done, result))

    def _mc_progress(self, done: int, total: int) -> None:
        pct = 100.0 * done / max(total, 1)
        self.mc_progress.text = (
            f"<div style='width:400px;border:1px solid #888'><div style='width:{pct:.0f}%;"
            f"background:#3498db;color:white'>&nbsp;{pct:.0f}%</div></div>{done} / {total} samples"
        )

    def _mc_done(self, result: st.MonteCarloView | BaseException) -> None:
        self.mc_run.disabled, self.mc_cancel.disabled = False, True
        if isinstance(result, st.Cancelled):
            self.mc_progress.text = "cancelled"
            return
        if isinstance(result, BaseException):
            self._error(result)
            self.mc_progress.text = "failed (see the error above)"
            return
        r = result
        self.mc_src.data = {
            "p": r.horizontal_distance,
            "eps": r.point_error,
            "lo": r.point_error - r.point_error_std_error,
            "hi": r.point_error + r.point_error_std_error,
            "bound": r.bound,
        }
        self.mc_fig.title.text = (
            f"m = {r.m}, z = {r.depth:g} m, {r.estimator}, {r.samples} samples/point"
        )
        self.mc_progress.text = (
            f"done in {r.elapsed_ms / 1e3:.2f} s; {r.n_failed} failed samples dropped"
        )

    # -- files ----------------------------------------------------------------------------------
    def _on_save(self) -> None:
        try:
            path = st.save_state(self.sc, self.path_in.value)
        except (ValueError, OSError) as exc:
            self._error(exc)
            return
        self.file_info.text = f"saved <span id='saved-path'>{path}</span>"

    def _on_load(self) -> None:
        try:
            self.sc = st.load_state(self.path_in.value)
        except (ValueError, OSError) as exc:
            self._error(exc)
            return
        self.file_info.text = f"loaded {self.path_in.value}"
        self._frame_plan()
        self.refresh()

    def _on_upload(self, _attr: str, _old: Any, new: str) -> None:
        try:
            self.sc = st.load_state(text=base64.b64decode(new).decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            self._error(exc)
            return
        self.file_info.text = "loaded the uploaded file"
        self._frame_plan()
        self.refresh()
