"""The explorer's Bokeh layout: widgets and plots wired to :mod:`usblkit.explorer.state`.

Thin on purpose: every number comes from :mod:`usblkit.explorer.state` (the package's models);
this module turns widget events into state edits and the returned views into data sources.

* **One state, with history.** The page shows one :class:`~usblkit.scenario.Scenario`; every
  accepted edit (a drag, a typed value, a slider, a load) is pushed on a
  :class:`~usblkit.explorer.history.History`, so Undo / Redo (buttons, Ctrl-Z / Ctrl-Shift-Z)
  walk back and forth over the last :data:`~usblkit.explorer.history.DEFAULT_LIMIT` edits.
* **Honest drawing.** What is drawn is always the current state: the vehicles, their circles
  (computed from the inputs, not from the last route), the route once planned. A planning
  failure removes the route and says why in the status line (the AUV numbered from 1, the
  page's controls named); a value the page refuses stays out of the state, its field is
  marked and the panel's message line gives the allowed range. AUVs beyond the link range
  are marked ✕ on the plan and the map and named in the status line.
* **Off the UI thread.** Re-planning and the map run in one "latest wins" worker (a drag that
  arrives while a plan runs replaces the queued request, so the screen converges on the last
  position), the Monte Carlo in its own thread with a progress bar and a cancel event. Results
  come back through ``doc.add_next_tick_callback`` (Bokeh's thread-safe way to touch a
  document); a result whose state was superseded is dropped.
* **Files through the CLI's rule.** Save and the route exports go through a
  :class:`~usblkit.explorer.files.Workspace` (the explorer's folder and the CLI's writer): a
  file usblkit wrote is replaced only after a confirmation dialog, anything else is refused.
"""

from __future__ import annotations

import base64
import math
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.events import RangesUpdate
from bokeh.layouts import column, row
from bokeh.models import (
    Button,
    ColorBar,
    ColumnDataSource,
    CustomJSTickFormatter,
    Div,
    FileInput,
    Label,
    LabelSet,
    LinearColorMapper,
    RadioButtonGroup,
    Range1d,
    Select,
    Slider,
    TextInput,
    Whisker,
)
from bokeh.palettes import Viridis256
from bokeh.plotting import figure

from usblkit.explorer import state as st
from usblkit.explorer.files import Workspace
from usblkit.explorer.history import History, Step
from usblkit.explorer.widgets import PICK_PX, NumberField, install_page_scripts, legend_swatch
from usblkit.scenario import Scenario
from usblkit.vocab import EXPORT_FORMATS

HEAVY_PLAN = 6  #: plan in a cancellable process from this many AUVs on
MAP_AFTER_ROUTE_MS = 60  #: the map is computed this long after the route [ms] (budget 500 ms)
PLANNING_NOTE_MS = 250  #: show "planning…" only for re-plans slower than this [ms]
_OK = "color:#1a5e20"
_WARN = "color:#8a4b00;font-weight:bold"
_ERR = "color:#b00020;font-weight:bold"
_TICKS_JS = """
const big = Math.max(...ticks.map((t) => Math.abs(t))) >= 5000;
const v = big ? tick / 1000 : tick;
return `${Number(v.toPrecision(6))} ${big ? 'km' : 'm'}`;
"""


def _ticks_m_km() -> CustomJSTickFormatter:
    """Axis ticks in m, or in km once the axis spans kilometres (a model per document)."""
    return CustomJSTickFormatter(code=_TICKS_JS)


def _local_frame_figure(name: str, title: str, side: int, axes: str, tools: str) -> Any:
    """A square view of the local frame (east, north) [m]: ``side`` px, m/km ticks, ranges set
    by the caller's fit (equal aspect)."""
    f = figure(
        name=name, title=title, frame_width=side, frame_height=side, x_range=Range1d(0, 1),
        y_range=Range1d(0, 1), x_axis_label=f"{axes}east", y_axis_label=f"{axes}north",
        tools=tools,
    )  # fmt: skip
    f.xaxis.formatter = f.yaxis.formatter = _ticks_m_km()
    return f


#: Vehicle table columns: (header, scenario table and key of the rule, set_vehicle keyword).
_CELLS = {
    "east": ("east [m]", "pose", "x_m", "east_m"),
    "north": ("north [m]", "pose", "y_m", "north_m"),
    "lat": ("latitude [°]", "pose", "lat_deg", "latitude_deg"),
    "lon": ("longitude [°]", "pose", "lon_deg", "longitude_deg"),
    "depth": ("depth [m]", "auv", "depth_m", "depth_m"),
    "heading": ("heading [°]", "pose", "heading_deg", "heading_deg"),
}


def _span(style: str, text: str, ident: str = "") -> str:
    tag = f" id='{ident}'" if ident else ""
    return f"<span style='{style}'{tag}>{text}</span>"


def _fmt(value: float | None, unit: str, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}g} {unit}".strip()


def _same(a: Scenario, b: Scenario) -> bool:
    return a.to_dict() == b.to_dict()


def _same_column(old: Any, new: Any) -> bool:
    a, b = np.asarray(old), np.asarray(new)
    if a.shape != b.shape:
        return False
    floats = a.dtype.kind in "fc" and b.dtype.kind in "fc"
    return bool(np.array_equal(a, b, equal_nan=floats))


def _set_data(src: ColumnDataSource, data: dict[str, Any]) -> None:
    """``src.data = data`` unless the source holds exactly that already (Bokeh sends every
    assignment, and each one costs the browser a repaint of the plots that draw it)."""
    old = src.data
    if old.keys() != data.keys() or not all(_same_column(old[k], v) for k, v in data.items()):
        src.data = data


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

    def pending(self) -> bool:
        """A newer request waits (the running one is superseded)."""
        with self._lock:
            return self._pending is not None

    def close(self) -> None:
        """Cancel the running request, drop the queued one, let the thread end."""
        with self._lock:
            self._pending = None
            self.cancel.set()
        self._pool.shutdown(wait=False, cancel_futures=True)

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
    """One browser session: the scenario state, its history, the widgets and their callbacks.

    ``workspace`` is where Save and the exports write (None: the page cannot write files).
    """

    def __init__(
        self,
        doc: Document,
        scenario: Scenario,
        *,
        workspace: Workspace | None = None,
        map_points: int = 121,
    ) -> None:
        self.doc = doc
        self.sc = scenario
        self.history: History[Scenario] = History(scenario, same=_same)
        self.workspace = workspace
        self.map_points = map_points
        self.cancel = threading.Event()
        self.mc_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="usblkit-mc")
        self.worker = LatestWins(self._compute)
        self._syncing = False
        self._plan_token = 0  #: counts re-plans; the "planning…" note is for the newest only
        self._shown_token = -1  #: the re-plan whose route is on the page
        self._plan: tuple[Scenario, st.PlanView] | None = None  #: the route on the page
        self._shown_plan: st.PlanView | Exception | None = None  #: the last plan result shown
        self._errors: dict[str, str] = {}  #: "plan" / "map": the message of a failed view
        self._pending_write: tuple[Path, str, str] | None = None  #: awaiting "Replace"
        self._map_extent: tuple[float, float, float] | None = None
        self._origin_typed: dict[str, float | None] = {}
        self._flags: tuple[st.RangeFlag, ...] = ()
        self._build_plan()
        self._build_map()
        self._build_vehicles()
        self._build_formation()
        self._build_link()
        self._build_montecarlo()
        self._build_files()
        self.undo_btn = Button(label="↶ Undo", width=90, name="undo", disabled=True)
        self.redo_btn = Button(label="↷ Redo", width=90, name="redo", disabled=True)
        self.undo_btn.on_click(self._on_undo)
        self.redo_btn.on_click(self._on_redo)
        self.history_info = Div(name="history_info", width=360, height=30)
        self.status = Div(name="status", text="", width=1220, height=44)
        title = Div(text=f"<h2 style='margin:4px 0'>usblkit explore: "
                         f"{scenario.name or scenario.source}</h2>", width=560)  # fmt: skip
        doc.title = "usblkit explore"
        self._rebuild_table()  # before the root is added: one pass over the models, not two
        # the drop and key sources reach the browser as references of the plan figure
        self.plan_fig.tags = [self.move_src, self.command_src]
        doc.add_root(
            column(
                row(title, self.undo_btn, self.redo_btn, self.history_info),
                self.status,
                row(
                    column(self.plan_fig, self.route_info, self.plan_controls),
                    column(self.map_fig, self.map_controls, self.map_info),
                ),
                row(self.vehicles_box, self.formation_box, self.link_box),
                row(self.mc_box, self.files_box),
            )
        )
        install_page_scripts(
            doc, plan=self.plan_fig, auv=self.auv_src, usv=self.usv_src, circles=self.circ_src,
            move=self.move_src, command=self.command_src,
        )  # fmt: skip
        doc.on_session_destroyed(lambda _ctx: self.close())
        self._frame_plan()
        self.refresh()

    def close(self) -> None:
        """Stop the session's work (the page was closed or the server stops)."""
        self.cancel.set()
        self.worker.close()
        self.mc_pool.shutdown(wait=False, cancel_futures=True)

    # -- layout -----------------------------------------------------------------------------
    def _build_plan(self) -> None:
        self.auv_src = ColumnDataSource(
            data={"x": [], "y": [], "key": [], "label": [], "lx": [], "ly": []},
            name="auv_source",
        )
        self.usv_src = ColumnDataSource(
            data={"x": [], "y": [], "key": [], "label": [], "hx": [], "hy": []},
            name="usv_source",
        )
        self.flag_src = ColumnDataSource(data={"x": [], "y": []}, name="flag_source")
        self.circ_src = ColumnDataSource(data={"x": [], "y": [], "r": []}, name="circle_source")
        self.route_src = ColumnDataSource(data={"x": [], "y": []}, name="route_source")
        #: the route on the map: follows with the map (the route's frame repaints the plan only)
        self.map_route_src = ColumnDataSource(data={"x": [], "y": []}, name="map_route_source")
        # r_c as the arcs inside (a margin around) each view, not a circle glyph: see _draw_rc
        self.rc_src = ColumnDataSource(data={"x": [], "y": []}, name="rc_source")
        self.rc_map_src = ColumnDataSource(data={"x": [], "y": []}, name="rc_map_source")
        self.move_src = ColumnDataSource(data={}, name="move_source")
        self.command_src = ColumnDataSource(data={}, name="command_source")
        self.move_src.on_change("data", self._on_move)
        self.command_src.on_change("data", self._on_command)
        f = _local_frame_figure(
            "plan",
            "Plan view: drag a vehicle (AUV dot, USV start/goal square); drag elsewhere pans",
            470, "", "pan,wheel_zoom,reset,save",
        )  # fmt: skip
        f.circle("x", "y", radius="r", source=self.circ_src, fill_alpha=0.12, line_width=1.5)
        legend_swatch(f, "circle", "AUV circle r_k", radius=1.0, fill_alpha=0.12, line_width=1.5)
        f.line(
            "x", "y", source=self.rc_src, line_dash="dashed", line_color="#c0392b",
            legend_label="link range r_c",
        )  # fmt: skip
        self.route_line = f.line("x", "y", source=self.route_src, line_width=2.5, color="#e67e22")
        legend_swatch(f, "line", "route", line_width=2.5, color="#e67e22")
        f.scatter("x", "y", source=self.auv_src, size=12, color="#1f77b4", legend_label="AUV")
        f.add_layout(
            LabelSet(
                x="lx",
                y="ly",
                text="label",
                source=self.auv_src,
                text_font_size="11px",
                x_offset=8,
                y_offset=6,
                text_color="#1f4e79",
            )  # fmt: skip
        )
        flag = {"marker": "x", "size": 24, "line_width": 3, "color": "#b00020"}
        f.scatter("x", "y", source=self.flag_src, **flag)
        legend_swatch(f, "scatter", "beyond r_c", **flag)
        usv = {"marker": "square", "size": 12, "color": "#2c3e50"}
        f.scatter("x", "y", source=self.usv_src, **usv)
        legend_swatch(f, "scatter", "USV start / goal", **usv)
        f.segment("x", "y", "hx", "hy", source=self.usv_src, line_width=3, color="#2c3e50")
        f.add_layout(
            LabelSet(
                x="x",
                y="y",
                text="label",
                source=self.usv_src,
                text_font_size="11px",
                x_offset=8,
                y_offset=-16,
                text_color="#2c3e50",
            )  # fmt: skip
        )
        f.legend.location = "bottom_right"
        f.legend.background_fill_alpha = 0.6
        f.legend.label_text_font_size = "11px"
        self.route_label = Label(
            x=8, y=8, x_units="screen", y_units="screen", text="", text_font_size="13px",
            text_font_style="bold", text_color="#b35900", background_fill_color="white",
            background_fill_alpha=0.75, name="route_label",
        )  # fmt: skip
        f.add_layout(self.route_label)
        f.on_event(RangesUpdate, self._on_view)
        self.plan_fig = f
        self.route_info = Div(name="route_info", width=580, height=62)  # fixed: no re-layout
        self.fit_plan = Button(label="Fit plan", width=80, name="fit_plan")
        self.fit_plan.on_click(lambda: self._frame_plan(route=True))
        self.plan_cancel = Button(label="Cancel plan", width=100, name="plan_cancel")
        self.plan_cancel.on_click(lambda: self.worker.cancel.set())
        self.mode_in = RadioButtonGroup(labels=["avoid", "touch"], active=0, name="mode")
        self.mode_in.on_change("active", self._on_mode)
        self.turning = NumberField(
            st.CONTROL_TURNING, name="turning_radius", width=150,
            on_commit=self._field_cb("usv", "turning_radius_m", st.CONTROL_TURNING,
                                     self._plan_msg_target),
        )  # fmt: skip
        self.plan_msg = Div(name="plan_msg", width=580, height=20)
        self.plan_controls = column(
            row(
                self.fit_plan,
                column(Div(text=f"{st.CONTROL_MODE}:", height=16), self.mode_in),
                self.turning.input,
                self.plan_cancel,
            ),
            self.plan_msg,
        )

    def _plan_msg_target(self) -> Div:
        return self.plan_msg

    def _build_map(self) -> None:
        self.map_src = ColumnDataSource(data={"image": [], "x": [], "y": [], "dw": [], "dh": []})
        self.map_mask = ColumnDataSource(
            data={"image": [], "x": [], "y": [], "dw": [], "dh": []}, name="map_mask"
        )
        self.map_usv = ColumnDataSource(data={"x": [], "y": []})
        # the map's AUVs and flags are those of the state it was computed for (drawn with it)
        self.map_auv_src = ColumnDataSource(data={"x": [], "y": []}, name="map_auv_source")
        self.map_flag_src = ColumnDataSource(data={"x": [], "y": []}, name="map_flag_source")
        self.mapper = LinearColorMapper(palette=Viridis256)
        f = _local_frame_figure(
            "map", "Bound over USV positions, for the AUVs of the plan view", 440, "USV ",
            "pan,wheel_zoom,reset,save,hover",
        )  # fmt: skip
        f.image(
            "image", x="x", y="y", dw="dw", dh="dh", source=self.map_src, color_mapper=self.mapper
        )
        f.image_rgba("image", x="x", y="y", dw="dw", dh="dh", source=self.map_mask)
        f.line("x", "y", source=self.map_route_src, line_width=1.5, color="#e67e22")
        f.scatter("x", "y", source=self.map_auv_src, size=8, color="white", line_color="black")
        f.scatter("x", "y", source=self.map_flag_src, marker="x", size=20, line_width=3,
                  color="#ff5252")  # fmt: skip
        usv = {"marker": "triangle", "size": 16, "color": "#e74c3c", "line_color": "white"}
        f.scatter("x", "y", source=self.map_usv, **usv)
        legend_swatch(f, "scatter", "USV start", **usv)
        f.line("x", "y", source=self.rc_map_src, line_dash="dashed", line_color="#e74c3c")
        f.legend.location = "top_left"
        f.legend.background_fill_alpha = 0.6
        self.colorbar = ColorBar(color_mapper=self.mapper, title="lg det J_m [lg(1/m⁴)]", width=12)
        f.add_layout(self.colorbar, "right")
        f.on_event(RangesUpdate, self._on_view)
        self.map_fig = f
        self.map_choice = RadioButtonGroup(labels=["lg det J_m", "ε_p [m]"], active=0)
        self.map_choice.on_change("active", lambda _a, _o, _n: self._draw_map())
        self.extent_in = RadioButtonGroup(
            labels=["plan area", "±map_max_distance", "±r_c"], active=0, name="map_extent"
        )
        self.extent_in.on_change("active", lambda _a, _o, _n: self.refresh(map_only=True))
        self.fit_map = Button(label="Fit map", width=80, name="fit_map")
        self.fit_map.on_click(self._fit_map)
        self.map_controls = row(self.map_choice, self.extent_in, self.fit_map)
        self.map_info = Div(name="map_info", width=600, height=44)
        self._map: st.UsvMap | None = None

    def _build_vehicles(self) -> None:
        self.coords_in = RadioButtonGroup(
            labels=["east / north [m]", "latitude / longitude [°]"], active=0, name="coords"
        )
        self.coords_in.on_change("active", lambda _a, _o, _n: self._rebuild_table())
        self.coords_note = Div(width=200, height=20)
        self.vehicles_msg = Div(name="vehicles_msg", width=480, height=40)
        self.table = column()
        self._table_keys: list[st.VehicleKey] = []
        self._table_fields: dict[tuple[st.VehicleKey, str], NumberField] = {}
        self.vehicles_box = column(
            Div(text="<b>Vehicles</b> (type a value, Enter applies)", height=18),
            row(self.coords_in, self.coords_note),
            self.table,
            self.vehicles_msg,
            width=490,
        )

    def _build_formation(self) -> None:
        def field(title: str, key: str, name: str, optional: bool = False) -> NumberField:
            return NumberField(
                title, name=name, width=130,
                on_commit=self._field_cb("formation", key, title, lambda: self.formation_msg,
                                         optional=optional),
            )  # fmt: skip

        self.m_in = field("AUVs m [-]", "m", "m")
        self.step_in = field("azimuth step [deg] (empty: optimal)", "azimuth_step_deg", "step",
                             optional=True)  # fmt: skip
        self.depth_in = field("depth z [m]", "depth_m", "depth")
        self.dist_in = field("horizontal distance p [m]", "horizontal_distance_m", "distance")
        self.step_in.input.width = 200
        self.formation_info = Div(name="formation_info", width=330)
        self.formation_msg = Div(name="formation_msg", width=330, height=40)
        self.formation_box = column(
            Div(text="<b>Formation (§3.3)</b>", height=18),
            row(self.m_in.input, self.step_in.input),
            row(self.depth_in.input, self.dist_in.input),
            self.formation_msg,
            self.formation_info,
            width=350,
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
                width=340, name=name, css_classes=[f"slider-{name}"],
            )  # fmt: skip
            w.on_change("value_throttled", self._slider_cb(key, title))
            self.sliders[key] = w
        self.link_info = Div(name="link_info", width=360)
        self.link_msg = Div(name="link_msg", width=360, height=20)
        self.link_box = column(
            Div(text="<b>Link budget (Eqs. 1-9)</b>", height=18),
            *self.sliders.values(),
            self.link_msg,
            self.link_info,
            width=370,
        )

    def _build_montecarlo(self) -> None:
        self.mc_run = Button(
            label="Run Monte Carlo", button_type="primary", width=150, name="mc_run"
        )
        self.mc_cancel = Button(label="Cancel", button_type="warning", width=80, disabled=True)
        self.mc_samples = NumberField(
            "samples per point [-]", name="mc_samples", width=150,
            on_commit=self._field_cb("montecarlo", "samples", "samples per point [-]",
                                     lambda: self.mc_progress),
        )  # fmt: skip
        self.mc_progress = Div(name="mc_progress", width=560, text="", height=40)
        self.mc_src = ColumnDataSource(data={"p": [], "eps": [], "lo": [], "hi": [], "bound": []})
        f = figure(
            name="mc",
            title="Monte Carlo ε̂_p (±1 SE) vs the bound",
            width=580,
            height=300,
            x_axis_label="horizontal distance p",
            y_axis_label="ε_p [m]",
            tools="pan,wheel_zoom,reset,save",
        )
        f.xaxis.formatter = _ticks_m_km()
        f.line("p", "bound", source=self.mc_src, color="black")
        legend_swatch(f, "line", "bound √tr J⁻¹", color="black")
        f.scatter("p", "eps", source=self.mc_src, size=7, color="#d35400")
        legend_swatch(f, "scatter", "ε̂_p", size=7, color="#d35400")
        f.add_layout(Whisker(source=self.mc_src, base="p", lower="lo", upper="hi"))
        f.legend.location = "top_left"
        self.mc_fig = f
        self.mc_run.on_click(self._on_mc_run)
        self.mc_cancel.on_click(lambda: self.cancel.set())
        self.mc_box = column(
            Div(text="<b>Monte Carlo (§4.2)</b>", height=18),
            row(self.mc_samples.input, column(Div(height=14), row(self.mc_run, self.mc_cancel))),
            self.mc_progress,
            self.mc_fig,
            width=600,
        )

    def _build_files(self) -> None:
        root = self.workspace.root if self.workspace is not None else None
        where = (
            f"Files are read and written in <code>{root}</code> (names relative to it); a file "
            "usblkit did not write is never replaced."
            if root is not None
            else "This server cannot write files."
        )
        self.path_in = TextInput(
            title="scenario file (.toml)", value="explore.toml", width=300, name="scenario_path"
        )
        save = Button(label="Save scenario", width=130, name="save")
        load = Button(label="Load", width=70, name="load")
        upload = FileInput(accept=".toml", title="or upload a TOML file", name="upload")
        self.origin_lat = NumberField(
            "origin latitude [°]", name="origin_lat", width=140,
            on_commit=self._origin_cb("latitude_deg"),
        )  # fmt: skip
        self.origin_lon = NumberField(
            "origin longitude [°]", name="origin_lon", width=140,
            on_commit=self._origin_cb("longitude_deg"),
        )  # fmt: skip
        names = list(EXPORT_FORMATS)
        self._export_formats = names
        self.export_fmt = Select(
            title="export the route as",
            value=names[0],
            options=[(n, f"{EXPORT_FORMATS.entry(n).description} "
                         f"({EXPORT_FORMATS.get(n).suffixes[0]})") for n in names],
            width=260,
            name="export_format",
        )  # fmt: skip
        self.export_path = TextInput(
            title="file", value=self._export_name(names[0]), width=180, name="export_path"
        )
        self.export_fmt.on_change(
            "value", lambda _a, _o, n: setattr(self.export_path, "value", self._export_name(n))
        )
        export = Button(label="Export route", width=110, name="export")
        self.file_info = Div(name="file_info", width=580, height=40)
        self.confirm_text = Div(name="confirm_text", width=360)
        self.confirm_replace = Button(
            label="Replace", button_type="danger", width=80, name="confirm_replace"
        )
        self.confirm_keep = Button(label="Keep it", width=80, name="confirm_keep")
        self.confirm_box = row(
            self.confirm_text, self.confirm_replace, self.confirm_keep, visible=False,
            name="confirm", styles={"background": "#fff4e5", "padding": "4px",
                                    "border": "1px solid #c77700"},
        )  # fmt: skip
        save.on_click(self._on_save)
        load.on_click(self._on_load)
        export.on_click(self._on_export)
        upload.on_change("value", self._on_upload)
        self.confirm_replace.on_click(self._on_replace)
        self.confirm_keep.on_click(self._on_keep)
        self.files_box = column(
            Div(text="<b>Files</b>", height=18),
            Div(text=where, width=580),
            row(self.path_in, column(Div(height=14), row(save, load))),
            upload,
            row(self.origin_lat.input, self.origin_lon.input),
            row(self.export_fmt, self.export_path, column(Div(height=14), export)),
            self.confirm_box,
            self.file_info,
            width=600,
        )

    def _export_name(self, fmt: str) -> str:
        return "route" + EXPORT_FORMATS.get(fmt).suffixes[0]

    # -- the vehicle table --------------------------------------------------------------------
    def _rebuild_table(self) -> None:
        """One row per vehicle: position (east/north or latitude/longitude), depth or heading."""
        sc = self.sc
        geo = self.coords_in.active == 1 and sc.geodetic_origin is not None
        if self.coords_in.active == 1 and not geo:
            self.coords_in.active = 0
            return
        a, b = ("latitude [°]", "longitude [°]") if geo else ("east [m]", "north [m]")
        head = row(
            *(Div(text=f"<b>{t}</b>", width=w, height=18)
              for t, w in (("vehicle", 76), (a, 104), (b, 104), ("depth [m]", 72),
                           ("heading [°]", 72))),
        )  # fmt: skip
        rows: list[Any] = [head]
        self._table_fields = {}
        self._table_keys = st.vehicle_keys(sc)
        for key in self._table_keys:
            label = st.vehicle_label(sc, key)
            cells: list[Any] = [Div(text=label, width=76, height=30)]
            cols: tuple[str, ...] = ("lat", "lon") if geo else ("east", "north")
            cols += ("depth",) if not isinstance(key, str) else ("heading",)
            for col in cols:
                name = f"cell-{key}-{col}"
                f = NumberField(
                    "", name=name, width=104 if col in ("east", "north", "lat", "lon") else 72,
                    on_commit=partial(self._on_cell, key, col), digits=10,
                )  # fmt: skip
                self._table_fields[(key, col)] = f
                if col == "heading":
                    cells.append(Div(text="—", width=72, height=30, styles={"color": "#888"}))
                cells.append(f.input)
            if not isinstance(key, str):
                cells.append(Div(text="", width=72, height=30))
            rows.append(row(*cells, height=34))
        self.table.children = rows
        self.coords_note.text = (
            "" if sc.geodetic_origin is not None else "<i>lat/lon: set an origin (files)</i>"
        )
        self._sync_table()

    def _sync_table(self) -> None:
        sc = self.sc
        if self._table_keys != st.vehicle_keys(sc):
            self._rebuild_table()
            return
        geo = self.coords_in.active == 1 and sc.geodetic_origin is not None
        xy = np.array([st.vehicle_xy(sc, k) for k in self._table_keys], dtype=float)
        latlon = st.vehicle_latlon(sc, xy) if geo else None
        for i, key in enumerate(self._table_keys):
            values: dict[str, float] = {}
            if latlon is not None:
                values.update(lat=float(latlon[i, 0]), lon=float(latlon[i, 1]))
            else:
                values.update(east=float(xy[i, 0]), north=float(xy[i, 1]))
            if isinstance(key, str):
                pose = getattr(sc.usv, key)
                values["heading"] = round(math.degrees(pose.heading), 9)
            else:
                values["depth"] = sc.auvs[key].depth
            for col, v in values.items():
                field = self._table_fields.get((key, col))
                if field is not None:
                    field.show(v)

    def _on_cell(self, key: st.VehicleKey, col: str, text: str) -> None:
        sc = self.sc
        label = st.vehicle_label(sc, key)
        what, section, rule_key, kw = _CELLS[col]
        field = self._table_fields[(key, col)]
        try:
            value = st.parse_field(text, label=f"{label} {what}", section=section, key=rule_key)
            new = st.set_vehicle(sc, key, **{kw: value})
            if col in ("east", "north", "lat", "lon"):
                xy = st.vehicle_xy(new, key)
                gap = self._pick_gap()
                near = st.crowding(new, key, xy, gap)
                if near is not None:
                    raise st.FieldRefused(
                        f"{label} {what}: {text.strip()} refused: it would put {label} "
                        f"{st.fmt_length(near[1])} from {near[0]}; vehicles stay at least "
                        f"{st.fmt_length(gap)} apart at this zoom (zoom in to place them closer)"
                    )
        except ValueError as exc:
            field.refuse()
            self.vehicles_msg.text = _span(_ERR, " ".join(str(exc).split()))
            return
        self.vehicles_msg.text = ""
        self._commit(new, f"set {label} {what.split(' [')[0]}")
        if col in ("east", "north", "lat", "lon") and not self._in_view(st.vehicle_xy(new, key)):
            self._frame_plan(route=False)

    def _pick_gap(self) -> float:
        """:data:`PICK_PX` in metres at the plan view's current zoom."""
        r = self.plan_fig.x_range
        return PICK_PX * abs(float(r.end) - float(r.start)) / float(self.plan_fig.frame_width)

    def _in_view(self, xy: tuple[float, float]) -> bool:
        xr, yr = self.plan_fig.x_range, self.plan_fig.y_range
        return bool(xr.start <= xy[0] <= xr.end and yr.start <= xy[1] <= yr.end)

    # -- edits ----------------------------------------------------------------------------------
    def _commit(self, new: Scenario, label: str, *, moved: bool = False) -> None:
        """Make ``new`` the page's state (an undoable edit called ``label``) and redraw."""
        if self.history.push(new, label):
            self.sc = new
        self._history_buttons(f"last edit: {label}")
        self.refresh(moved=moved)

    def _history_buttons(self, note: str = "") -> None:
        h = self.history
        self.undo_btn.disabled, self.redo_btn.disabled = not h.can_undo, not h.can_redo
        if note:
            self.history_info.text = f"<span style='color:#555'>{note}</span>"

    def _on_undo(self) -> None:
        self._jump(self.history.undo(), "undid", "nothing to undo")

    def _on_redo(self) -> None:
        self._jump(self.history.redo(), "redid", "nothing to redo")

    def _jump(self, step: Step[Scenario] | None, done: str, nothing: str) -> None:
        """Show the state an undo or redo moved to (``step``, or None at an end)."""
        if step is None:
            self.history_info.text = f"<span style='color:#555'>{nothing}</span>"
            return
        self.sc = step.state
        self._history_buttons(f"{done}: {step.label}")
        self._after_jump()

    def _after_jump(self) -> None:
        self.refresh()
        if not all(self._in_view(st.vehicle_xy(self.sc, k)) for k in st.vehicle_keys(self.sc)):
            self._frame_plan()

    def _on_command(self, _attr: str, _old: Any, new: Any) -> None:
        command = (new.get("command") or [None])[0]
        if command == "undo":
            self._on_undo()
        elif command == "redo":
            self._on_redo()

    def _on_move(self, _attr: str, _old: Any, new: Any) -> None:
        """A vehicle dropped at (x, y): snapped apart from any vehicle it would hide."""
        if not new.get("key"):
            return
        raw = str(new["key"][0])
        key: st.VehicleKey = raw if raw in ("start", "goal") else int(raw)
        xy = (float(new["x"][0]), float(new["y"][0]))
        gap = float(new["gap"][0])
        sc = self.sc
        label = st.vehicle_label(sc, key)
        try:
            near = st.crowding(sc, key, xy, gap)
            if near is not None:
                xy = st.snap_apart(sc, key, xy, gap)
            moved = st.move_vehicle(sc, key, xy)
        except ValueError as exc:
            self.plan_msg.text = _span(_ERR, f"{label} not moved: {' '.join(str(exc).split())}")
            self._draw_inputs()  # the vehicle and its circle back to where the state has them
            return
        self.plan_msg.text = (
            _span(
                _WARN,
                f"{label} was dropped onto {near[0]}: moved beside it (vehicles cannot be stacked)",
            )  # fmt: skip
            if near is not None
            else ""
        )
        self._commit(moved, f"move {label}", moved=True)

    def _field_cb(
        self,
        section: str,
        key: str,
        label: str,
        message: Callable[[], Div],
        *,
        optional: bool = False,
    ) -> Callable[[str], None]:
        def cb(text: str) -> None:
            field = self._field_of(section, key)
            try:
                value = st.parse_field(
                    text, label=label, section=section, key=key, optional=optional
                )
                if value is None:
                    new = st.edit(self.sc, {}, remove=[f"{section}.{key}"])
                else:
                    new = st.edit(self.sc, {f"{section}.{key}": value})
            except ValueError as exc:
                if field is not None:
                    field.refuse()
                message().text = _span(_ERR, " ".join(str(exc).split()))
                return
            if field is not None:
                field.accept()
            message().text = ""
            self._commit(new, f"set {label.split(' [')[0]}")

        return cb

    def _field_of(self, section: str, key: str) -> NumberField | None:
        return {
            ("usv", "turning_radius_m"): self.turning,
            ("formation", "m"): self.m_in,
            ("formation", "azimuth_step_deg"): self.step_in,
            ("formation", "depth_m"): self.depth_in,
            ("formation", "horizontal_distance_m"): self.dist_in,
            ("montecarlo", "samples"): self.mc_samples,
        }.get((section, key))

    def _slider_cb(self, key: str, label: str) -> Callable[[str, Any, Any], None]:
        def cb(_attr: str, _old: Any, new: Any) -> None:
            if self._syncing or new is None:
                return
            try:
                sc = st.edit(self.sc, {key: new})
            except ValueError as exc:
                self.link_msg.text = _span(_ERR, st.error_line(exc))
                self._sync_widgets()
                return
            self.link_msg.text = ""
            self._commit(sc, f"set {label.split(' [')[0]}")

        return cb

    def _origin_cb(self, key: str) -> Callable[[str], None]:
        label = {"latitude_deg": "origin latitude [°]", "longitude_deg": "origin longitude [°]"}[
            key
        ]

        def cb(text: str) -> None:
            field = self.origin_lat if key == "latitude_deg" else self.origin_lon
            other = self.origin_lon if key == "latitude_deg" else self.origin_lat
            try:
                value = st.parse_field(text, label=label, section="origin", key=key, optional=True)
            except ValueError as exc:
                field.refuse()
                self.file_info.text = _span(_ERR, " ".join(str(exc).split()))
                return
            self._origin_typed[key] = value
            o = self.sc.origin
            lat = self._origin_typed.get("latitude_deg", _deg(o.latitude))
            lon = self._origin_typed.get("longitude_deg", _deg(o.longitude))
            field.accept()
            if (lat is None) != (lon is None):  # wait for the other coordinate
                self.file_info.text = _span(_WARN, f"{label} noted: give the other one too")
                return
            try:
                new = st.set_origin(self.sc, lat, lon)
            except ValueError as exc:
                field.refuse()
                self.file_info.text = _span(_ERR, " ".join(str(exc).split()))
                return
            self._origin_typed.clear()
            other.accept()
            self.file_info.text = ""
            self._commit(new, "set the origin")

        return cb

    def _on_mode(self, _attr: str, _old: Any, new: Any) -> None:
        if self._syncing:
            return
        mode = ["avoid", "touch"][int(new)]
        self._commit(st.edit(self.sc, {"planner.mode": mode}), f"planner mode {mode}")

    # -- recompute and redraw ----------------------------------------------------------------
    def refresh(self, *, moved: bool = False, map_only: bool = False) -> None:
        """Redraw what the inputs give at once, re-plan and re-map in the worker thread.

        ``moved`` (a drag): the formation and link panels do not depend on positions, so only
        the vehicles, circles, flags and the table follow. The "planning…" note appears only
        when a plan takes longer than :data:`PLANNING_NOTE_MS` (each text change re-lays out
        the page in the browser, which a fast re-plan should not pay for twice).
        """
        self.worker.submit((self.sc, map_only))
        if map_only:
            return
        self._plan_token += 1
        token = self._plan_token
        self.doc.add_timeout_callback(lambda: self._planning_note(token), PLANNING_NOTE_MS)
        self._draw_inputs()
        if moved:
            return
        self._sync_widgets()
        self._draw_formation()
        self._draw_link()

    def _planning_note(self, token: int) -> None:
        if token == self._plan_token and self._shown_token != token:
            self.route_info.text = "<i>planning… (the route drawn dashed is the previous one)</i>"
            self.route_line.glyph.line_dash = "dashed"
            self.route_line.glyph.line_alpha = 0.5

    def _draw_inputs(self) -> None:
        """Vehicles, circles, r_c, the out-of-range flags and the table: from the inputs."""
        sc = self.sc
        self._sync_vehicles()
        try:
            c = st.circles_view(sc)
            circles: dict[str, Any] = {"x": c.centres[:, 0], "y": c.centres[:, 1], "r": c.radii}
        except ValueError:
            circles = {"x": [], "y": [], "r": []}
        _set_data(self.circ_src, circles)
        self._draw_rc()
        self._flags = st.range_flags(sc)
        _set_data(
            self.flag_src,
            {
                "x": [sc.auvs[f.auv].x for f in self._flags],
                "y": [sc.auvs[f.auv].y for f in self._flags],
            },
        )
        self._sync_table()
        self._render_status()

    def _render_status(self) -> None:
        errors = [m for m in (self._errors.get("plan"), self._errors.get("map")) if m]
        if errors:
            self.status.text = "<br>".join(_span(_ERR, m) for m in errors)
            return
        warning = st.range_message(self.sc, self._flags)
        self.status.text = (
            _span(_WARN, "warning: " + warning, "status-warning") if warning else _span(_OK, "ok")
        )

    def _compute(self, request: tuple[Scenario, bool], cancel: threading.Event) -> None:
        """Plan, show the route at once (the drag budget), then the map (its own budget)."""
        sc, map_only = request
        plan: st.PlanView | Exception | None = None
        if not map_only:
            try:
                # m >= 6: a process that Cancel (or the next edit) terminates; else this thread
                heavy = len(sc.auvs) >= HEAVY_PLAN
                plan = st.plan_in_process(sc, cancel) if heavy else st.plan_view(sc)
            except st.Cancelled:
                if self.worker.cancel is cancel:  # the Cancel button, not a newer edit
                    self.doc.add_next_tick_callback(self._plan_cancelled)
                return
            except (ValueError, RuntimeError) as exc:
                plan = exc
            self.doc.add_next_tick_callback(partial(self._show_plan, sc, plan))
            # the map after a pause: the CPU draws the route first; a newer edit's map
            # supersedes this one (Cancel plan alone does not stop the map)
            if cancel.wait(MAP_AFTER_ROUTE_MS / 1e3) and self.worker.pending():
                return
        try:
            cx, cy, half = st.map_extent(sc, st.MAP_EXTENTS[self.extent_in.active])
            umap: st.UsvMap | Exception = st.usv_map(
                sc, n_points=self.map_points, half_width=half, centre=(cx, cy)
            )
        except ValueError as exc:
            umap = exc
        self.doc.add_next_tick_callback(partial(self._show_map, sc, plan, umap))

    def _show_plan(self, sc: Scenario, plan: st.PlanView | Exception) -> None:
        if sc is not self.sc:
            return  # superseded by a newer edit; its own result follows
        if plan is self._shown_plan:
            return  # shown already, by its map (see _show_map)
        self._shown_plan = plan
        self._shown_token = self._plan_token
        self.route_line.glyph.line_dash = "solid"
        self.route_line.glyph.line_alpha = 1.0
        if isinstance(plan, Exception):
            self._plan = None
            self._errors["plan"] = st.plan_message(sc, plan)
            self.route_src.data = {"x": [], "y": []}
            self.route_label.text = "no route"
            self.route_info.text = "no route for these inputs: see the message at the top"
        else:
            self._plan = (sc, plan)
            self._errors.pop("plan", None)
            self._draw_plan(plan)
        self._render_status()

    def _show_map(
        self, sc: Scenario, plan: st.PlanView | Exception | None, umap: st.UsvMap | Exception
    ) -> None:
        if sc is not self.sc:
            return
        # the route before its map: results queued before the browser's session exists are
        # run in any order (Bokeh keeps them in a set), so the map's may come first
        if plan is not None and plan is not self._shown_plan:
            self._show_plan(sc, plan)
        # the map's copies of the vehicles, flags and route first (those of the state it
        # shows): the browser gets each change as it is made, and the map's text below says
        # what is drawn
        _set_data(self.map_auv_src, {"x": [a.x for a in sc.auvs], "y": [a.y for a in sc.auvs]})
        _set_data(self.map_flag_src, dict(self.flag_src.data))
        if plan is not None:
            route = (plan.route_x, plan.route_y) if isinstance(plan, st.PlanView) else ([], [])
            self.map_route_src.data = {"x": route[0], "y": route[1]}
        if isinstance(umap, Exception):
            self._map = None
            self._errors["map"] = "usblkit: error: the bound map: " + " ".join(str(umap).split())
            for src in (self.map_src, self.map_mask):
                src.data = {"image": [], "x": [], "y": [], "dw": [], "dh": []}
            self.map_info.text = "no map for these inputs: see the message at the top"
        else:
            self._errors.pop("map", None)
            self._map = umap
            self._draw_map()
        if isinstance(plan, st.PlanView) and self._plan is not None and self._plan[1] is plan:
            self._draw_route_info(plan)  # one re-layout of the page, after the route is drawn
        self._render_status()

    def _plan_cancelled(self) -> None:
        self.route_src.data = self.map_route_src.data = {"x": [], "y": []}
        self.route_label.text = "no route (cancelled)"
        self._plan = self._shown_plan = None
        self.route_info.text = "planning cancelled: no route drawn; edit to re-plan"

    def _sync_vehicles(self) -> None:
        """The AUV and USV points, heading ticks (1.5 r_s long) and labels from the state.

        Sent where they differ from the sources as the browser drew them (a drag sends its
        sources back on release): a drag the state refused or moved apart snaps to the state.
        """
        sc = self.sc
        poses = [(k, getattr(sc.usv, k)) for k in ("start", "goal") if getattr(sc.usv, k)]
        r = 1.5 * sc.usv.turning_radius
        labels = [
            f"{st.auv_label(sc, k)} · z {st.fmt_length(a.depth)}" for k, a in enumerate(sc.auvs)
        ]
        _set_data(
            self.auv_src,
            {
                "x": [a.x for a in sc.auvs],
                "y": [a.y for a in sc.auvs],
                "key": [str(k) for k in range(len(sc.auvs))],
                "label": labels,
                "lx": [a.x for a in sc.auvs],
                "ly": [a.y for a in sc.auvs],
            },
        )
        _set_data(
            self.usv_src,
            {
                "x": [p.x for _, p in poses],
                "y": [p.y for _, p in poses],
                "key": [k for k, _ in poses],
                "label": [k for k, _ in poses],
                "hx": [p.x + r * math.cos(p.heading) for _, p in poses],
                "hy": [p.y + r * math.sin(p.heading) for _, p in poses],
            },
        )

    def _sync_widgets(self) -> None:
        """Put the state's values into the widgets (without re-triggering the edits)."""
        sc = self.sc
        self._syncing = True
        try:
            self.turning.show(sc.usv.turning_radius)
            self.mode_in.active = ["avoid", "touch"].index(sc.planner.mode)
            for key, w in self.sliders.items():
                section, name = key.split(".")
                w.value = min(max(float(sc.data[section][name]), w.start), w.end)
            f = sc.formation
            self.m_in.show(f.m)
            self.depth_in.show(f.depth)
            self.dist_in.show(f.horizontal_distance)
            self.step_in.show(None if f.azimuth_step is None else math.degrees(f.azimuth_step))
            self.mc_samples.show(sc.montecarlo.samples)
            self.origin_lat.show(_deg(sc.origin.latitude))
            self.origin_lon.show(_deg(sc.origin.longitude))
        finally:
            self._syncing = False

    def _draw_plan(self, plan: st.PlanView) -> None:
        """The route and its length on the plan (canvas only: the browser re-paints the plot,
        no re-layout of the page; the details below follow with the map)."""
        self.route_src.data = {"x": plan.route_x, "y": plan.route_y}
        self.route_label.text = f"route {st.fmt_length(plan.length, 7)}"

    def _draw_route_info(self, plan: st.PlanView) -> None:
        sc = self.sc
        names = [st.auv_label(sc, k) for k in range(len(sc.auvs))]
        radii = ", ".join(f"{names[k]} {st.fmt_length(plan.radii[k])}" for k in plan.order)
        self.route_info.text = (
            f"route length: <b id='route-length'>{st.fmt_length(plan.length, 7)}</b> · order "
            f"{' → '.join(names[k] for k in plan.order)}<br>circles r_k: {radii} · r_m = "
            f"{st.fmt_length(plan.r_m)} ({sc.planner.r_m_policy}) · r_c = "
            f"{st.fmt_length(plan.detection_range)} · planned in {plan.elapsed_ms:.0f} ms"
        )

    def _draw_map(self) -> None:
        m = self._map
        if m is None:
            return
        eps = self.map_choice.active == 1
        img = np.log10(m.point_error) if eps else m.lg_det
        self.colorbar.title = "lg ε_p [lg m]" if eps else "lg det J_m [lg(1/m⁴)]"
        dx, dy = m.x[1] - m.x[0], m.y[1] - m.y[0]
        frame = {
            "x": [m.x[0] - dx / 2],
            "y": [m.y[0] - dy / 2],
            "dw": [m.x[-1] - m.x[0] + dx],
            "dh": [m.y[-1] - m.y[0] + dy],
        }
        self.map_src.data = {"image": [img], **frame}
        mask = np.zeros(m.out_of_range.shape, dtype=np.uint32)
        mask[m.out_of_range] = 0x99000000 | 0x202020  # grey at 60 % (ABGR, little-endian)
        self.map_mask.data = {"image": [mask], **frame}
        finite = img[np.isfinite(img)]
        if finite.size:
            lo, hi = float(finite.min()), float(finite.max())
            self.mapper.low, self.mapper.high = lo, hi if hi > lo else lo + 1e-12
        self.map_usv.data = {"x": [m.usv_xy[0]], "y": [m.usv_xy[1]]}
        extent = (float(m.x.mean()), float(m.y.mean()), float(m.x[-1] - m.x[0]) / 2)
        if extent != self._map_extent:
            self._map_extent = extent
            self._fit_map()
        shaded = (
            f" · grey: some AUV beyond r_c ({100 * m.out_of_range.mean():.0f} % of the map)"
            if m.out_of_range.any()
            else ""
        )
        self.map_info.text = (
            f"at the USV start ({st.fmt_length(m.usv_xy[0])}, {st.fmt_length(m.usv_xy[1])}): "
            f"lg det J_m = {m.usv_lg_det:.4f} lg(1/m⁴), ε_p = {st.fmt_length(m.usv_point_error)}"
            f"<br>{m.x.size}×{m.y.size} grid over ±{st.fmt_length(extent[2])} in "
            f"{m.elapsed_ms:.0f} ms, σ model {self.sc.usbl.sigma_model!r}{shaded}"
        )

    def _fit_map(self) -> None:
        m = self._map
        if m is None:
            return
        half = 0.5 * float(m.x[-1] - m.x[0]) * 1.02
        cx, cy = float(m.x.mean()), float(m.y.mean())
        for rng, c in ((self.map_fig.x_range, cx), (self.map_fig.y_range, cy)):
            rng.start, rng.end = rng.reset_start, rng.reset_end = c - half, c + half
        self._draw_rc()

    def _on_view(self, event: RangesUpdate) -> None:
        """A pan or zoom ended in the browser: the r_c arcs follow that plot's view."""
        fig = event.model
        view = (event.x0, event.x1, event.y0, event.y1)
        if all(v is not None and math.isfinite(v) for v in view):
            self._draw_rc(views={id(fig): view})

    def _draw_rc(self, views: dict[int, tuple[float, float, float, float]] | None = None) -> None:
        """The link range r_c around the USV start on the plan and the map, as the arcs of the
        circle within one view width around each plot's view (:func:`~usblkit.explorer.state.
        circle_arcs`; re-drawn when a pan or zoom ends); sent only when they change."""
        s = self.sc.usv.start
        rc = st.detection_range(self.sc) if s is not None else 0.0
        for fig, src in ((self.plan_fig, self.rc_src), (self.map_fig, self.rc_map_src)):
            xr, yr = fig.x_range, fig.y_range
            x0, x1, y0, y1 = (views or {}).get(id(fig), (xr.start, xr.end, yr.start, yr.end))
            wx, wy = x1 - x0, y1 - y0
            box = (x0 - wx, x1 + wx, y0 - wy, y1 + wy)
            x, y = st.circle_arcs((s.x, s.y), rc, box) if s is not None else (np.empty(0),) * 2
            if not x.size:  # one NaN point: nothing drawn, the legend keeps its dashed swatch
                x = y = np.array([np.nan])
            _set_data(src, {"x": x, "y": y})

    def _frame_plan(self, route: bool = False) -> None:
        """Equal-aspect plan ranges around the vehicles (and the route): "Fit plan"."""
        route_xy = None
        if route and self._plan is not None and self._plan[0] is self.sc:
            p = self._plan[1]
            route_xy = np.column_stack([p.route_x, p.route_y])
        cx, cy, half = st.plan_frame(self.sc, route_xy)
        for rng, c in ((self.plan_fig.x_range, cx), (self.plan_fig.y_range, cy)):
            rng.start, rng.end = rng.reset_start, rng.reset_end = c - half, c + half
        self._draw_rc()

    def _draw_formation(self) -> None:
        try:
            v = st.formation_view(self.sc)
        except ValueError as exc:
            self.formation_info.text = _span(_ERR, st.error_line(exc))
            return
        c, o = v.current, v.optimum
        bearings = ", ".join(f"{d:.1f}°" for d in np.degrees(c.azimuths))
        self.formation_info.text = (
            f"ring at p = {st.fmt_length(c.horizontal_distance)}, z = {st.fmt_length(c.depth)}"
            f"<br>bearings: {bearings}<br>spread F = {c.spread:.4f} [-] (max m²/4 = "
            f"{c.spread_max:g})<br>det J_m = {c.determinant:.4g} 1/m⁴ · lg det J_m = "
            f"{c.lg_det:.4f}<br>ε_p = <b>{st.fmt_length(c.point_error_bound)}</b><br>optimum "
            f"(bearings k·180°/m): F = {o.spread:.4f}, ε_p = "
            f"{st.fmt_length(o.point_error_bound)}"
        )

    def _draw_link(self) -> None:
        v = st.link_view(self.sc)
        s = v.summary
        used = self.sc.usbl
        sigma_used = (
            f"{used.phase_noise:.4g} rad (constant, [usbl].sigma_model)"
            if used.sigma_model != "snr"
            else "from the SNR at each USV position ([usbl].sigma_model = 'snr')"
        )
        self.link_info.text = (
            f"r_c = <b><span id='rc'>{s['detection_range_m']:.1f}</span> m</b> "
            f"({st.fmt_length(s['detection_range_m'])})<br>NL = {s['noise_level_db']:.2f} dB "
            f"re 1 µPa²/Hz (in band: {s['noise_level_in_band_db']:.2f} dB)<br>α = "
            f"{s['absorption_db_per_km']:.4f} dB/km<br>SNR at S = {st.fmt_length(v.slant_range)}:"
            f" {v.snr_db:.1f} dB<br>σ_φ from that SNR (N = {used.snr_samples}): "
            f"{v.phase_noise_note}<br>σ_φ used by the maps: {sigma_used}"
        )

    # -- Monte Carlo --------------------------------------------------------------------------
    def _on_mc_run(self) -> None:
        sc = self.sc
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
            self.mc_progress.text = _span(_ERR, st.error_line(result))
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
            f"m = {r.m}, z = {st.fmt_length(r.depth)}, {r.estimator}, {r.samples} samples/point"
        )
        self.mc_progress.text = (
            f"done in {r.elapsed_ms / 1e3:.2f} s; {r.n_failed} failed samples dropped"
        )

    # -- files ----------------------------------------------------------------------------------
    def _file_error(self, exc: BaseException) -> None:
        self.file_info.text = _span(_ERR, st.error_line(exc), "file-error")

    def _offer_write(self, path: Path, text: str, what: str) -> None:
        """Write ``text`` to ``path``, asking first if it replaces a file usblkit wrote."""
        ws = self.workspace
        if ws is None:
            self._file_error(ValueError("this server cannot write files"))
            return
        try:
            exists = ws.exists_as_ours(path)
        except ValueError as exc:
            self._file_error(exc)
            return
        if exists:
            self._pending_write = (path, text, what)
            self.confirm_text.text = (
                f"<b>{path.name}</b> exists (usblkit wrote it, unchanged since). Replace it "
                f"with the current {what}?"
            )
            self.confirm_box.visible = True
            self.file_info.text = _span(_WARN, f"waiting: replace {path}?")
            return
        self._write(path, text, what)

    def _write(self, path: Path, text: str, what: str) -> None:
        assert self.workspace is not None
        try:
            self.workspace.write(path, text)
        except ValueError as exc:  # OSError too: ValueError is what the sink raises
            self._file_error(exc)
            return
        except OSError as exc:
            self._file_error(ValueError(f"{path}: {exc.strerror or exc}"))
            return
        self.file_info.text = _span(_OK, f"saved {what} <span id='saved-path'>{path}</span>")

    def _on_replace(self) -> None:
        pending, self._pending_write = self._pending_write, None
        self.confirm_box.visible = False
        if pending is not None:
            self._write(*pending)

    def _on_keep(self) -> None:
        pending, self._pending_write = self._pending_write, None
        self.confirm_box.visible = False
        if pending is not None:
            self.file_info.text = _span(_OK, f"kept {pending[0]} as it was; nothing written")

    def _resolve(self, typed: str, suffixes: tuple[str, ...], what: str) -> Path | None:
        if self.workspace is None:
            self._file_error(ValueError("this server cannot read or write files"))
            return None
        try:
            return self.workspace.resolve(typed, suffixes=suffixes, what=what)
        except ValueError as exc:
            self._file_error(exc)
            return None

    def _on_save(self) -> None:
        path = self._resolve(self.path_in.value, (".toml",), "scenario file")
        if path is None:
            return
        try:
            text = st.scenario_toml(self.sc)
        except ValueError as exc:
            self._file_error(ValueError(f"not saved: {exc}"))
            return
        self._offer_write(path, text, "scenario")

    def _on_export(self) -> None:
        fmt = self.export_fmt.value
        suffixes = tuple(EXPORT_FORMATS.get(fmt).suffixes)
        path = self._resolve(self.export_path.value, suffixes, "route file")
        if path is None:
            return
        sc = self.sc
        try:
            plan = self._plan[1] if self._plan is not None and self._plan[0] is sc else None
            if plan is None:
                plan = st.plan_view(sc)  # the route of the current inputs, now
            text = st.route_export_text(sc, plan, fmt)
        except ValueError as exc:
            message = st.plan_message(sc, exc)
            self._file_error(
                ValueError("not exported: " + message.removeprefix("usblkit: error: "))
            )
            return
        self._offer_write(path, text, f"route ({EXPORT_FORMATS.entry(fmt).description})")

    def _on_load(self) -> None:
        typed = self.path_in.value.strip()
        from usblkit.scenario import list_presets

        try:
            if typed in list_presets():
                sc = st.load_state(typed)
            else:
                path = self._resolve(typed, (".toml",), "scenario file")
                if path is None:
                    return
                sc = st.load_state(path)
        except (ValueError, OSError) as exc:
            self._file_error(exc)
            return
        self.file_info.text = _span(_OK, f"loaded {typed}")
        self._commit(sc, f"load {typed}")
        self._frame_plan()

    def _on_upload(self, _attr: str, _old: Any, new: str) -> None:
        try:
            sc = st.load_state(text=base64.b64decode(new).decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            self._file_error(exc)
            return
        self.file_info.text = _span(_OK, "loaded the uploaded file")
        self._commit(sc, "upload a scenario")
        self._frame_plan()


def _deg(rad: float | None) -> float | None:
    return None if rad is None else math.degrees(rad)
