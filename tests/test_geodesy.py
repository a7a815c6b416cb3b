"""usblkit.geodesy: ENU and UTM through PROJ, checked against textbook formulas and finite
differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from usblkit import geodesy
from usblkit.geodesy import GeodeticOrigin

A = 6378137.0  # WGS-84 semi-major axis [m]
F = 1.0 / 298.257223563  # WGS-84 flattening
E2 = F * (2.0 - F)


def ecef(lat, lon, h):
    """Geodetic -> Earth-centred Cartesian, the textbook closed form (prime vertical N)."""
    N = A / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    return np.stack(
        [
            (N + h) * np.cos(lat) * np.cos(lon),
            (N + h) * np.cos(lat) * np.sin(lon),
            (N * (1.0 - E2) + h) * np.sin(lat),
        ],
        axis=-1,
    )


def enu_by_rotation(lat, lon, h, o: GeodeticOrigin):
    sl, cl = math.sin(o.longitude), math.cos(o.longitude)
    sp, cp = math.sin(o.latitude), math.cos(o.latitude)
    Rot = np.array([[-sl, cl, 0.0], [-sp * cl, -sp * sl, cp], [cp * cl, cp * sl, sp]])
    d = ecef(lat, lon, h) - ecef(o.latitude, o.longitude, o.height)
    return d @ Rot.T


ORIGINS = [
    GeodeticOrigin.from_degrees(43.2, 5.35, 0.0),  # Marseille
    GeodeticOrigin.from_degrees(-33.9, 18.4, 12.0),  # Cape Town, a geoid height
    GeodeticOrigin.from_degrees(78.2, 15.6),  # Svalbard
    GeodeticOrigin.from_degrees(0.0, 179.99),  # equator, next to the antimeridian
]


@pytest.mark.parametrize("origin", ORIGINS)
def test_enu_equals_the_rotation_of_earth_centred_coordinates(origin):
    rng = np.random.default_rng(3)
    lat = origin.latitude + rng.uniform(-0.01, 0.01, 50)
    lon = origin.longitude + rng.uniform(-0.01, 0.01, 50)
    lon = (lon + math.pi) % (2 * math.pi) - math.pi
    h = rng.uniform(-1000.0, 50.0, 50)
    got = geodesy.enu_from_geodetic(lat, lon, h, origin=origin)
    assert_allclose(got, enu_by_rotation(lat, lon, h, origin), atol=1e-6, rtol=0)
    back = geodesy.geodetic_from_enu(got, origin=origin)
    assert_allclose(back[..., 0], lat, atol=1e-12, rtol=0)
    assert_allclose(back[..., 1], lon, atol=1e-12, rtol=0)
    assert_allclose(back[..., 2], h, atol=1e-6, rtol=0)


def test_origin_maps_to_zero_and_depth_is_minus_up():
    o = ORIGINS[0]
    assert_allclose(
        geodesy.enu_from_geodetic(o.latitude, o.longitude, 0.0, origin=o), 0.0, atol=1e-9
    )
    lat, lon, h = geodesy.geodetic_from_enu([0.0, 0.0, -800.0], origin=o)
    assert_allclose([lat, lon, h], [o.latitude, o.longitude, -800.0], atol=1e-9)


def test_north_step_is_the_meridian_arc():
    """A small northward step d_phi moves north by M d_phi, M the meridian radius of curvature."""
    o = ORIGINS[0]
    dphi = 1e-6
    M = A * (1 - E2) / (1 - E2 * math.sin(o.latitude) ** 2) ** 1.5
    e, n, _ = geodesy.enu_from_geodetic(o.latitude + dphi, o.longitude, 0.0, origin=o)
    assert_allclose(n, M * dphi, rtol=1e-6)
    assert abs(e) < 1e-9


@pytest.mark.parametrize("origin", ORIGINS[:3])
def test_enu_convergence_by_finite_differences(origin):
    """Step north along the meridian; the ENU direction of that step is true north."""
    rng = np.random.default_rng(5)
    lat = origin.latitude + rng.uniform(-0.02, 0.02, 20)
    lon = origin.longitude + rng.uniform(-0.05, 0.05, 20)
    d = 1e-7
    p0 = geodesy.enu_from_geodetic(lat - d, lon, 0.0, origin=origin)
    p1 = geodesy.enu_from_geodetic(lat + d, lon, 0.0, origin=origin)
    step = p1 - p0
    azimuth_of_true_north = np.arctan2(step[:, 0], step[:, 1])
    gamma = geodesy.enu_convergence(lat, lon, origin=origin)
    assert_allclose(gamma, -azimuth_of_true_north, atol=1e-8)
    # sanity: sign and size ≈ Δλ sin φ
    assert_allclose(gamma, (lon - origin.longitude) * np.sin(lat), rtol=2e-2, atol=1e-7)


@pytest.mark.parametrize(
    ("lat_deg", "lon_deg", "epsg"),
    [
        (43.2, 5.35, 32631),
        (60.39, 5.32, 32632),  # Bergen: the Norway exception (standard zone would be 31)
        (78.2, 15.6, 32633),  # Svalbard: zone 33X
        (-33.9, 18.4, 32734),
        (10.0, -63.0, 32620),
        (10.0, -60.0, 32621),  # on a boundary: the zone to the east
        (75.0, 10.0, 32633),  # Svalbard: 9-21 E is zone 33
        (-79.0, 179.9, 32760),
    ],
)
def test_utm_zone_and_round_trip(lat_deg, lon_deg, epsg):
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    assert geodesy.utm_epsg(lat, lon) == epsg
    en = geodesy.utm_from_geodetic(lat, lon, epsg=epsg)
    assert 1e5 < en[0] < 9e5
    back = geodesy.geodetic_from_utm(en, epsg=epsg)
    assert_allclose(back, [lat, lon], atol=1e-12)


@pytest.mark.parametrize(
    ("lat_deg", "lon_deg", "epsg"), [(43.2, 5.35, 32631), (-33.9, 18.4, 32734)]
)
def test_utm_convergence_by_finite_differences(lat_deg, lon_deg, epsg):
    rng = np.random.default_rng(11)
    lat = math.radians(lat_deg) + rng.uniform(-0.02, 0.02, 10)
    lon = math.radians(lon_deg) + rng.uniform(-0.04, 0.04, 10)
    d = 1e-7
    step = geodesy.utm_from_geodetic(lat + d, lon, epsg=epsg) - geodesy.utm_from_geodetic(
        lat - d, lon, epsg=epsg
    )
    gamma = geodesy.utm_convergence(lat, lon, epsg=epsg)
    assert_allclose(gamma, -np.arctan2(step[:, 0], step[:, 1]), atol=1e-8)
    # east of the central meridian: grid north lies east of true north in the north, west in the
    # south (the sign of sin φ)
    cm = math.radians(-183.0 + 6.0 * (epsg % 100))
    assert np.all(np.sign(gamma) == np.sign((lon - cm) * np.sin(lat)))


@settings(max_examples=50, deadline=None)
@given(st.floats(-math.pi, math.pi * (1 - 1e-12)))
def test_heading_and_yaw_are_inverse(yaw):
    heading = geodesy.heading_from_yaw(yaw)
    assert 0.0 <= heading < 2 * math.pi
    assert_allclose(geodesy.yaw_from_heading(heading), yaw, atol=1e-12)


def test_heading_conventions():
    assert_allclose(
        geodesy.heading_from_yaw([0.0, math.pi / 2, math.pi]), [math.pi / 2, 0.0, 1.5 * math.pi]
    )
    assert_allclose(geodesy.yaw_from_heading(math.pi / 2), 0.0, atol=1e-15)  # east


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((91.0, 0.0), "latitude_deg must be in \\[-90, 90\\] deg; got 91"),
        ((0.0, -181.0), "longitude_deg must be in \\[-180, 180\\] deg; got -181"),
    ],
)
def test_bad_origin_names_the_field(args, match):
    with pytest.raises(ValueError, match=match):
        GeodeticOrigin.from_degrees(*args)


def test_bad_inputs():
    o = ORIGINS[0]
    with pytest.raises(ValueError, match="latitude must be in"):
        geodesy.enu_from_geodetic(2.0, 0.0, 0.0, origin=o)
    with pytest.raises(ValueError, match="epsg must be"):
        geodesy.utm_from_geodetic(0.1, 0.1, epsg=4326)
    with pytest.raises(ValueError, match="latitude must be in"):
        geodesy.utm_epsg(math.radians(85.0), 0.0)


def test_true_to_frame_turns_bearings_by_the_convergence():
    gamma = 0.3
    v = geodesy.true_to_frame([[0.0, 1.0]], gamma)  # true north
    # the frame's bearing of true north is -gamma (clockwise positive): east component -sin
    assert_allclose(v, [[-math.sin(gamma), math.cos(gamma)]], atol=1e-15)
    back = geodesy.true_to_frame(v, -gamma)
    assert_allclose(back, [[0.0, 1.0]], atol=1e-15)


def test_offset_against_true_north_lands_where_proj_puts_it():
    """A point 100 m true-north of a USV 5 km east of the origin, placed with the frame's axes
    turned by the convergence, is where PROJ puts the point 100 m north along the meridian."""
    o = ORIGINS[0]
    usv_lon = o.longitude + 5000.0 / (6.37e6 * math.cos(o.latitude))
    M = A * (1 - E2) / (1 - E2 * math.sin(o.latitude) ** 2) ** 1.5
    p0 = geodesy.enu_from_geodetic(o.latitude, usv_lon, 0.0, origin=o)
    p1 = geodesy.enu_from_geodetic(o.latitude + 100.0 / M, usv_lon, 0.0, origin=o)
    gamma = geodesy.enu_convergence(o.latitude, usv_lon, origin=o)
    placed = p0[:2] + geodesy.true_to_frame([0.0, 100.0], gamma)
    assert_allclose(placed, p1[:2], atol=2e-3)  # the meridian's curvature over 100 m
    assert np.linalg.norm(p0[:2] + [0.0, 100.0] - p1[:2]) > 0.05  # without it: 5 cm off
