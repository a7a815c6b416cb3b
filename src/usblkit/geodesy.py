r"""Geodetic frames: WGS-84 latitude/longitude/height, a local east-north-up frame, UTM.

Every simulation of this package runs in a local Cartesian frame. This module ties that frame
to the Earth so that a mission can be planned from GNSS coordinates and its results shown in a
GIS or handed to an autopilot. All transformations go through PROJ (:mod:`pyproj`); nothing
here is hand-written geodesy except the definition of the angles between north directions,
which follows from the rotation that defines the east-north-up frame (and is tested against
PROJ by finite differences).

Conventions
-----------
* **Geodetic coordinates**: WGS-84 (EPSG:4979) latitude :math:`\varphi` and longitude
  :math:`\lambda` in **radians** (degrees only at the CLI and file edges), ellipsoidal height
  :math:`h` [m].
* **Local frame** (:class:`GeodeticOrigin`): the topocentric east-north-up (ENU) frame of PROJ's
  ``topocentric`` conversion at the origin :math:`(\varphi_0, \lambda_0, h_0)`: x east, y north
  (true north *at the origin*), z up along the ellipsoid normal of the origin. It is exact in 3-D
  (a rotation and translation of Earth-centred Cartesian coordinates):

  .. math::
      \begin{bmatrix} e \\ n \\ u \end{bmatrix} =
      \begin{bmatrix} -\sin\lambda_0 & \cos\lambda_0 & 0 \\
      -\sin\varphi_0\cos\lambda_0 & -\sin\varphi_0\sin\lambda_0 & \cos\varphi_0 \\
      \cos\varphi_0\cos\lambda_0 & \cos\varphi_0\sin\lambda_0 & \sin\varphi_0 \end{bmatrix}
      (\mathbf X(\varphi, \lambda, h) - \mathbf X(\varphi_0, \lambda_0, h_0)).

* **Depth** is positive down: a point of the simulation at :math:`(x, y, \text{depth})` is the ENU
  point :math:`(x, y, -\text{depth})`. The tangent plane rises above the curved sea surface by
  :math:`d^2 / 2R` at a distance d from the origin (8 cm at 1 km, 0.7 m at 3 km), which is the
  difference between this depth and the depth below the sea surface there.
* **Local horizontal coordinates** (:func:`local_from_geodetic`, :func:`geodetic_from_local`):
  a point of the sea surface (ellipsoidal height :math:`h`, by default :math:`h_0`) is given in
  the local frame by the east and north of its ENU coordinates; its up coordinate is the
  surface's drop below the tangent plane (:math:`\approx -d^2/2R`). The inverse solves the
  3-D transform for the up coordinate that puts the point back at height :math:`h`, so the
  round trip is exact (to PROJ's precision, 1e-9 m) at any distance from the origin. Dropping
  that up coordinate (taking u = 0) would put the point :math:`d^2/2R` above the surface and
  move it horizontally by :math:`\approx d^3/2R^2`: 1.2 cm at 10 km, 12 m at 100 km.
* **Offsets at a vehicle** (:func:`geodetic_offset`): an east-north-up offset measured at a
  point (a USBL fix against true north at the USV) is applied in that point's own topocentric
  frame, through Earth-centred coordinates, not added in the origin's frame (whose axes turn by
  :math:`d/R` away from the origin).
* **Yaw and heading**: the simulation's yaw :math:`\psi` is counter-clockwise from +x (east);
  a navigation heading :math:`H` is clockwise from north: :math:`H = \pi/2 - \psi`
  (:func:`heading_from_yaw`). GNSS/gyro headings (NMEA ``HDT``/``THS``) are *true* headings,
  from true north at the vehicle.
* **Convergence**: the angle :math:`\gamma` from true north to the grid's north, clockwise
  positive (grid bearing = true bearing − :math:`\gamma`). For UTM it is PROJ's meridian
  convergence (:func:`utm_convergence`); for the ENU frame, whose north is true north only at
  the origin, it follows from the rotation above (:func:`enu_convergence`):

  .. math::
      \gamma = \operatorname{atan2}\bigl(\sin\varphi \sin\Delta\lambda,\;
      \sin\varphi\sin\varphi_0\cos\Delta\lambda + \cos\varphi\cos\varphi_0\bigr),
      \quad \Delta\lambda = \lambda - \lambda_0,

  the azimuth (clockwise) of true north at the point, as seen in the ENU frame, with its sign
  flipped. It is :math:`\approx \Delta\lambda \sin\varphi`: 1.6e-4 rad (0.009°) 1 km east of an
  origin at 45° N.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pyproj

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_range

__all__ = [
    "GeodeticOrigin",
    "enu_convergence",
    "enu_from_geodetic",
    "geodetic_from_enu",
    "geodetic_from_local",
    "geodetic_offset",
    "geodetic_from_utm",
    "heading_from_yaw",
    "local_from_geodetic",
    "true_to_frame",
    "utm_convergence",
    "utm_epsg",
    "utm_from_geodetic",
    "yaw_from_heading",
]

_HALF_PI = 0.5 * math.pi


def _check_latitude(name: str, value: ArrayLike) -> FloatArray:
    return check_range(name, value, lo=-_HALF_PI, hi=_HALF_PI, unit="rad")


def _check_longitude(name: str, value: ArrayLike) -> FloatArray:
    return check_range(name, value, lo=-math.pi, hi=math.pi, unit="rad")


@dataclass(frozen=True)
class GeodeticOrigin:
    """The origin of a local east-north-up frame on WGS-84.

    Attributes
    ----------
    latitude : float
        Geodetic latitude phi_0 [rad], in [-pi/2, pi/2].
    longitude : float
        Longitude lambda_0 [rad], in [-pi, pi].
    height : float
        Ellipsoidal height h_0 [m] of the frame's origin (the sea surface there: 0 on the
        ellipsoid, or the geoid undulation for mean sea level).
    """

    latitude: float
    longitude: float
    height: float = 0.0

    def __post_init__(self) -> None:
        _check_latitude("origin latitude", self.latitude)
        _check_longitude("origin longitude", self.longitude)
        check_range("origin height", self.height, lo=-1e4, hi=1e5, unit="m")

    @classmethod
    def from_degrees(
        cls, latitude_deg: float, longitude_deg: float, height_m: float = 0.0
    ) -> GeodeticOrigin:
        """An origin from degrees (the file and CLI edge); range-checked in degrees."""
        check_range("latitude_deg", latitude_deg, lo=-90.0, hi=90.0, unit="deg")
        check_range("longitude_deg", longitude_deg, lo=-180.0, hi=180.0, unit="deg")
        return cls(math.radians(latitude_deg), math.radians(longitude_deg), float(height_m))


@functools.lru_cache(maxsize=32)
def _topocentric(latitude: float, longitude: float, height: float) -> pyproj.Transformer:
    """Geodetic (lon, lat [rad], h [m]) -> ENU [m] at the origin, as one PROJ pipeline."""
    pipe = (
        "+proj=pipeline +step +proj=cart +ellps=WGS84 "
        f"+step +proj=topocentric +ellps=WGS84 +lat_0={math.degrees(latitude)!r} "
        f"+lon_0={math.degrees(longitude)!r} +h_0={height!r}"
    )
    return pyproj.Transformer.from_pipeline(pipe)


def enu_from_geodetic(
    latitude: ArrayLike, longitude: ArrayLike, height: ArrayLike, *, origin: GeodeticOrigin
) -> FloatArray:
    """East-north-up coordinates of geodetic points in the frame at ``origin``.

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        WGS-84 geodetic latitude and longitude [rad] (broadcast together).
    height : array_like, shape (...)
        Ellipsoidal height [m] (minus the depth for a point under water).
    origin : GeodeticOrigin
        The frame's origin.

    Returns
    -------
    ndarray, shape (..., 3)
        (east, north, up) [m], PROJ ``topocentric`` (module docstring).
    """
    lat = _check_latitude("latitude", latitude)
    lon = _check_longitude("longitude", longitude)
    h = as_float_array("height", height)
    lat, lon, h = np.broadcast_arrays(lat, lon, h)
    t = _topocentric(origin.latitude, origin.longitude, origin.height)
    e, n, u = t.transform(lon, lat, h, radians=True)
    return np.stack(np.broadcast_arrays(e, n, u), axis=-1).astype(float)


def geodetic_from_enu(enu: ArrayLike, *, origin: GeodeticOrigin) -> FloatArray:
    """Geodetic coordinates of east-north-up points (inverse of :func:`enu_from_geodetic`).

    Parameters
    ----------
    enu : array_like, shape (..., 3)
        (east, north, up) [m] in the frame at ``origin``; up = -depth under water.
    origin : GeodeticOrigin

    Returns
    -------
    ndarray, shape (..., 3)
        (latitude [rad], longitude [rad], ellipsoidal height [m]).
    """
    p = check_last_axis("enu", as_float_array("enu", enu), 3)
    t = _topocentric(origin.latitude, origin.longitude, origin.height)
    lon, lat, h = t.transform(
        p[..., 0],
        p[..., 1],
        p[..., 2],
        radians=True,
        direction=pyproj.enums.TransformDirection.INVERSE,
    )
    return np.stack(np.broadcast_arrays(lat, lon, h), axis=-1).astype(float)


def _enu_rotation(latitude: FloatArray, longitude: FloatArray) -> FloatArray:
    """The rotation ECEF -> ENU at points (rows e, n, u; module docstring), shape (..., 3, 3)."""
    sp, cp = np.sin(latitude), np.cos(latitude)
    sl, cl = np.sin(longitude), np.cos(longitude)
    z = np.zeros_like(sp)
    return np.stack(
        [
            np.stack([-sl, cl, z], axis=-1),
            np.stack([-sp * cl, -sp * sl, cp], axis=-1),
            np.stack([cp * cl, cp * sl, sp], axis=-1),
        ],
        axis=-2,
    )


@functools.lru_cache(maxsize=1)
def _cart() -> pyproj.Transformer:
    """Geodetic (lon, lat [rad], h [m]) -> Earth-centred Cartesian (WGS-84) [m]."""
    return pyproj.Transformer.from_pipeline("+proj=pipeline +step +proj=cart +ellps=WGS84")


def local_from_geodetic(
    latitude: ArrayLike, longitude: ArrayLike, *, origin: GeodeticOrigin
) -> FloatArray:
    """Local horizontal coordinates (east, north) of sea-surface points (module docstring).

    The east and north of :func:`enu_from_geodetic` at the origin's height h_0.

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        [rad].
    origin : GeodeticOrigin

    Returns
    -------
    ndarray, shape (..., 2)
        (east, north) [m].
    """
    return enu_from_geodetic(latitude, longitude, origin.height, origin=origin)[..., :2]


def geodetic_from_local(
    east_north: ArrayLike, *, origin: GeodeticOrigin, height: ArrayLike | None = None
) -> FloatArray:
    r"""Geodetic coordinates of local horizontal coordinates, exactly (module docstring).

    The sea-surface point (ellipsoidal height :math:`h_0`) whose ENU east and north are
    ``east_north``, by Newton's iteration on the up coordinate u of the 3-D topocentric
    transform,

    .. math::
        u_0 = -\frac{e^2 + n^2}{2R}, \quad
        u_{i+1} = u_i - \frac{h(e, n, u_i) - h_0}{\hat u_0 \cdot \hat\nu_i},

    with :math:`\hat\nu_i` the ellipsoid normal at the current point, until every height is
    within 1e-7 m of :math:`h_0` (three steps at 300 km). The inverse of
    :func:`local_from_geodetic`. A point at depth d below that surface point has the same
    latitude and longitude and the height :math:`h_0 - d` (``height``).

    Parameters
        ----------
        east_north : array_like, shape (..., 2)
            (east, north) [m] in the frame at ``origin``.
        origin : GeodeticOrigin
        height : array_like, shape (...), optional
            Ellipsoidal height [m] written for the points; default the origin's (the surface).

        Returns
        -------
        ndarray, shape (..., 3)
            (latitude [rad], longitude [rad], ellipsoidal height [m]).
    """
    en = check_last_axis("east_north", as_float_array("east_north", east_north), 2)
    e, n = en[..., 0], en[..., 1]
    h0 = origin.height
    u = -(e * e + n * n) / (2.0 * 6371008.8)
    t = _topocentric(origin.latitude, origin.longitude, h0)
    inv = pyproj.enums.TransformDirection.INVERSE
    up0 = _enu_rotation(np.asarray(origin.latitude), np.asarray(origin.longitude))[2]
    for _ in range(8):
        lon, lat, h = (
            np.asarray(v, dtype=float) for v in t.transform(e, n, u, radians=True, direction=inv)
        )
        err = h - h0
        if not np.any(np.abs(err) > 1e-7):
            break
        normal = _enu_rotation(lat, lon)[..., 2, :]
        u = u - err / (normal @ up0)
    hh = np.broadcast_to(as_float_array("height", h0 if height is None else height), lat.shape)
    return np.stack(np.broadcast_arrays(lat, lon, hh), axis=-1).astype(float)


def geodetic_offset(
    latitude: ArrayLike, longitude: ArrayLike, height: ArrayLike, offset: ArrayLike
) -> FloatArray:
    r"""The point at an east-north-up offset from a station, in the station's own frame.

    .. math::
        \mathbf X = \mathbf X(\varphi, \lambda, h) + R(\varphi, \lambda)^\mathsf{T} (e, n, u),

    with R the rotation of the module docstring at the station, through PROJ's Earth-centred
    Cartesian conversion both ways (exact in 3-D; batched: one station per offset).

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        Stations [rad].
    height : array_like, shape (...)
        Their ellipsoidal heights [m].
    offset : array_like, shape (..., 3)
        (east, north, up) [m] against true north at each station.

    Returns
    -------
    ndarray, shape (..., 3)
        (latitude [rad], longitude [rad], ellipsoidal height [m]) of the offset points.
    """
    lat = _check_latitude("latitude", latitude)
    lon = _check_longitude("longitude", longitude)
    h = as_float_array("height", height)
    d = check_last_axis("offset", as_float_array("offset", offset), 3)
    lat, lon, h = np.broadcast_arrays(lat, lon, h)
    c = _cart()
    x, y, z = (np.asarray(v, dtype=float) for v in c.transform(lon, lat, h, radians=True))
    rot = _enu_rotation(lat, lon)
    dx = np.einsum("...ji,...j->...i", rot, d)
    lo, la, hh = c.transform(
        x + dx[..., 0], y + dx[..., 1], z + dx[..., 2], radians=True,
        direction=pyproj.enums.TransformDirection.INVERSE,
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(la, lo, hh), axis=-1).astype(float)


def enu_convergence(
    latitude: ArrayLike, longitude: ArrayLike, *, origin: GeodeticOrigin
) -> FloatArray:
    r"""Angle from true north to the ENU frame's north at a point, clockwise positive [rad].

    .. math::
        \gamma = \operatorname{atan2}(\sin\varphi\sin\Delta\lambda,\;
        \sin\varphi\sin\varphi_0\cos\Delta\lambda + \cos\varphi\cos\varphi_0)

    (module docstring). The frame yaw of a true heading H is then
    :math:`\psi = \pi/2 - (H - \gamma)`.

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        Point [rad].
    origin : GeodeticOrigin

    Returns
    -------
    ndarray, shape (...)
        gamma [rad]; 0 at the origin and on its meridian.
    """
    lat = _check_latitude("latitude", latitude)
    dlon = _check_longitude("longitude", longitude) - origin.longitude
    s, s0, c0 = np.sin(lat), math.sin(origin.latitude), math.cos(origin.latitude)
    return np.asarray(
        np.arctan2(s * np.sin(dlon), s * s0 * np.cos(dlon) + np.cos(lat) * c0), dtype=float
    )


def true_to_frame(east_north: ArrayLike, convergence: ArrayLike) -> FloatArray:
    r"""A horizontal vector given against true north, in the axes of a grid of convergence γ.

    A bearing β from true north is β − γ from the grid's north, so the vector turns
    counter-clockwise by γ: :math:`e' = e\cos\gamma - n\sin\gamma`,
    :math:`n' = e\sin\gamma + n\cos\gamma`. The inverse is ``true_to_frame(v, -γ)``.

    Parameters
    ----------
    east_north : array_like, shape (..., 2)
        (east, north) against true north [m].
    convergence : array_like, shape (...)
        γ [rad] (:func:`enu_convergence` or :func:`utm_convergence`).

    Returns
    -------
    ndarray, shape (..., 2)
    """
    v = check_last_axis("east_north", as_float_array("east_north", east_north), 2)
    g = as_float_array("convergence", convergence)
    c, s = np.cos(g), np.sin(g)
    e, n = v[..., 0], v[..., 1]
    return np.stack([e * c - n * s, e * s + n * c], axis=-1)


def heading_from_yaw(yaw: ArrayLike) -> FloatArray:
    """Navigation heading (clockwise from north) [rad] in [0, 2 pi) of a yaw (CCW from east)."""
    return np.asarray(np.mod(_HALF_PI - as_float_array("yaw", yaw), 2.0 * math.pi), dtype=float)


def yaw_from_heading(heading: ArrayLike) -> FloatArray:
    """Yaw (counter-clockwise from east) [rad] in [-pi, pi) of a heading (clockwise from north)."""
    psi = _HALF_PI - as_float_array("heading", heading)
    return np.asarray(np.mod(psi + math.pi, 2.0 * math.pi) - math.pi, dtype=float)


# --------------------------------------------------------------------------------------------
# UTM
# --------------------------------------------------------------------------------------------


def utm_epsg(latitude: float, longitude: float) -> int:
    r"""EPSG code of the WGS-84 UTM zone of a point.

    The zone is the 6° band :math:`\lfloor(\lambda + 180°) / 6°\rfloor + 1` (a point on a
    boundary goes east), with the two exceptions of the UTM/MGRS grid: zone 32V widened to 3°-12° E
    between 56° and 64° N (south-west Norway) and zones 31X/33X/35X/37X between 72° and 84° N
    (Svalbard). PROJ's area-of-use database lists only the regular bands, so the rule is here.

    Parameters
    ----------
    latitude, longitude : float
        Point [rad]; UTM covers latitudes in [-80°, 84°].

    Returns
    -------
    int
        326zz (north, latitude >= 0) or 327zz (south).
    """
    lat = float(check_range("latitude", latitude, lo=math.radians(-80), hi=math.radians(84)))
    lon = float(_check_longitude("longitude", longitude))
    d_lat, d_lon = math.degrees(lat), math.degrees(lon)
    zone = min(int((d_lon + 180.0) // 6.0) + 1, 60)
    if 56.0 <= d_lat < 64.0 and 3.0 <= d_lon < 12.0:
        zone = 32
    elif d_lat >= 72.0 and 0.0 <= d_lon < 42.0:
        zone = 31 if d_lon < 9.0 else 33 if d_lon < 21.0 else 35 if d_lon < 33.0 else 37
    return (32600 if d_lat >= 0.0 else 32700) + zone


@functools.lru_cache(maxsize=16)
def _utm(epsg: int) -> tuple[pyproj.Transformer, pyproj.Proj]:
    return (
        pyproj.Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True),
        pyproj.Proj(f"EPSG:{epsg}"),
    )


def _check_epsg(epsg: int) -> int:
    if not (32601 <= int(epsg) <= 32660 or 32701 <= int(epsg) <= 32760):
        raise ValueError(f"epsg must be a WGS-84 UTM code 32601-32660 or 32701-32760; got {epsg}")
    return int(epsg)


def utm_from_geodetic(latitude: ArrayLike, longitude: ArrayLike, *, epsg: int) -> FloatArray:
    """UTM easting and northing of geodetic points.

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        [rad].
    epsg : int
        The zone (:func:`utm_epsg`).

    Returns
    -------
    ndarray, shape (..., 2)
        (easting, northing) [m] (false easting 500 km; false northing 10 000 km south).
    """
    lat = _check_latitude("latitude", latitude)
    lon = _check_longitude("longitude", longitude)
    t, _ = _utm(_check_epsg(epsg))
    e, n = t.transform(np.degrees(lon), np.degrees(lat))
    return np.stack(np.broadcast_arrays(e, n), axis=-1).astype(float)


def geodetic_from_utm(easting_northing: ArrayLike, *, epsg: int) -> FloatArray:
    """Geodetic latitude and longitude [rad] of UTM points, shape (..., 2) -> (..., 2)."""
    p = check_last_axis("easting_northing", as_float_array("easting_northing", easting_northing), 2)
    t, _ = _utm(_check_epsg(epsg))
    lon, lat = t.transform(p[..., 0], p[..., 1], direction=pyproj.enums.TransformDirection.INVERSE)
    return np.stack(np.broadcast_arrays(np.radians(lat), np.radians(lon)), axis=-1).astype(float)


def utm_convergence(latitude: ArrayLike, longitude: ArrayLike, *, epsg: int) -> FloatArray:
    """Meridian convergence of UTM, from true north to grid north, clockwise positive [rad].

    PROJ's ``meridian_convergence`` factor. A grid heading is the true heading minus it;
    positive east of the central meridian in the northern hemisphere (≈ Δλ sin φ).

    Parameters
    ----------
    latitude, longitude : array_like, shape (...)
        [rad].
    epsg : int
        The zone.

    Returns
    -------
    ndarray, shape (...)
        gamma [rad].
    """
    lat = _check_latitude("latitude", latitude)
    lon = _check_longitude("longitude", longitude)
    _, proj = _utm(_check_epsg(epsg))
    lat, lon = np.broadcast_arrays(lat, lon)
    f = proj.get_factors(np.degrees(lon), np.degrees(lat))
    return np.radians(np.asarray(f.meridian_convergence, dtype=float)).reshape(lat.shape)
