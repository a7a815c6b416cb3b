"""GeoJSON (RFC 7946) text of :class:`~usblkit.formats.features.GeoFeature` lists.

What RFC 7946 asks and this writer does:

* positions are ``[longitude, latitude]`` in decimal degrees of WGS-84 (§3.1.1, §4), with a third
  element, the height above the ellipsoid in metres, only for a geometry with a non-zero height
  (an AUV under water: minus its depth); 9 decimals (0.1 mm), beyond the 6-7 the RFC suggests
  (§11.2) because a USBL fix of a few centimetres must survive the file;
* no ``crs`` member (§4); polygon rings closed and counter-clockwise (§3.1.6);
* a ``bbox`` of the collection (§5), ``[west, south, east, north]``;
* extra information as a foreign member ``usblkit`` of the collection (§6.1: provenance) and in
  each feature's ``properties``, whose numeric keys carry their unit.

Not handled: geometries crossing the antimeridian are not cut (§3.1.9); the local frames of this
package span kilometres, so this only matters for an origin within a few km of ±180°.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.formats.features import GeoFeature

__all__ = ["dumps", "feature_collection"]

_DIGITS = 9


def _positions(llh: FloatArray, with_height: bool) -> list[list[float]]:
    lon = np.round(np.degrees(llh[:, 1]), _DIGITS)
    lat = np.round(np.degrees(llh[:, 0]), _DIGITS)
    if with_height:
        h = np.round(llh[:, 2], 4)
        return np.column_stack([lon, lat, h]).tolist()
    return np.column_stack([lon, lat]).tolist()


def _geometry(f: GeoFeature) -> dict[str, Any]:
    c = np.asarray(f.coordinates, dtype=float)
    pos = _positions(c, bool(np.any(np.abs(c[:, 2]) > 5e-5)))
    coords: Any
    if f.kind == "Point":
        coords = pos[0]
    elif f.kind == "Polygon":
        pos[-1] = pos[0]  # closed after rounding too
        coords = [pos]
    else:
        coords = pos
    return {"type": f.kind, "coordinates": coords}


def _clean(value: Any) -> Any:
    """JSON-ready: NumPy scalars to Python, non-finite floats to None (RFC 8259 has no NaN)."""
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        return _clean(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def feature_collection(
    features: Sequence[GeoFeature], *, metadata: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The GeoJSON FeatureCollection object (a dict) of ``features``.

    Parameters
    ----------
    features : sequence of GeoFeature
    metadata : mapping, optional
        Stored as the foreign member ``usblkit`` (provenance: scenario, seed, version).
    """
    if not features:
        raise ValueError("a GeoJSON export needs at least one feature; got none")
    out_features = []
    for i, f in enumerate(features):
        props = {"name": f.name, **_clean(dict(f.properties))}
        out_features.append(
            {"type": "Feature", "id": i, "geometry": _geometry(f), "properties": props}
        )
    allc = np.concatenate([np.asarray(f.coordinates, dtype=float) for f in features])
    lon, lat = np.degrees(allc[:, 1]), np.degrees(allc[:, 0])
    bbox = [float(np.round(v, _DIGITS)) for v in (lon.min(), lat.min(), lon.max(), lat.max())]
    fc: dict[str, Any] = {"type": "FeatureCollection", "bbox": bbox, "features": out_features}
    if metadata:
        fc["usblkit"] = _clean(dict(metadata))
    return fc


def dumps(features: Sequence[GeoFeature], *, metadata: Mapping[str, Any] | None = None) -> str:
    """GeoJSON text (UTF-8, no NaN) of ``features``; see :func:`feature_collection`."""
    return json.dumps(feature_collection(features, metadata=metadata), allow_nan=False) + "\n"
