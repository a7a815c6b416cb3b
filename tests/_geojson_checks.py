"""RFC 7946 checks of a parsed GeoJSON FeatureCollection (shared by the format and CLI tests)."""

from __future__ import annotations

from typing import Any

import numpy as np


def check_rfc7946(fc: dict[str, Any]) -> None:
    """The RFC 7946 rules the writer promises, checked on the parsed JSON."""
    assert fc["type"] == "FeatureCollection"
    assert "crs" not in fc  # §4: no crs member
    w, s, e, n = fc["bbox"]
    assert -180 <= w <= e <= 180
    assert -90 <= s <= n <= 90
    for f in fc["features"]:
        assert f["type"] == "Feature"
        assert isinstance(f["properties"], dict)
        g = f["geometry"]
        coords = {
            "Point": lambda c: [c],
            "MultiPoint": lambda c: c,
            "LineString": lambda c: c,
            "Polygon": lambda c: c[0],
        }[g["type"]](g["coordinates"])
        arr = np.array(coords, dtype=float)
        assert arr.shape[1] in (2, 3)
        assert np.all((w - 1e-9 <= arr[:, 0]) & (arr[:, 0] <= e + 1e-9))  # longitude first
        assert np.all((s - 1e-9 <= arr[:, 1]) & (arr[:, 1] <= n + 1e-9))
        if g["type"] == "LineString":
            assert len(coords) >= 2
        if g["type"] == "Polygon":
            assert len(g["coordinates"]) == 1
            assert coords[0] == coords[-1]  # §3.1.6: closed
            assert len(coords) >= 4
            x, y = arr[:, 0], arr[:, 1]
            signed_area = 0.5 * np.sum(x[:-1] * y[1:] - x[1:] * y[:-1])
            assert signed_area > 0  # exterior ring counter-clockwise (right-hand rule)
