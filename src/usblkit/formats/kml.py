"""KML 2.2 (OGC 07-147r2) documents for Google Earth, written with :mod:`xml.etree`.

One ``Placemark`` per :class:`~usblkit.formats.features.GeoFeature`: ``Point``,
``MultiGeometry`` of points, ``LineString`` or ``Polygon`` (``outerBoundaryIs``/``LinearRing``),
coordinates ``longitude,latitude,height`` in decimal degrees and metres. Heights are written
with ``altitudeMode`` ``absolute`` (the AUV tracks under water, as minus the depth) when a
geometry has one, otherwise the geometry is clamped to the sea surface. The properties become
``ExtendedData``/``Data`` elements (name = the key with its unit, value = the text).

A feature with vertex times (:attr:`GeoFeature.times`) gets the KML time primitives of the OGC
schema, so that Google Earth's time slider replays it: a ``Point`` a ``TimeStamp``, a line or
polygon a ``TimeSpan`` from its first to its last time, and a ``MultiPoint`` (the autopilot
waypoints) one ``Placemark`` per point with its ``TimeStamp`` (``when`` in ISO 8601 UTC).
"""

from __future__ import annotations

import io
import json
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.formats.features import GeoFeature

__all__ = ["KML_NAMESPACE", "dumps"]

KML_NAMESPACE = "http://www.opengis.net/kml/2.2"
_STYLES = {  # aabbggrr colours
    "LineString": ("ff0080ff", 3.0),
    "Polygon": ("b0ff8000", 1.5),
    "Point": ("ffffffff", 1.0),
    "MultiPoint": ("ffffffff", 1.0),
}


def _coords(llh: FloatArray) -> str:
    lon, lat = np.degrees(llh[:, 1]), np.degrees(llh[:, 0])
    return " ".join(f"{a:.9f},{b:.9f},{h:.4f}" for a, b, h in zip(lon, lat, llh[:, 2], strict=True))


def _geometry(parent: ET.Element, f: GeoFeature) -> None:
    c = np.asarray(f.coordinates, dtype=float)
    mode = "absolute" if np.any(np.abs(c[:, 2]) > 5e-5) else "clampToGround"

    def add(tag: str, rows: FloatArray, into: ET.Element) -> ET.Element:
        g = ET.SubElement(into, tag)  # child order of the KML 2.2 schema
        if tag == "LineString":
            ET.SubElement(g, "tessellate").text = "1"
        ET.SubElement(g, "altitudeMode").text = mode
        ET.SubElement(g, "coordinates").text = _coords(rows)
        return g

    if f.kind == "Point":
        add("Point", c, parent)
    elif f.kind == "MultiPoint":
        multi = ET.SubElement(parent, "MultiGeometry")
        for row in c:
            add("Point", row[None, :], multi)
    elif f.kind == "LineString":
        add("LineString", c, parent)
    else:
        poly = ET.SubElement(parent, "Polygon")
        ET.SubElement(poly, "altitudeMode").text = mode
        ring = ET.SubElement(ET.SubElement(poly, "outerBoundaryIs"), "LinearRing")
        ET.SubElement(ring, "coordinates").text = _coords(c)


def _when(t: float) -> str:
    return (
        datetime.fromtimestamp(float(t), tz=UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


def _time(pm: ET.Element, times: FloatArray) -> None:
    if times.size == 1:
        ET.SubElement(ET.SubElement(pm, "TimeStamp"), "when").text = _when(times[0])
    else:
        span = ET.SubElement(pm, "TimeSpan")
        ET.SubElement(span, "begin").text = _when(float(np.min(times)))
        ET.SubElement(span, "end").text = _when(float(np.max(times)))


def _placemark(doc: ET.Element, f: GeoFeature, name: str) -> ET.Element:
    pm = ET.SubElement(doc, "Placemark")
    ET.SubElement(pm, "name").text = name
    if f.times is not None and f.kind != "MultiPoint":
        _time(pm, np.asarray(f.times, dtype=float))
    ET.SubElement(pm, "styleUrl").text = f"#{f.kind}"
    if f.properties:
        ext = ET.SubElement(pm, "ExtendedData")
        for k, v in f.properties.items():
            ET.SubElement(ET.SubElement(ext, "Data", name=str(k)), "value").text = _text(v)
    return pm


def _text(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return f"{float(value):.10g}"
    if isinstance(value, str):
        return value
    return json.dumps(value, default=str)


def dumps(
    features: Sequence[GeoFeature],
    *,
    name: str = "usblkit",
    description: str = "",
    metadata: Mapping[str, Any] | None = None,
) -> str:
    """KML text of ``features`` in one ``Document``.

    Parameters
    ----------
    features : sequence of GeoFeature
    name, description : str
        The document's name and description.
    metadata : mapping, optional
        Provenance, as the document's ``ExtendedData``.
    """
    if not features:
        raise ValueError("a KML export needs at least one feature; got none")
    root = ET.Element("kml", xmlns=KML_NAMESPACE)
    doc = ET.SubElement(root, "Document")
    ET.SubElement(doc, "name").text = name
    if description:
        ET.SubElement(doc, "description").text = description
    for kind, (colour, width) in _STYLES.items():
        st = ET.SubElement(doc, "Style", id=kind)
        ls = ET.SubElement(st, "LineStyle")
        ET.SubElement(ls, "color").text = colour
        ET.SubElement(ls, "width").text = f"{width:g}"
        ps = ET.SubElement(st, "PolyStyle")
        ET.SubElement(ps, "color").text = "40" + colour[2:]
    if metadata:
        ext = ET.SubElement(doc, "ExtendedData")
        for k, v in metadata.items():
            ET.SubElement(ET.SubElement(ext, "Data", name=str(k)), "value").text = _text(v)
    for f in features:
        if f.kind == "MultiPoint" and f.times is not None:  # one timed Placemark per point
            c = np.asarray(f.coordinates, dtype=float)
            for i, (row, t) in enumerate(zip(c, np.asarray(f.times, dtype=float), strict=True)):
                point = GeoFeature(f.name, "Point", row[None, :], f.properties, np.array([t]))
                _geometry(_placemark(doc, point, f"{f.name} {i}"), point)
            continue
        _geometry(_placemark(doc, f, f.name), f)
    buf = io.BytesIO()
    ET.ElementTree(root).write(buf, encoding="UTF-8", xml_declaration=True)
    return buf.getvalue().decode("utf-8") + "\n"
