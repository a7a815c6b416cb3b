r"""Geographic features shared by the GeoJSON and KML writers, built from the local frame.

A :class:`GeoFeature` is one named geometry (point, points, line or polygon) in WGS-84 with its
properties (SI values, the unit in every key: ``depth_m``, ``sigma_east_m``). Builders here
take local east-north coordinates and depths and convert them through :mod:`usblkit.geodesy`.

Covariance ellipses
-------------------
The :math:`k\sigma` ellipse of a 2-D Gaussian with covariance :math:`P = L L^\mathsf{T}`
(Cholesky) is :math:`\{\hat x + k L u : |u| = 1\}`, i.e. the points where the Mahalanobis
distance :math:`\sqrt{(x - \hat x)^\mathsf{T} P^{-1} (x - \hat x)}` equals :math:`k`. It holds
:math:`1 - e^{-k^2/2}` of the probability (86.5 % for 2σ). The ring is traced counter-clockwise,
the exterior-ring orientation of RFC 7946 §3.1.6.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from usblkit import geodesy
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_last_axis, check_positive

__all__ = [
    "KINDS",
    "GeoFeature",
    "circle_ring",
    "ellipse_ring",
    "local_feature",
]

#: Geometry kinds (GeoJSON names).
KINDS = ("Point", "MultiPoint", "LineString", "Polygon")


@dataclass(frozen=True, eq=False)
class GeoFeature:
    """One geometry in WGS-84 with its properties.

    Attributes
    ----------
    name : str
    kind : str
        One of :data:`KINDS`.
    coordinates : ndarray, (N, 3)
        Latitude [rad], longitude [rad], ellipsoidal height [m] per vertex; a Polygon's single
        (exterior) ring is closed (first row = last row) and counter-clockwise.
    properties : mapping
        JSON-ready values; numeric keys carry their unit (``depth_m``).
    times : ndarray, (N,), optional
        UTC [s since the Unix epoch] of each vertex (KML ``TimeStamp``/``TimeSpan``: the
        layer replays in time in Google Earth); None: timeless.
    """

    name: str
    kind: str
    coordinates: FloatArray
    properties: Mapping[str, Any] = field(default_factory=dict)
    times: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}; got {self.kind!r}")
        c = np.asarray(self.coordinates, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] == 0:
            raise ValueError(f"coordinates must have shape (N, 3), N >= 1; got {c.shape}")
        if self.kind == "Point" and c.shape[0] != 1:
            raise ValueError(f"a Point has one vertex; got {c.shape[0]}")
        if self.kind == "LineString" and c.shape[0] < 2:
            raise ValueError(f"a LineString needs >= 2 vertices; got {c.shape[0]}")
        if self.kind == "Polygon" and (c.shape[0] < 4 or not np.array_equal(c[0], c[-1])):
            raise ValueError("a Polygon ring needs >= 4 vertices, the first equal to the last")


def circle_ring(center: ArrayLike, radius: float, *, vertices: int = 72) -> FloatArray:
    """Counter-clockwise closed ring of a circle, shape (vertices + 1, 2) [m]."""
    c = check_last_axis("center", as_float_array("center", center), 2)
    r = float(check_positive("radius", radius, unit="m"))
    t = np.linspace(0.0, 2.0 * math.pi, int(vertices) + 1)
    ring = c + r * np.stack([np.cos(t), np.sin(t)], axis=-1)
    ring[-1] = ring[0]
    return np.asarray(ring, dtype=float)


def ellipse_ring(
    center: ArrayLike, covariance: ArrayLike, *, n_sigma: float = 2.0, vertices: int = 48
) -> FloatArray:
    r"""Counter-clockwise closed ring of the :math:`k\sigma` covariance ellipse (module docstring).

    Parameters
    ----------
    center : array_like, shape (..., 2)
        Mean [m].
    covariance : array_like, shape (..., 2, 2)
        Covariance P [m²], symmetric positive definite.
    n_sigma : float
        k (2 for the 2σ ellipse).
    vertices : int
        Points on the ring (the closing point added).

    Returns
    -------
    ndarray, shape (..., vertices + 1, 2)
    """
    c = as_float_array("center", center)
    P = as_float_array("covariance", covariance)
    k = float(check_positive("n_sigma", n_sigma))
    try:
        L = np.linalg.cholesky(0.5 * (P + np.swapaxes(P, -1, -2)))
    except np.linalg.LinAlgError as exc:
        raise ValueError("covariance must be symmetric positive definite") from exc
    t = np.linspace(0.0, 2.0 * math.pi, int(vertices) + 1)
    u = np.stack([np.cos(t), np.sin(t)], axis=0)  # (2, V+1)
    ring = c[..., None, :] + k * np.swapaxes(L @ u, -1, -2)
    ring[..., -1, :] = ring[..., 0, :]
    return np.asarray(ring, dtype=float)


def local_feature(
    name: str,
    kind: str,
    east_north: ArrayLike,
    *,
    origin: geodesy.GeodeticOrigin,
    depth: ArrayLike = 0.0,
    properties: Mapping[str, Any] | None = None,
) -> GeoFeature:
    """A :class:`GeoFeature` from local coordinates.

    Parameters
    ----------
    name, kind : str
    east_north : array_like, shape (N, 2) or (2,)
        Local (east, north) [m].
    origin : GeodeticOrigin
        The local frame's origin.
    depth : array_like, shape (N,) or scalar
        Depth below the sea surface [m] (positive down; 0 on the surface). The latitude and
        longitude are those of the surface point at the local (east, north)
        (:func:`usblkit.geodesy.geodetic_from_local`, exact); the height is written as origin
        height - depth.
    properties : mapping, optional
    """
    en = check_last_axis("east_north", as_float_array("east_north", east_north), 2).reshape(-1, 2)
    d = np.broadcast_to(as_float_array("depth", depth), en.shape[:1])
    llh = geodesy.geodetic_from_local(en, origin=origin, height=origin.height - d)
    if kind == "Polygon":
        llh[-1] = llh[0]  # exact closure after the round trip through PROJ
    return GeoFeature(name, kind, llh, dict(properties or {}))
