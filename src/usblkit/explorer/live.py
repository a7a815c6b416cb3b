"""The live view of the explorer (``usblkit explore --live FILE``): the map of a live run.

``usblkit live --geojson FILE`` replaces FILE atomically every second with the AUVs' filtered
positions, their 2σ ellipses, their tracks, the USV and the guidance goal
(:func:`usblkit.live.outputs.live_features`). This page re-reads it every second and draws it,
so the explorer and the live run are separate processes that share nothing but the file (the
live run is never slowed by a browser).

:func:`live_frame` is the plain-Python part (the file → local metres east/north of the first
point drawn, :math:`x = N \\cos\\varphi_0 (\\lambda - \\lambda_0)`, :math:`y = M (\\varphi -
\\varphi_0)`, with the WGS-84 radii of curvature M (meridian) and N (prime vertical) at
:math:`\\varphi_0`: a display projection, to first order the local tangent plane, 1e-4 relative
within 1 km); :class:`LiveView` the Bokeh page.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["LiveFrame", "LiveView", "live_frame"]

#: Target colours (Bokeh's Category10).
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
            "#7f7f7f", "#bcbd22", "#17becf")  # fmt: skip

_A, _E2 = 6_378_137.0, 6.69437999014e-3  # WGS-84 semi-major axis [m], first eccentricity²


@dataclass
class LiveFrame:
    """What one read of the live GeoJSON gives, in display metres (module docstring).

    ``targets``: name -> (x, y); ``ellipses``: name -> (xs, ys); ``tracks``: name -> (xs, ys);
    ``usv`` and ``goal``: (x, y) or None; ``age_s``: seconds since the file was written.
    """

    targets: dict[str, tuple[float, float]] = field(default_factory=dict)
    ellipses: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)
    tracks: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)
    usv: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    age_s: float = math.nan
    origin: tuple[float, float] | None = None  # (lon, lat) [deg] of the display frame
    message: str = ""


def live_frame(path: Path, origin: tuple[float, float] | None = None) -> LiveFrame:
    """Read the live GeoJSON at ``path`` (a missing or half-written file: an empty frame with a
    message); ``origin`` (lon, lat) [deg] keeps the display frame of an earlier read."""
    try:
        stat = os.stat(path)
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return LiveFrame(origin=origin, message=f"waiting for {path} (usblkit live --geojson)")
    except (OSError, ValueError) as exc:
        return LiveFrame(origin=origin, message=f"cannot read {path}: {exc}")
    frame = LiveFrame(age_s=time.time() - stat.st_mtime, origin=origin)
    feats = data.get("features", []) if isinstance(data, dict) else []

    def xy(lon: float, lat: float) -> tuple[float, float]:
        if frame.origin is None:
            frame.origin = (lon, lat)
        lon0, lat0 = frame.origin
        s2 = math.sin(math.radians(lat0)) ** 2
        n = _A / math.sqrt(1.0 - _E2 * s2)
        m = _A * (1.0 - _E2) / (1.0 - _E2 * s2) ** 1.5
        return (
            n * math.cos(math.radians(lat0)) * math.radians(lon - lon0),
            m * math.radians(lat - lat0),
        )

    for f in feats:
        geom, props = f.get("geometry") or {}, f.get("properties") or {}
        kind, coords = geom.get("type"), geom.get("coordinates")
        if not coords:
            continue
        target = props.get("target")
        if kind == "Point":
            p = xy(*coords[:2])
            if props.get("role") == "usv":
                frame.usv = p
            elif props.get("role") == "goal":
                frame.goal = p
            elif target is not None:
                frame.targets[str(target)] = p
        elif kind == "Polygon" and target is not None:
            pts = [xy(*c[:2]) for c in coords[0]]
            frame.ellipses[str(target)] = ([p[0] for p in pts], [p[1] for p in pts])
        elif kind == "LineString" and target is not None:
            pts = [xy(*c[:2]) for c in coords]
            frame.tracks[str(target)] = ([p[0] for p in pts], [p[1] for p in pts])
    return frame


class LiveView:
    """The Bokeh page: one map, re-drawn from the file every second (module docstring)."""

    def __init__(self, doc: Any, path: Path, *, period_ms: int = 1000) -> None:
        from bokeh.layouts import column
        from bokeh.models import ColumnDataSource, Div
        from bokeh.plotting import figure

        from usblkit.explorer.widgets import legend_swatch

        self.path = Path(path)
        self.origin: tuple[float, float] | None = None
        self.sources = {
            "targets": ColumnDataSource({"x": [], "y": [], "name": [], "color": []}),
            "ellipses": ColumnDataSource({"xs": [], "ys": [], "color": []}),
            "tracks": ColumnDataSource({"xs": [], "ys": [], "color": []}),
            "usv": ColumnDataSource({"x": [], "y": []}),
            "goal": ColumnDataSource({"x": [], "y": []}),
        }
        p = figure(
            title="usblkit live", match_aspect=True, sizing_mode="stretch_both",
            x_axis_label="east [m]", y_axis_label="north [m]", tools="pan,wheel_zoom,reset,save",
        )  # fmt: skip
        s = self.sources
        p.patches("xs", "ys", source=s["ellipses"], color="color", fill_alpha=0.15,
                  line_alpha=0.6, legend_label="2σ ellipse")  # fmt: skip
        p.multi_line("xs", "ys", source=s["tracks"], color="color", line_width=1.5,
                     line_alpha=0.7, legend_label="track (filtered)")  # fmt: skip
        p.scatter("x", "y", source=s["targets"], color="color", size=10, legend_label="AUV")
        p.text("x", "y", text="name", source=s["targets"], x_offset=6, y_offset=-6)
        for key, label, style in (
            ("usv", "USV", {"marker": "triangle", "size": 12, "color": "black"}),
            ("goal", "guidance goal", {"marker": "x", "size": 14, "line_width": 3, "color": "red"}),
        ):  # no USV fix or no goal yet (or ever): the legend keeps their swatches
            p.scatter("x", "y", source=s[key], **style)
            legend_swatch(p, "scatter", label, **style)
        p.legend.location = "top_left"
        self.figure = p
        self.status = Div(text="", name="live_status")
        doc.add_root(column(self.status, p, sizing_mode="stretch_both"))
        doc.title = "usblkit live"
        self.refresh()
        doc.add_periodic_callback(self.refresh, period_ms)

    def refresh(self) -> None:
        """Read the file and redraw."""
        fr = live_frame(self.path, self.origin)
        self.origin = fr.origin
        names = sorted(set(fr.targets) | set(fr.ellipses) | set(fr.tracks))
        color = {n: _PALETTE[i % len(_PALETTE)] for i, n in enumerate(names)}
        s = self.sources
        shown = [n for n in names if n in fr.targets]
        s["targets"].data = {
            "x": [fr.targets[n][0] for n in shown], "y": [fr.targets[n][1] for n in shown],
            "name": shown, "color": [color[n] for n in shown],
        }  # fmt: skip
        for key, parts in (("ellipses", fr.ellipses), ("tracks", fr.tracks)):
            keys = [n for n in names if n in parts]
            s[key].data = {"xs": [parts[n][0] for n in keys], "ys": [parts[n][1] for n in keys],
                           "color": [color[n] for n in keys]}  # fmt: skip
        s["usv"].data = {"x": [fr.usv[0]] if fr.usv else [], "y": [fr.usv[1]] if fr.usv else []}
        s["goal"].data = {"x": [fr.goal[0]] if fr.goal else [],
                          "y": [fr.goal[1]] if fr.goal else []}  # fmt: skip
        if fr.message:
            self.status.text = fr.message
        else:
            stale = " (STALE: usblkit live has not written it for a while)" if fr.age_s > 5 else ""
            self.status.text = (
                f"{len(shown)} AUVs from {self.path.name}, written {fr.age_s:.1f} s ago{stale}"
            )
