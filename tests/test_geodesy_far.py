"""Local <-> geodetic far from the origin, against an independent PROJ pipeline.

The reference is built from different PROJ pieces than :mod:`usblkit.geodesy` uses: the
EPSG:4979 -> EPSG:4978 (geographic 3-D -> geocentric) CRS transformation, the ENU rotation
written out here with NumPy, and :class:`pyproj.Geod` to place points on the ellipsoid at a
geodesic distance and to measure the horizontal error.
"""

from __future__ import annotations

import math

import numpy as np
import pyproj
import pytest

from usblkit import geodesy

GEOD = pyproj.Geod(ellps="WGS84")
TO_ECEF = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
ORIGIN = geodesy.GeodeticOrigin.from_degrees(43.1, 5.4)
DISTANCES_KM = (1.0, 10.0, 100.0, 300.0)
AZIMUTHS = np.arange(0.0, 360.0, 30.0)


def _reference_enu(lat_deg, lon_deg, h, origin):
    """ENU of geodetic points by EPSG:4978 and a hand-written rotation (not PROJ topocentric)."""
    x, y, z = TO_ECEF.transform(lon_deg, lat_deg, h)
    lat0, lon0 = math.degrees(origin.latitude), math.degrees(origin.longitude)
    x0, y0, z0 = TO_ECEF.transform(lon0, lat0, origin.height)
    p, l = origin.latitude, origin.longitude
    rot = np.array(
        [
            [-math.sin(l), math.cos(l), 0.0],
            [-math.sin(p) * math.cos(l), -math.sin(p) * math.sin(l), math.cos(p)],
            [math.cos(p) * math.cos(l), math.cos(p) * math.sin(l), math.sin(p)],
        ]
    )
    d = np.stack([np.asarray(x) - x0, np.asarray(y) - y0, np.asarray(z) - z0], axis=-1)
    return d @ rot.T


def _surface_points(distance_km):
    lat0, lon0 = math.degrees(ORIGIN.latitude), math.degrees(ORIGIN.longitude)
    n = AZIMUTHS.size
    lon, lat, _ = GEOD.fwd(
        np.full(n, lon0), np.full(n, lat0), AZIMUTHS, np.full(n, distance_km * 1e3)
    )
    return np.asarray(lat), np.asarray(lon)


@pytest.mark.parametrize("distance_km", DISTANCES_KM)
def test_local_from_geodetic_matches_the_reference(distance_km):
    lat, lon = _surface_points(distance_km)
    got = geodesy.local_from_geodetic(np.radians(lat), np.radians(lon), origin=ORIGIN)
    ref = _reference_enu(lat, lon, np.zeros(lat.size), ORIGIN)[:, :2]
    assert np.max(np.abs(got - ref)) <= 1e-3


@pytest.mark.parametrize("distance_km", DISTANCES_KM)
def test_geodetic_from_local_is_exact_on_the_surface(distance_km):
    lat, lon = _surface_points(distance_km)
    en = _reference_enu(lat, lon, np.zeros(lat.size), ORIGIN)[:, :2]
    llh = geodesy.geodetic_from_local(en, origin=ORIGIN)
    _, _, dist = GEOD.inv(lon, lat, np.degrees(llh[:, 1]), np.degrees(llh[:, 0]))
    assert np.max(np.abs(dist)) <= 1e-3
    assert np.max(np.abs(llh[:, 2])) <= 1e-3


@pytest.mark.parametrize("distance_km", DISTANCES_KM)
def test_geodetic_from_local_below_the_surface(distance_km):
    """A point at depth d: same latitude/longitude as the surface point, height -d."""
    lat, lon = _surface_points(distance_km)
    en = _reference_enu(lat, lon, np.zeros(lat.size), ORIGIN)[:, :2]
    llh = geodesy.geodetic_from_local(en, origin=ORIGIN, height=-800.0)
    _, _, dist = GEOD.inv(lon, lat, np.degrees(llh[:, 1]), np.degrees(llh[:, 0]))
    assert np.max(np.abs(dist)) <= 1e-3
    assert np.allclose(llh[:, 2], -800.0, atol=1e-3)


def test_dropping_the_up_coordinate_is_what_was_wrong():
    """The old conversion (u = 0) is off by about d^3 / 2R^2: 12 m at 100 km (the defect)."""
    lat, lon = _surface_points(100.0)
    en = _reference_enu(lat, lon, np.zeros(lat.size), ORIGIN)[:, :2]
    old = geodesy.geodetic_from_enu(np.column_stack([en, np.zeros(lat.size)]), origin=ORIGIN)
    _, _, dist = GEOD.inv(lon, lat, np.degrees(old[:, 1]), np.degrees(old[:, 0]))
    assert 5.0 < np.max(np.abs(dist)) < 20.0


@pytest.mark.parametrize("distance_km", DISTANCES_KM)
def test_geodetic_offset_at_a_far_station(distance_km):
    """An offset (e, n, u) at a station = the reference ENU of the result at that station."""
    lat, lon = _surface_points(distance_km)
    rng = np.random.default_rng(7)
    off = np.column_stack([rng.uniform(-800, 800, lat.size), rng.uniform(-800, 800, lat.size),
                           rng.uniform(-900, 0, lat.size)])  # fmt: skip
    got = geodesy.geodetic_offset(np.radians(lat), np.radians(lon), np.zeros(lat.size), off)
    for i in range(lat.size):  # a short loop over stations: one reference frame each
        station = geodesy.GeodeticOrigin(math.radians(lat[i]), math.radians(lon[i]))
        ref = _reference_enu(np.degrees(got[i, 0]), np.degrees(got[i, 1]), got[i, 2], station)
        assert np.max(np.abs(ref - off[i])) <= 1e-3
