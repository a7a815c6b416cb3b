r"""Sound-speed profiles and exact ray tracing in piecewise-linear profiles (beyond the paper).

The paper's rays are straight lines in water of one sound speed. At sea the speed varies with
depth and rays bend (Snell's law). This module holds

- :class:`SoundSpeedProfile`: a piecewise-linear table c(z) (validated), with the canonical
  Munk profile, an isovelocity profile and a profile from a CTD cast through TEOS-10 (``gsw``);
- the direct ray between two depths in closed form: in a layer of constant gradient g a ray is
  a circular arc of radius 1/(abs(g) xi) (Snell's invariant xi = cos(theta)/c, theta the grazing
  angle, positive downward), and horizontal distance, travel time and their derivatives are
  closed forms of the layer's end speeds; an isovelocity layer (g = 0) is a straight line,
  obtained from the same formulas written in a form without 1/g;
- :func:`trace_ray` (a launch angle to a depth, reporting turning points), :func:`eigenray`
  (the launch angle that reaches a given horizontal distance, reporting shadow zones) and the
  inverse used by a USBL fix, :func:`ray_endpoint_at_time`.

Frame: z is depth [m], positive down; angles are grazing angles [rad] of the direction of
propagation, positive downward; horizontal distance is measured along the ray's (fixed)
azimuth.

Layer closed forms (s = sqrt(1 - xi² c²) = abs(sin theta), a layer from speed c_a to c_b over a
thickness dz, g = (c_b - c_a)/dz):

.. math::
    x = \frac{\xi (c_a + c_b)\,\Delta z}{s_a + s_b}, \qquad
    t = \frac{\Delta z}{c_a} L\!\left(\frac{g \Delta z}{c_a}\right)
      + \frac{\xi^2 (c_a + c_b) \Delta z}{(s_a + s_b)(1 + s_b)} L(w), \quad
    w = \frac{\xi^2 (c_a + c_b)\, g\, \Delta z}{(s_a + s_b)(1 + s_b)}

with L(u) = ln(1 + u)/u (L(0) = 1); these are the textbook x = (s_a - s_b)/(g xi) and
t = (1/g) ln[c_b (1 + s_a) / (c_a (1 + s_b))] [2, §3.3] rewritten so that g = 0 is regular.
Derivatives: dx/dxi = sum (c_a + c_b) dz / ((s_a + s_b) s_a s_b) and dt/dxi = xi dx/dxi.

Why hand-written: ray codes for underwater acoustics (Bellhop, arlpy's wrapper of it) are
Fortran programs driven through files, and integrate rays numerically; none exposes the
closed-form direct eigenray vectorized over distances that a bound evaluated on grids needs.
The tests check every closed form against numerical integration of the ray equations.

References
----------
[1] W. H. Munk, "Sound channel in an exponentially stratified ocean, with application to
    SOFAR", J. Acoust. Soc. Am. 55(2), 220-226, 1974 (the canonical profile).
[2] F. B. Jensen, W. A. Kuperman, M. B. Porter, H. Schmidt, Computational Ocean Acoustics,
    2nd ed., Springer, 2011, §3.3 (ray equations, Snell's law, rays in linear gradients).
[3] IOC, SCOR, IAPSO, The international thermodynamic equation of seawater - 2010 (TEOS-10),
    Manuals and Guides 56, UNESCO, 2010; the ``gsw`` package implements it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from enum import IntEnum
from typing import Any

import numpy as np

from usblkit import _kernels
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_nonnegative, check_range
from usblkit.registry import load
from usblkit.vocab import ARRIVALS, check_choice

__all__ = [
    "Eigenray",
    "EigenrayDerivatives",
    "Eigenrays",
    "arrival",
    "eigenrays",
    "first_arrival",
    "Ray",
    "RayStatus",
    "RayTable",
    "SoundSpeedProfile",
    "eigenray",
    "eigenray_derivatives",
    "source_side_gradient",
    "ray_endpoint_at_time",
    "trace_ray",
]

#: Munk's canonical parameters [1]: axis depth and scale depth [m], epsilon, axis speed [m/s].
#: a depth argument of the internal layer sums: one float for all rays, or an array per ray
_Depth = Any

MUNK_AXIS_DEPTH = 1300.0
MUNK_SCALE_DEPTH = 1300.0
MUNK_EPSILON = 0.00737
MUNK_AXIS_SPEED = 1500.0


class RayStatus(IntEnum):
    """What happened to a ray (integer codes in the ``status`` arrays)."""

    OK = 0
    #: the ray turned (became horizontal) before reaching the requested depth or time
    TURNED = 1
    #: no direct ray reaches the requested horizontal distance (a shadow zone)
    SHADOW = 2
    #: the requested travel time runs past the bottom of the profile table
    OUTSIDE = 3


@dataclass(frozen=True)
class SoundSpeedProfile:
    """A piecewise-linear sound-speed profile c(z).

    Parameters
    ----------
    depth : array_like, shape (n,)
        Node depths [m], strictly increasing, n >= 2, >= 0 (positive down).
    speed : array_like, shape (n,)
        Sound speed at the nodes [m/s], finite and in (0, 1e4).
    name : str
        A label for reports.
    bottom_depth : float, optional
        Depth of a flat seabed [m], in (depth[0], depth[-1]]: rays reflect there (the table
        below it is not used). None: no bottom; a ray that reaches the end of the table is
        lost.
    arrival : str
        Which eigenray a USBL processor in this water measures, a name of
        :data:`usblkit.vocab.ARRIVALS`: ``"first"`` (the earliest of :func:`eigenrays`, the
        one a detector locks onto) or ``"direct"`` (the direct ray only). The surface
        reflects when the table starts at 0 m.

    Raises
    ------
    ValueError
        If the table is not as above.
    """

    depth: FloatArray
    speed: FloatArray
    name: str = ""
    bottom_depth: float | None = None
    arrival: str = "first"

    def __post_init__(self) -> None:
        z = as_float_array("profile depth", self.depth).reshape(-1).copy()
        c = as_float_array("profile speed", self.speed).reshape(-1).copy()
        if z.shape != c.shape:
            raise ValueError(
                f"profile depth and speed must have the same length; got {z.size} and {c.size}"
            )
        if z.size < 2:
            raise ValueError(f"profile needs at least 2 depths; got {z.size}")
        check_nonnegative("profile depth", z, unit="m")
        dz = np.diff(z)
        if np.any(dz <= 0.0):
            i = int(np.argmax(dz <= 0.0))
            raise ValueError(
                "profile depth must be strictly increasing; got "
                f"{z[i]:g} m followed by {z[i + 1]:g} m"
            )
        check_range("profile speed", c, lo=0.0, hi=1e4, lo_open=True, unit="m/s")
        if self.bottom_depth is not None:
            bottom = float(
                check_range(
                    "bottom_depth", self.bottom_depth, lo=float(z[0]), hi=float(z[-1]),
                    lo_open=True, unit="m",
                )
            )  # fmt: skip
            object.__setattr__(self, "bottom_depth", bottom)
        check_choice("arrival", self.arrival, ARRIVALS.names())
        z.flags.writeable = False
        c.flags.writeable = False
        object.__setattr__(self, "depth", z)
        object.__setattr__(self, "speed", c)

    # -- constructors ---------------------------------------------------------------------

    @classmethod
    def munk(
        cls,
        *,
        max_depth: float = 5000.0,
        spacing: float = 10.0,
        axis_depth: float = MUNK_AXIS_DEPTH,
        scale_depth: float = MUNK_SCALE_DEPTH,
        epsilon: float = MUNK_EPSILON,
        axis_speed: float = MUNK_AXIS_SPEED,
    ) -> SoundSpeedProfile:
        """The canonical Munk profile [1] sampled every ``spacing`` metres from 0 to max_depth.

        .. math:: c(z) = c_1\\left[1 + \\epsilon\\left(\\eta - 1 + e^{-\\eta}\\right)\\right],
                  \\quad \\eta = 2 (z - z_1)/B

        with c_1 = 1500 m/s, z_1 = 1300 m, B = 1300 m, epsilon = 0.00737.

        Parameters
        ----------
        max_depth : float
            Deepest node [m], > 0. spacing : float, node spacing [m], in (0, max_depth].
        axis_depth, scale_depth, epsilon, axis_speed : float
            z_1 [m], B [m], epsilon [-], c_1 [m/s].
        """
        zmax = float(check_range("max_depth", max_depth, lo=0.0, lo_open=True, unit="m"))
        dz = float(check_range("spacing", spacing, lo=0.0, hi=zmax, lo_open=True, unit="m"))
        n = int(np.ceil(zmax / dz - 1e-9)) + 1
        z = np.linspace(0.0, zmax, n)
        return cls(
            depth=z,
            speed=munk_speed(
                z,
                axis_depth=axis_depth,
                scale_depth=scale_depth,
                epsilon=epsilon,
                axis_speed=axis_speed,
            ),
            name="munk",
        )

    @classmethod
    def isovelocity(cls, speed: float, *, max_depth: float = 12000.0) -> SoundSpeedProfile:
        """Constant sound speed ``speed`` [m/s] from 0 to ``max_depth`` [m]: the paper's water."""
        c = float(check_range("speed", speed, lo=0.0, hi=1e4, lo_open=True, unit="m/s"))
        zmax = float(check_range("max_depth", max_depth, lo=0.0, lo_open=True, unit="m"))
        return cls(
            depth=np.array([0.0, zmax]), speed=np.array([c, c]), name=f"isovelocity {c:g} m/s"
        )

    @classmethod
    def from_ctd(
        cls,
        *,
        temperature: ArrayLike,
        practical_salinity: ArrayLike,
        latitude: float,
        longitude: float,
        pressure: ArrayLike | None = None,
        depth: ArrayLike | None = None,
        extend_to_surface: bool = True,
        name: str = "ctd",
    ) -> SoundSpeedProfile:
        """Profile from a CTD cast through TEOS-10 [3] (``gsw``), no hand-written equation.

        SA = gsw.SA_from_SP(SP, p, lon, lat), CT = gsw.CT_from_t(SA, t, p),
        c = gsw.sound_speed(SA, CT, p), z = -gsw.z_from_p(p, lat) (or p = gsw.p_from_z(-z, lat)
        when depths are given).

        Parameters
        ----------
        temperature : array_like, shape (n,)
            In-situ temperature t [°C, ITS-90], in [-3, 40].
        practical_salinity : array_like, shape (n,)
            Practical salinity SP [PSS-78], in [0, 42].
        latitude, longitude : float
            Position of the cast [degrees] (gsw's convention; the only degrees in the models:
            TEOS-10's absolute salinity anomaly is tabulated by them).
        pressure : array_like, shape (n,), optional
            Sea pressure p [dbar] (0 at the surface), increasing. Exactly one of pressure and
            depth.
        depth : array_like, shape (n,), optional
            Depth [m], increasing.
        extend_to_surface : bool
            If the shallowest sample is below 0 m, add a node at 0 m with its speed (a mixed
            surface layer), so that an array near the surface is inside the table.
        name : str
            Label.
        """
        import gsw  # lazy: only CTD users pay the import

        if (pressure is None) == (depth is None):
            raise ValueError("from_ctd needs exactly one of pressure [dbar] and depth [m]")
        lat = float(check_range("latitude", latitude, lo=-90.0, hi=90.0, unit="deg"))
        lon = float(check_range("longitude", longitude, lo=-360.0, hi=360.0, unit="deg"))
        t = check_range("temperature", temperature, lo=-3.0, hi=40.0, unit="degC").reshape(-1)
        sp = check_range("practical_salinity", practical_salinity, lo=0.0, hi=42.0).reshape(-1)
        if pressure is not None:
            p = check_range("pressure", pressure, lo=0.0, hi=12000.0, unit="dbar").reshape(-1)
            z = -np.asarray(gsw.z_from_p(p, lat), dtype=float)
        else:
            z = check_range(
                "depth",
                depth,  # type: ignore[arg-type]
                lo=0.0,
                hi=12000.0,
                unit="m",
            ).reshape(-1)
            p = np.asarray(gsw.p_from_z(-z, lat), dtype=float)
        if not (t.size == sp.size == p.size):
            raise ValueError(
                "CTD columns must have the same length; got "
                f"{p.size} pressures/depths, {t.size} temperatures, {sp.size} salinities"
            )
        sa = gsw.SA_from_SP(sp, p, lon, lat)
        ct = gsw.CT_from_t(sa, t, p)
        c = np.asarray(gsw.sound_speed(sa, ct, p), dtype=float)
        z = np.abs(z)  # -z_from_p(0) is -0.0
        if extend_to_surface and z[0] > 0.0:
            z = np.concatenate([[0.0], z])
            c = np.concatenate([[c[0]], c])
        return cls(depth=z, speed=c, name=name)

    # -- queries --------------------------------------------------------------------------

    @property
    def gradient(self) -> FloatArray:
        """Layer gradients g_i = (c_{i+1} - c_i)/(z_{i+1} - z_i), shape (n - 1,) [1/s]."""
        return np.diff(self.speed) / np.diff(self.depth)

    @functools.cached_property
    def _ray_grids(self) -> dict[float, Any]:
        """The eigenray search's shared grids of rays by speed offset (``_Grid``; the profile
        is frozen, so they are made once)."""
        return {}

    @functools.cached_property
    def _layers(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Depths, speeds and gradients as private arrays for the compiled layer sums, made
        once (the profile is frozen)."""
        return self.depth.copy(), self.speed.copy(), self.gradient

    @property
    def n_layers(self) -> int:
        """Number of linear layers."""
        return int(self.depth.size - 1)

    def check_depth(self, name: str, value: ArrayLike) -> FloatArray:
        """``value`` as an array, raising unless every depth is inside the table [m]."""
        return check_range(name, value, lo=float(self.depth[0]), hi=float(self.depth[-1]), unit="m")

    def speed_at(self, depth: ArrayLike) -> FloatArray:
        """c(z) [m/s] by linear interpolation; depths outside the table raise ValueError."""
        z = self.check_depth("depth", depth)
        return np.interp(z, self.depth, self.speed)

    def shifted(self, offset: float) -> SoundSpeedProfile:
        """The same profile with every speed offset by ``offset`` [m/s] (a calibration bias)."""
        return replace(self, speed=self.speed + float(offset))

    def with_arrival(self, arrival: str) -> SoundSpeedProfile:
        """The same water measured on another arrival (a name of :data:`vocab.ARRIVALS`)."""
        return replace(self, arrival=arrival)

    def with_bottom(self, bottom_depth: float | None) -> SoundSpeedProfile:
        """The same water with a reflecting seabed at ``bottom_depth`` [m] (None: none)."""
        return replace(self, bottom_depth=bottom_depth)

    def harmonic_mean_speed(self, top: float, bottom: float) -> float:
        """Depth-averaged slowness inverted, (bottom - top) / int dz/c [m/s] (vertical ray)."""
        a, b = float(self.check_depth("top", top)), float(self.check_depth("bottom", bottom))
        ray = trace_ray(self, source_depth=a, launch_angle=np.pi / 2, receiver_depth=b)
        return abs(b - a) / float(ray.travel_time)


def munk_speed(
    depth: ArrayLike,
    *,
    axis_depth: float = MUNK_AXIS_DEPTH,
    scale_depth: float = MUNK_SCALE_DEPTH,
    epsilon: float = MUNK_EPSILON,
    axis_speed: float = MUNK_AXIS_SPEED,
) -> FloatArray:
    """Munk's c(z) [m/s] at depth(s) z [m] (see :meth:`SoundSpeedProfile.munk`)."""
    z = as_float_array("depth", depth)
    eta = 2.0 * (z - axis_depth) / scale_depth
    return axis_speed * (1.0 + epsilon * (eta - 1.0 + np.exp(-eta)))


# ------------------------------------------------------------------------------------------
# Layer sums (raw arrays; a loop over layers, vectorized over rays)
# ------------------------------------------------------------------------------------------


def _is_uniform(a: FloatArray) -> bool:
    """True if every element of ``a`` equals the first (a single depth for all rays)."""
    return a.ndim == 0 or bool(np.all(a == a.flat[0]))


def _uniform(a: Any) -> Any:
    """A float if ``a`` is a scalar or an array of one repeated value, else ``a``."""
    if np.ndim(a) == 0:
        return float(a)
    return float(a.flat[0]) if _is_uniform(np.asarray(a)) else a


def _check_offset(profile: SoundSpeedProfile, speed_offset: ArrayLike) -> Any:
    """A speed offset as a float (0-d) or an array, keeping every speed positive."""
    off = as_float_array("speed_offset", speed_offset)
    lo = -float(np.min(profile.speed))
    check_range("speed_offset", off, lo=lo, hi=1e4, lo_open=True, unit="m/s")
    return float(off) if off.ndim == 0 else off


def _log1p_ratio(u: Any) -> Any:
    """L(u) = ln(1 + u)/u with L(0) = 1 (log1p is accurate to the last bit for any u)."""
    if np.ndim(u) == 0:
        return np.float64(1.0) if u == 0.0 else np.log1p(u) / u
    safe = np.where(u == 0.0, 1.0, u)
    return np.where(u == 0.0, 1.0, np.log1p(safe) / safe)


@dataclass(frozen=True)
class _Param:
    """A ray's Snell invariant given as (c0, cos theta0, sin theta0) at a reference speed c0.

    s(c) = |sin theta| where the speed is c is sqrt((c0 - c)(c0 + c) + c² sin² theta0) / c0:
    the same as sqrt(1 - xi² c²) with xi = cos(theta0)/c0, without its cancellation for
    near-horizontal rays (1 - xi c loses all digits as xi c -> 1).
    """

    c0: FloatArray
    cos0: FloatArray
    sin0: FloatArray

    @classmethod
    def from_xi(cls, xi: FloatArray, c0: FloatArray) -> _Param:
        q = xi * c0
        return cls(c0, q, np.sqrt(np.clip((1.0 - q) * (1.0 + q), 0.0, None)))

    @property
    def xi(self) -> FloatArray:
        return self.cos0 / self.c0

    def s(self, c: FloatArray) -> FloatArray:
        c0 = self.c0
        return np.sqrt(np.clip((c0 - c) * (c0 + c) + (c * self.sin0) ** 2, 0.0, None)) / c0


#: Rays of one depth pair from this many on take the NumPy path over the layers (one array
#: operation per layer for all rays); fewer, the compiled loop (:func:`_direct`).
_MANY_RAYS = 64


def _one_pair_many_rays(ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any) -> bool:
    scalar = np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0 and np.ndim(offset) == 0
    return scalar and max(np.size(ray.cos0), np.size(ray.c0)) >= _MANY_RAYS


def _distance_and_slope(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Horizontal distance x(xi) [m] of the direct ray over [z_lo, z_hi] and dx/dxi [m²/s].

    ``offset`` [m/s] is added to the profile's speeds (a scalar, or one per ray).
    """
    if _one_pair_many_rays(ray, z_lo, z_hi, offset):
        return _distance_and_slope_fixed_depths(profile, ray, float(z_lo), float(z_hi), offset)
    return _direct(profile, ray, z_lo, z_hi, offset, which=0)


def _direct(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any, which: int
) -> tuple[FloatArray, FloatArray]:
    """The direct ray's layer sums for a depth pair per ray (:func:`usblkit._kernels.direct_sums`:
    a compiled loop over the layers each ray crosses)."""
    table = profile._layers
    with np.errstate(divide="ignore", invalid="ignore"):
        return _kernels.direct_sums(
            table, (ray.c0, ray.cos0, ray.sin0), z_lo, z_hi, offset, which=which
        )


def _nodes(
    profile: SoundSpeedProfile, z_lo: float, z_hi: float, offset: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Depths and speeds of the layer ends over [z_lo, z_hi] (z_lo, the nodes inside, z_hi)."""
    z = profile.depth
    nodes = np.concatenate([[z_lo], z[(z > z_lo) & (z < z_hi)], [z_hi]])
    return nodes, np.interp(nodes, z, profile.speed) + offset


def _distance_and_slope_fixed_depths(
    profile: SoundSpeedProfile, ray: _Param, z_lo: float, z_hi: float, offset: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """:func:`_distance_and_slope` for one depth pair: consecutive layers share s at a node."""
    shape = np.broadcast_shapes(np.shape(ray.cos0), np.shape(ray.c0))
    if z_hi <= z_lo:
        return np.zeros(shape), np.zeros(shape)
    nodes, speeds = _nodes(profile, z_lo, z_hi, offset)
    weights = (speeds[:-1] + speeds[1:]) * np.diff(nodes)  # (c_a + c_b) dz per layer
    c0 = np.asarray(ray.c0, dtype=float)
    sin2 = np.broadcast_to(ray.sin0**2, shape)
    # work with S = c0 s (no division per layer) and in place (no temporaries per layer)
    sum_x, sum_dx = np.zeros(shape), np.zeros(shape)
    Sa = np.empty(shape)
    Sb, q, tmp = np.empty(shape), np.empty(shape), np.empty(shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.sqrt(
            np.maximum((c0 - speeds[0]) * (c0 + speeds[0]) + speeds[0] ** 2 * sin2, 0.0), out=Sa
        )
        for w, cb in zip(weights, speeds[1:], strict=True):
            np.multiply(sin2, cb * cb, out=tmp)
            tmp += (c0 - cb) * (c0 + cb)
            np.maximum(tmp, 0.0, out=tmp)
            np.sqrt(tmp, out=Sb)
            np.add(Sa, Sb, out=q)
            np.divide(w, q, out=q)  # w / (S_a + S_b)
            sum_x += q
            np.multiply(Sa, Sb, out=tmp)
            np.divide(q, tmp, out=tmp)
            sum_dx += tmp
            Sa, Sb = Sb, Sa
    x, dx = c0 * sum_x, c0**3 * sum_dx
    return ray.xi * x, dx


def _travel_time(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> FloatArray:
    """Travel time t(xi) [s] of the direct ray over [z_lo, z_hi] (layer closed form)."""
    if _one_pair_many_rays(ray, z_lo, z_hi, offset):
        return _travel_time_fixed_depths(profile, ray, float(z_lo), float(z_hi), offset)
    return _direct(profile, ray, z_lo, z_hi, offset, which=1)[0]


def _travel_time_fixed_depths(
    profile: SoundSpeedProfile, ray: _Param, z_lo: float, z_hi: float, offset: float = 0.0
) -> FloatArray:
    """:func:`_travel_time` for one depth pair (s shared at nodes, scalar parts hoisted)."""
    xi = ray.xi
    if z_hi <= z_lo:
        return np.zeros(np.shape(xi))
    nodes, speeds = _nodes(profile, z_lo, z_hi, offset)
    dz = np.diff(nodes)
    ca, cb = speeds[:-1], speeds[1:]
    g = (cb - ca) / dz
    vertical = float(np.sum(dz / ca * _log1p_ratio(g * dz / ca)))  # the xi-free part
    xi2 = xi * xi
    t = np.full(np.shape(xi), vertical)
    c0, sin2 = ray.c0, ray.sin0**2
    with np.errstate(divide="ignore", invalid="ignore"):
        sa = ray.s(ca[0])
        for w, gl, cbl in zip((ca + cb) * dz, g, cb, strict=True):
            sb = np.sqrt(np.clip((c0 - cbl) * (c0 + cbl) + cbl * cbl * sin2, 0.0, None)) / c0
            k = xi2 * (w / ((sa + sb) * (1.0 + sb)))
            t += k if gl == 0.0 else np.log1p(k * gl) / gl
            sa = sb
    return t


def _offset_sensitivity(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> tuple[FloatArray, FloatArray]:
    """dx/dc0 [s] and dt/dc0 [s²/m] at fixed xi for a uniform offset c0 of the profile.

    Per layer: dx/dc0 = xi (c_a + c_b) dz / (s_a s_b (c_b s_a + c_a s_b)) and
    dt/dc0 = -(c_a + c_b) dz (1 - xi²(c_a² + c_b²)) / ((c_a s_a + c_b s_b) c_a s_a c_b s_b),
    the integrals of d/dc [xi c / s] and d/dc [1/(c s)] over the layer.
    """
    return _direct(profile, ray, z_lo, z_hi, offset, which=2)


def _max_speed(
    profile: SoundSpeedProfile, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> FloatArray:
    """max c(z) over [z_lo, z_hi] [m/s] (at an end or at an interior node)."""
    if np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0:
        cmax = max(np.interp(z_lo, profile.depth, profile.speed),
                   np.interp(z_hi, profile.depth, profile.speed))  # fmt: skip
        inside = profile.speed[(profile.depth > z_lo) & (profile.depth < z_hi)]
        return (max(float(cmax), float(inside.max())) if inside.size else cmax) + offset
    return _kernels.max_speeds((profile.depth, profile.speed), z_lo, z_hi, offset)


def _first_turning_depth(
    profile: SoundSpeedProfile,
    xi: FloatArray,
    z_lo: _Depth,
    z_hi: _Depth,
    down: np.ndarray,
    offset: Any = 0.0,
) -> FloatArray:
    """Depth where xi c(z) = 1 first met going from the source; NaN if the ray never turns.

    The source is z_lo for a down-going ray (``down`` True) and z_hi for an up-going one.
    """
    shape = np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi), np.shape(down))
    first_down = np.full(shape, np.inf)
    first_up = np.full(shape, -np.inf)
    z, c, g = profile.depth, profile.speed, profile.gradient
    with np.errstate(divide="ignore", invalid="ignore"):
        c_turn = 1.0 / xi - offset  # compare with the table's own speeds
        for i in range(profile.n_layers):
            a = np.clip(z_lo, z[i], z[i + 1])
            b = np.clip(z_hi, z[i], z[i + 1])
            if not np.any(b > a):
                continue
            ca, cb = c[i] + g[i] * (a - z[i]), c[i] + g[i] * (b - z[i])
            hit = (b > a) & (np.maximum(ca, cb) >= c_turn)
            if g[i] == 0.0:
                zd, zu = a, b
            else:
                zs = np.clip(z[i] + (c_turn - c[i]) / g[i], a, b)
                # speed rising with depth: the ray going down meets c_turn at zs, and one going
                # up meets it at the top of the overlap if already there (ca >= c_turn)
                zd = np.where(ca >= c_turn, a, zs)
                zu = np.where(cb >= c_turn, b, zs)
            first_down = np.where(hit, np.minimum(first_down, zd), first_down)
            first_up = np.where(hit, np.maximum(first_up, zu), first_up)
    out = np.where(down, first_down, first_up)
    return np.where(np.isfinite(out), out, np.nan)


# ------------------------------------------------------------------------------------------
# Public rays
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ray:
    """A direct ray from a launch angle to a depth (:func:`trace_ray`); arrays broadcast.

    Attributes
    ----------
    launch_angle : ndarray
        Grazing angle at the source [rad], positive downward.
    horizontal_distance : ndarray
        x [m] at the receiver depth, or at the turning point if the ray turned.
    travel_time : ndarray
        t [s] to the same point.
    arrival_angle : ndarray
        Grazing angle at the receiver depth [rad], positive downward; NaN if the ray turned.
    turning_depth : ndarray
        Depth where the ray becomes horizontal [m]; NaN if it reaches the receiver depth.
    status : ndarray of int
        :class:`RayStatus` codes: OK or TURNED.
    """

    launch_angle: FloatArray
    horizontal_distance: FloatArray
    travel_time: FloatArray
    arrival_angle: FloatArray
    turning_depth: FloatArray
    status: np.ndarray


def _angle(ray: _Param, c: FloatArray, sign: FloatArray) -> FloatArray:
    """Grazing angle where the speed is c, with the sign of the vertical direction [rad]."""
    return sign * np.arctan2(ray.s(c), ray.xi * c)


def trace_ray(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    launch_angle: ArrayLike,
    receiver_depth: ArrayLike,
    speed_offset: ArrayLike = 0.0,
) -> Ray:
    """Follow a ray from ``source_depth`` at ``launch_angle`` to ``receiver_depth`` (closed form).

    Snell's law keeps xi = cos(theta_0)/c(z_s); the ray is direct (monotone in depth) until it
    becomes horizontal where c(z) = 1/xi: such a ray is reported as TURNED with its turning
    depth, and the distance and time to the turning point.

    Parameters
    ----------
    profile : SoundSpeedProfile
    source_depth, receiver_depth : array_like
        z_s, z_r [m], inside the profile table; broadcast together.
    launch_angle : array_like
        theta_0 [rad], in [-pi/2, pi/2], positive downward; its sign must point from the
        source toward the receiver (0 only if they are at the same depth).
    speed_offset : array_like
        Added to the profile's speeds [m/s] (a uniform error of the table), one per ray or
        one for all; the speeds stay positive.

    Returns
    -------
    Ray
    """
    zs = profile.check_depth("source_depth", source_depth)
    zr = profile.check_depth("receiver_depth", receiver_depth)
    th = check_range("launch_angle", launch_angle, lo=-np.pi / 2, hi=np.pi / 2, unit="rad")
    down = zr >= zs
    if np.any((zr != zs) & (np.where(down, th, -th) <= 0.0)):
        raise ValueError(
            "launch_angle must point from the source toward the receiver (> 0 when the "
            "receiver is deeper, < 0 when shallower)"
        )
    off = _check_offset(profile, speed_offset)
    cs = np.interp(zs, profile.depth, profile.speed) + off
    ray = _Param(cs, np.cos(th), np.abs(np.sin(th)))
    z_lo, z_hi = np.minimum(zs, zr), np.maximum(zs, zr)
    z_turn = _first_turning_depth(profile, ray.xi, z_lo, z_hi, down, off)
    # a ray that becomes horizontal exactly at the receiver depth still reaches it (grazing)
    turned = np.isfinite(z_turn) & (z_turn != zr)
    z_end = np.where(turned, z_turn, zr)
    lo, hi = np.where(down, zs, z_end), np.where(down, z_end, zs)
    x, _ = _distance_and_slope(profile, ray, lo, hi, off)
    t = _travel_time(profile, ray, lo, hi, off)
    sign = np.where(down, 1.0, -1.0)
    cr = np.interp(z_end, profile.depth, profile.speed) + off
    arrival = np.where(turned, np.nan, _angle(ray, cr, sign))
    return Ray(
        launch_angle=np.broadcast_to(th, x.shape).copy(),
        horizontal_distance=x,
        travel_time=t,
        arrival_angle=arrival,
        turning_depth=np.where(turned, z_turn, np.nan),
        status=np.where(turned, RayStatus.TURNED, RayStatus.OK).astype(np.int8),
    )


@dataclass(frozen=True)
class Eigenray:
    """The direct ray between two depths at a given horizontal distance (:func:`eigenray`).

    Attributes
    ----------
    source_depth, receiver_depth, horizontal_distance : ndarray
        The inputs, broadcast [m].
    ray_parameter : ndarray
        Snell's invariant xi = cos(theta)/c [s/m]; NaN in a shadow zone.
    travel_time : ndarray
        One-way travel time [s].
    launch_angle, arrival_angle : ndarray
        Grazing angles at the source and at the receiver [rad], positive downward.
    distance_slope : ndarray
        dx/dxi at fixed depths [m²/s] (for derivatives, :func:`eigenray_derivatives`).
    reference_speed, reference_sine : ndarray
        The largest speed on the path c_ref [m/s] and abs(sin theta) there [-]: xi = cos/c_ref
        kept in a form without cancellation for near-horizontal rays.
    speed_offset : ndarray
        The offset added to the profile's speeds [m/s].
    status : ndarray of int
        :class:`RayStatus`: OK, or SHADOW where no direct ray reaches the distance.
    launch_sign, arrival_sign : ndarray or None
        +1 where the ray leaves (arrives) going down, -1 going up; None for direct rays
        (the sign of receiver_depth - source_depth). Set by :meth:`Eigenrays.arrival`.
    distance_offset_slope, time_offset_slope : ndarray or None
        dx/dc0 [s] and dt/dc0 [s²/m] at fixed xi along the whole path (None: the direct
        path's, computed by :func:`eigenray_derivatives`).
    turning_points, reflections : ndarray of int or None
        Number of turning points and of surface and bottom reflections (None: direct, 0).
    """

    source_depth: FloatArray
    receiver_depth: FloatArray
    horizontal_distance: FloatArray
    ray_parameter: FloatArray
    travel_time: FloatArray
    launch_angle: FloatArray
    arrival_angle: FloatArray
    distance_slope: FloatArray
    reference_speed: FloatArray
    reference_sine: FloatArray
    speed_offset: FloatArray
    status: np.ndarray
    launch_sign: FloatArray | None = None
    arrival_sign: FloatArray | None = None
    distance_offset_slope: FloatArray | None = None
    time_offset_slope: FloatArray | None = None
    turning_points: np.ndarray | None = None
    reflections: np.ndarray | None = None


def eigenray(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    receiver_depth: ArrayLike,
    horizontal_distance: ArrayLike,
    speed_offset: ArrayLike = 0.0,
    rtol: float = 1e-13,
    max_iter: int = 60,
) -> Eigenray:
    """The direct eigenray from ``source_depth`` to ``receiver_depth`` at ``horizontal_distance``.

    Solves x(xi) = X for Snell's invariant by Newton's method in u = cot(theta_ref), theta_ref
    the grazing angle where the path's speed is largest (c_ref): xi = u / (c_ref sqrt(1+u²)).
    x(u) is a sum of terms r u / sqrt(1 + (1 - r²) u²), r = c/c_ref <= 1, so it is increasing
    and concave; Newton from the straight-line guess u = X/abs(dz) (clipped at 0) then converges
    monotonically from below, and exactly in one step in isovelocity water (x = u abs(dz)).
    The largest reachable distance is x(xi = 1/c_ref) (the ray horizontal at c_ref); beyond it
    there is no direct ray: a SHADOW zone (NaN outputs).

    Parameters
    ----------
    profile : SoundSpeedProfile
    source_depth, receiver_depth : array_like
        [m], inside the table, different from each other; broadcast with the distance.
    horizontal_distance : array_like
        X [m], >= 0.
    speed_offset : array_like
        Added to the profile's speeds [m/s] (a uniform error of the table), one per ray or
        one for all; the speeds stay positive.
    rtol : float
        Stop when abs(x - X) <= rtol max(X, abs(dz)).
    max_iter : int
        Newton iterations at most (raises RuntimeError if not converged: a bug, not an input).

    Returns
    -------
    Eigenray
    """
    zs = profile.check_depth("source_depth", source_depth)
    zr = profile.check_depth("receiver_depth", receiver_depth)
    X = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    off = _check_offset(profile, speed_offset)
    return _direct_ray(profile, (zs, zr, X, off), rtol, max_iter)


#: :func:`eigenray`'s default stopping rule and iteration limit (what the search uses)
_RTOL: float = (eigenray.__kwdefaults__ or {})["rtol"]
_MAX_ITER: int = (eigenray.__kwdefaults__ or {})["max_iter"]


def _direct_ray(
    profile: SoundSpeedProfile,
    inputs: tuple[FloatArray, FloatArray, FloatArray, Any],
    rtol: float,
    max_iter: int,
) -> Eigenray:
    """:func:`eigenray` of checked inputs (source and receiver depth, distance, offset)."""
    zs, zr, X, off = inputs
    if np.any(zs == zr):
        raise ValueError("receiver_depth must differ from source_depth (no direct ray at dz = 0)")
    shape = np.broadcast_shapes(zs.shape, zr.shape, X.shape, np.shape(off))
    z_lo: _Depth
    z_hi: _Depth
    off = _uniform(off)
    if _is_uniform(zs) and _is_uniform(zr):  # one depth pair: layer sums on scalars (fast path)
        a, b = float(zs.flat[0]), float(zr.flat[0])
        z_lo, z_hi = min(a, b), max(a, b)
    else:
        z_lo = np.broadcast_to(np.minimum(zs, zr), shape)
        z_hi = np.broadcast_to(np.maximum(zs, zr), shape)
    X = np.broadcast_to(X, shape)
    dz = z_hi - z_lo
    c_ref = _max_speed(profile, z_lo, z_hi, off)
    grazing = _Param(c_ref, np.ones(()), np.zeros(()))
    x_max, _ = _distance_and_slope(profile, grazing, z_lo, z_hi, off)
    shadow = X >= x_max
    Xa = np.where(shadow, 0.0, X)
    u = _initial_cotangent(profile, Xa, z_lo, z_hi, c_ref, x_max, off)
    u, dxdxi = _newton(profile, (Xa, np.maximum(Xa, dz), u), (z_lo, z_hi, off), c_ref, rtol,
                       max_iter)  # fmt: skip
    root = np.sqrt(1.0 + u * u)
    ray = _Param(c_ref, np.where(shadow, np.nan, u / root), np.where(shadow, np.nan, 1.0 / root))
    t = _travel_time(profile, ray, z_lo, z_hi, off)
    zs, zr = np.broadcast_to(zs, shape), np.broadcast_to(zr, shape)
    sign = np.where(zr > zs, 1.0, -1.0)
    cs = np.interp(zs, profile.depth, profile.speed) + off
    cr = np.interp(zr, profile.depth, profile.speed) + off
    status = np.where(shadow, RayStatus.SHADOW, RayStatus.OK).astype(np.int8)
    return Eigenray(
        source_depth=zs,
        receiver_depth=zr,
        horizontal_distance=X,
        ray_parameter=ray.xi,
        travel_time=np.where(shadow, np.nan, t),
        launch_angle=np.where(shadow, np.nan, _angle(ray, cs, sign)),
        arrival_angle=np.where(shadow, np.nan, _angle(ray, cr, sign)),
        distance_slope=np.where(shadow, np.nan, dxdxi),
        reference_speed=np.broadcast_to(c_ref, shape).copy(),
        reference_sine=ray.sin0,
        speed_offset=np.broadcast_to(off, shape).copy(),
        status=status,
    )


def _newton(
    profile: SoundSpeedProfile,
    target: tuple[FloatArray, FloatArray, FloatArray],
    path: tuple[_Depth, _Depth, Any],
    c_ref: Any,
    rtol: float,
    max_iter: int,
) -> tuple[FloatArray, FloatArray]:
    """Newton's method on x(u) = X for each ray (:func:`eigenray`): ``target`` (X, the scale of
    the stopping rule, the starting u), ``path`` (z_lo, z_hi, offset: floats for all rays, or
    arrays). A ray leaves the iteration once converged (its u and dx/dxi as last evaluated);
    returns u and dx/dxi [m²/s], the shape of X."""
    X, scale, u0 = target
    shape = X.shape

    def flat(a: Any) -> Any:
        return a if np.ndim(a) == 0 else np.broadcast_to(a, shape).reshape(-1)

    def take(a: Any, idx: np.ndarray) -> Any:
        return a if np.ndim(a) == 0 else a[idx]

    Xf, tol = np.reshape(X, -1), rtol * np.broadcast_to(scale, shape).reshape(-1)
    cf = flat(c_ref)
    lo, hi, off = (flat(a) for a in path)
    u = np.array(np.broadcast_to(u0, shape), dtype=float).reshape(-1)
    dxdxi = np.empty(u.shape)
    active = np.arange(u.size)
    for _ in range(max_iter):
        ua, ca = u[active], take(cf, active)
        root = np.sqrt(1.0 + ua * ua)
        ray = _Param(ca, ua / root, 1.0 / root)
        x, dx = _distance_and_slope(
            profile, ray, take(lo, active), take(hi, active), take(off, active)
        )
        dxdxi[active] = dx
        resid = x - Xf[active]
        done = np.abs(resid) <= tol[active]
        if np.all(done):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            step = resid / (dx / (ca * root**3))
        u[active] = np.where(done, ua, np.maximum(ua - step, 0.0))
        active = active[~done]
    else:
        raise RuntimeError("eigenray: Newton's method did not converge (please report)")
    return u.reshape(shape), dxdxi.reshape(shape)


def _initial_cotangent(
    profile: SoundSpeedProfile,
    X: FloatArray,
    z_lo: _Depth,
    z_hi: _Depth,
    c_ref: FloatArray,
    x_max: FloatArray,
    offset: Any = 0.0,
) -> FloatArray:
    """Starting u = cot(theta_ref) for Newton: the straight line; for one depth pair and many
    distances, x(u) tabulated on 64 rays and inverted by interpolation (a closer start)."""
    if np.ndim(z_lo) > 0 or np.ndim(offset) > 0 or X.size < 256:
        return X / (np.asarray(z_hi) - np.asarray(z_lo))
    u_tab = np.tan(np.linspace(0.0, 0.5 * np.pi, 66)[:-1])  # covers x in [0, x_max)
    root = np.sqrt(1.0 + u_tab**2)
    x_tab, _ = _distance_and_slope(
        profile, _Param(c_ref, u_tab / root, 1.0 / root), z_lo, z_hi, offset
    )
    return np.interp(np.minimum(X, float(x_max)), x_tab, u_tab)


@dataclass(frozen=True)
class EigenrayDerivatives:
    """Exact derivatives of an eigenray's launch angle and travel time (all at fixed others).

    Attributes
    ----------
    launch_angle_distance : ndarray
        d theta_0 / dX [rad/m].
    launch_angle_receiver_depth : ndarray
        d theta_0 / dz_r [rad/m].
    launch_angle_speed_offset : ndarray
        d theta_0 / dc0 [rad s/m] for a uniform offset c0 added to the whole profile.
    travel_time_distance : ndarray
        dT/dX = xi [s/m] (the horizontal slowness).
    travel_time_receiver_depth : ndarray
        dT/dz_r = sin(theta_r)/c_r [s/m] (the vertical slowness at the receiver).
    travel_time_speed_offset : ndarray
        dT/dc0 [s²/m].
    launch_angle_source_depth : ndarray
        d theta_0 / dz_s [rad/m] (c(z_s) changes too: the gradient on the side the ray leaves).
    travel_time_source_depth : ndarray
        dT/dz_s = -sin(theta_0)/c_s [s/m].
    """

    launch_angle_distance: FloatArray
    launch_angle_receiver_depth: FloatArray
    launch_angle_speed_offset: FloatArray
    travel_time_distance: FloatArray
    travel_time_receiver_depth: FloatArray
    travel_time_speed_offset: FloatArray
    launch_angle_source_depth: FloatArray
    travel_time_source_depth: FloatArray


def eigenray_derivatives(profile: SoundSpeedProfile, ray: Eigenray) -> EigenrayDerivatives:
    """Derivatives of :func:`eigenray` outputs by implicit differentiation of x(xi; z_r, c0) = X.

    With x_xi = dx/dxi, dxi/dX = 1/x_xi; dx/dz_r = cot(theta_r) so dxi/dz_r = -cot(theta_r)/x_xi;
    dxi/dc0 = -(dx/dc0)/x_xi. The launch angle obeys cos(theta_0) = xi (c_s + c0), hence
    d theta_0 = -(c_s dxi + xi dc0)/sin(theta_0); moving the source changes x by -cot(theta_0)
    dz_s and c_s by g_s dz_s. The time obeys dt/dxi = xi dx/dxi, hence
    dT/dX = xi, dT/dz_r = sin(theta_r)/c_r and dT/dc0 = dt/dc0 - xi dx/dc0 (at fixed xi).
    Signs: derivatives are those of the signed angles (positive downward); ``receiver_depth``
    derivatives move the receiver. A direct ray goes from the source toward the receiver; any
    other eigenray (:meth:`Eigenrays.arrival`) carries the directions it leaves and arrives in
    and its path's dx/dc0 and dt/dc0, and is differentiated the same way.

    Parameters
    ----------
    profile : SoundSpeedProfile
        The profile the ray was computed in.
    ray : Eigenray

    Returns
    -------
    EigenrayDerivatives
    """
    xi, zs, zr = ray.ray_parameter, ray.source_depth, ray.receiver_depth
    off = ray.speed_offset
    param = _Param(ray.reference_speed, xi * ray.reference_speed, ray.reference_sine)
    if ray.launch_sign is not None:  # any eigenray: its path's own sums and directions
        assert ray.arrival_sign is not None
        assert ray.distance_offset_slope is not None
        assert ray.time_offset_slope is not None
        sgn_s, sgn_r = ray.launch_sign, ray.arrival_sign
        dx_dc, dt_dc = ray.distance_offset_slope, ray.time_offset_slope
    else:  # a direct ray: from the source toward the receiver
        sgn_s = sgn_r = np.where(zr > zs, 1.0, -1.0)
        z_lo, z_hi = np.minimum(zs, zr), np.maximum(zs, zr)
        if _is_uniform(z_lo) and _is_uniform(z_hi):
            lo, hi = float(np.asarray(z_lo).flat[0]), float(np.asarray(z_hi).flat[0])
            dx_dc, dt_dc = _offset_sensitivity(profile, param, lo, hi, _uniform(off))
        else:
            dx_dc, dt_dc = _offset_sensitivity(profile, param, z_lo, z_hi, off)
    cs = np.interp(zs, profile.depth, profile.speed) + off
    cr = np.interp(zr, profile.depth, profile.speed) + off
    ss, sr = param.s(cs), param.s(cr)
    x_xi = ray.distance_slope
    with np.errstate(divide="ignore", invalid="ignore"):
        dxi_dX = 1.0 / x_xi
        # moving the receiver along its arrival direction lengthens x by cot(theta_r); moving
        # the source along its launch direction shortens it by cot(theta_0)
        dxi_dzr = -sgn_r * (xi * cr / sr) / x_xi
        dxi_dc = -dx_dc / x_xi
        dxi_dzs = sgn_s * (xi * cs / ss) / x_xi
        gs = source_side_gradient(profile, zs, down=sgn_s > 0)
        k = -sgn_s / ss
        return EigenrayDerivatives(
            launch_angle_distance=k * cs * dxi_dX,
            launch_angle_receiver_depth=k * cs * dxi_dzr,
            launch_angle_speed_offset=k * (cs * dxi_dc + xi),
            travel_time_distance=xi,
            travel_time_receiver_depth=sgn_r * sr / cr,
            travel_time_speed_offset=dt_dc - xi * dx_dc,
            launch_angle_source_depth=k * (cs * dxi_dzs + xi * gs),
            travel_time_source_depth=-sgn_s * ss / cs,
        )


def source_side_gradient(
    profile: SoundSpeedProfile, depth: ArrayLike, *, down: ArrayLike
) -> FloatArray:
    """dc/dz [1/s] of the layer a ray leaves ``depth`` through (below if ``down``, else above).

    At a node the profile has two gradients; a ray going down samples the one below.
    """
    z = np.asarray(depth, dtype=float)
    below = np.searchsorted(profile.depth, z, side="right") - 1
    above = np.searchsorted(profile.depth, z, side="left") - 1
    i = np.clip(np.where(down, below, above), 0, profile.n_layers - 1)
    return profile.gradient[i]


@dataclass(frozen=True)
class RayEndpoint:
    """Where a ray is after a travel time (:func:`ray_endpoint_at_time`).

    Attributes
    ----------
    depth, horizontal_distance : ndarray
        [m]; NaN where status is not OK.
    status : ndarray of int
        OK, TURNED (the time runs past the turning point) or OUTSIDE (past the profile).
    """

    depth: FloatArray
    horizontal_distance: FloatArray
    status: np.ndarray


def _depth_at_time(
    time_to: Callable[[FloatArray], FloatArray],
    target: FloatArray,
    scale: FloatArray,
    z: FloatArray,
    bracket: tuple[FloatArray, FloatArray],
    speed: Callable[[FloatArray], FloatArray],
    abs_sine: Callable[[FloatArray], FloatArray],
    sgn: FloatArray,
    frozen: np.ndarray,
    *,
    rtol: float,
    max_iter: int,
) -> FloatArray:
    """The depth [m] along a ray leg where ``time_to`` reaches ``target`` [s]: safeguarded
    Newton on the travel time, dt/dz = 1 / (c |sin θ|), inside the bracket (the two ends of the
    leg, narrowed at every step; a step leaving it is a bisection). Rays with ``frozen`` set, or
    within ``rtol`` · ``scale`` of the target, keep their depth. ``sgn`` is +1 where the leg
    goes down; ``speed(z)`` is c at depth z and ``abs_sine(c)`` the ray's |sin θ| there (Snell's
    law). Shared by the direct ray of :func:`ray_endpoint_at_time` and the turned or reflected
    leg that :func:`_follow` solves."""
    lo, hi = bracket[0].copy(), bracket[1].copy()
    for _ in range(max_iter):
        f = time_to(z) - target
        done = np.abs(f) <= rtol * np.maximum(scale, 1e-300)
        if np.all(done | frozen):
            break
        before = f < 0.0  # not yet far enough along the ray
        lo = np.where(before, z, lo)
        hi = np.where(before, hi, z)
        c = speed(z)
        with np.errstate(divide="ignore", invalid="ignore"):
            znew = z - sgn * f * c * abs_sine(c)
        inside = (znew - lo) * (znew - hi) < 0.0
        z = np.where(done, z, np.where(inside, znew, 0.5 * (lo + hi)))
    return z


def ray_endpoint_at_time(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    launch_angle: ArrayLike,
    travel_time: ArrayLike,
    speed_offset: ArrayLike = 0.0,
    rtol: float = 1e-13,
    max_iter: int = 100,
    follow_turns: bool | None = None,
) -> RayEndpoint:
    """Depth and horizontal distance of a ray after ``travel_time`` (the fix's inverse).

    Solves t(xi; z_s -> z) = T for z by a safeguarded Newton iteration (dt/dz = 1/(c s),
    bisection whenever a step leaves the bracket), then x follows in closed form. With
    ``follow_turns`` the ray goes on through its turning points and reflections (surface,
    bottom): a ray between its bounds z_up and z_dn repeats legs of time and distance
    t(z_up -> z_dn) and x(z_up -> z_dn), so the leg that holds T is found from the first
    leg's time and whole traverses, and z is solved inside it. Without it a ray past its
    first turning point is TURNED (the direct model).

    ``follow_turns`` None: the profile's arrival decides (:data:`usblkit.vocab.ARRIVALS`,
    ``"first"`` follows, ``"direct"`` does not). A ray that leaves the table (no bottom) is
    OUTSIDE.

    Parameters
    ----------
    profile : SoundSpeedProfile
    source_depth : array_like
        [m], inside the table.
    launch_angle : array_like
        [rad], in [-pi/2, pi/2], positive downward (not 0).
    travel_time : array_like
        One-way time T [s], >= 0.
    speed_offset : array_like
        Added to the profile's speeds [m/s] (a uniform error of the table), one per ray or
        one for all; the speeds stay positive.

    Returns
    -------
    RayEndpoint
    """
    zs = profile.check_depth("source_depth", source_depth)
    th = check_range("launch_angle", launch_angle, lo=-np.pi / 2, hi=np.pi / 2, unit="rad")
    T = check_nonnegative("travel_time", travel_time, unit="s")
    if np.any(th == 0.0):
        raise ValueError("launch_angle must not be 0 (a horizontal ray never changes depth)")
    off = _check_offset(profile, speed_offset)
    zs, th, T = np.broadcast_arrays(zs, th, T)
    down = th > 0.0
    cs = np.interp(zs, profile.depth, profile.speed) + off
    ray = _Param(cs, np.cos(th), np.abs(np.sin(th)))
    xi = ray.xi
    z_far = np.where(down, profile.depth[-1], profile.depth[0])
    z_turn = _first_turning_depth(
        profile, xi, np.where(down, zs, z_far), np.where(down, z_far, zs), down, off
    )
    z_end = np.where(np.isfinite(z_turn), z_turn, z_far)

    def time_to(z: FloatArray) -> FloatArray:
        return _travel_time(profile, ray, np.minimum(zs, z), np.maximum(zs, z), off)

    t_end = time_to(z_end)
    status = np.where(T > t_end, np.where(np.isfinite(z_turn), 1, 3), 0).astype(np.int8)
    Tg = np.where(status == 0, T, 0.0)
    lo, hi = zs.copy(), z_end.copy()  # bracket in depth along the ray
    sgn = np.where(down, 1.0, -1.0)
    z = np.clip(zs + sgn * Tg * cs * ray.s(cs), np.minimum(lo, hi), np.maximum(lo, hi))
    z = _depth_at_time(
        time_to, Tg, Tg, z, (lo, hi), lambda zz: np.interp(zz, profile.depth, profile.speed) + off,
        ray.s, sgn, status != 0, rtol=rtol, max_iter=max_iter,
    )  # fmt: skip
    ok = status == 0
    x, _ = _distance_and_slope(profile, ray, np.minimum(zs, z), np.maximum(zs, z), off)
    if follow_turns is None:
        follow_turns = ARRIVALS.get(profile.arrival).follows_turns
    if follow_turns:
        redo = ~ok | (profile.bottom_depth is not None)
        if np.any(redo):
            z_f, x_f, st_f = _follow(profile, zs[redo], th[redo], T[redo], np.broadcast_to(
                np.asarray(off, dtype=float), zs.shape)[redo], rtol, max_iter)  # fmt: skip
            z, x, status = np.array(z, dtype=float), np.array(x, dtype=float), status.copy()
            z[redo], x[redo], status[redo] = z_f, x_f, st_f
            ok = status == 0
    return RayEndpoint(
        depth=np.where(ok, z, np.nan), horizontal_distance=np.where(ok, x, np.nan), status=status
    )


def _follow(
    profile: SoundSpeedProfile,
    zs: FloatArray,
    th: FloatArray,
    T: FloatArray,
    off: FloatArray,
    rtol: float,
    max_iter: int,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Depth, distance and status after T of rays followed through turning points and
    reflections (:func:`ray_endpoint_at_time`)."""
    w = _water(profile)
    if profile.bottom_depth is not None:
        check_range("source_depth", zs, lo=float(w.z[0]), hi=float(w.z[-1]), unit="m")
    cs = np.interp(zs, w.z, w.c) + off
    rays = _Rays(w, cs, np.cos(th), np.abs(np.sin(th)), off)
    b = rays.bounds(zs, zs)
    down = th > 0.0
    W = b.P + b.R  # one traverse between the bounds
    first = np.where(down, b.R, b.P)  # source to the first bound
    first_open = np.where(down, b.lower, b.upper) == _OPEN
    other_open = np.where(down, b.upper, b.lower) == _OPEN
    t1 = first[1]
    past = T > t1
    closed = np.isfinite(W[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(past & closed, np.floor((T - t1) / np.where(closed, W[1], 1.0)), 0.0)
        tau = np.where(past, T - t1 - np.where(closed, m * W[1], 0.0), T)
        m = np.where(past & closed & (tau > W[1]), m + 1, m)  # rounding
        tau = np.clip(np.where(past, T - t1 - np.where(closed, m * W[1], 0.0), T), 0.0, None)
    outside = past & (first_open | ((m >= 1) & other_open))
    outside |= ~np.isfinite(tau)
    # the leg that holds T: from the source in the launch direction, or from a bound
    leg_down = np.where(past, ~down ^ (m % 2 == 1), down)
    at_lower = leg_down == False  # noqa: E712  (an up leg starts at the lower bound)
    start = np.where(past, np.where(at_lower, b.lower_depth, b.upper_depth), zs)
    stop = np.where(leg_down, b.lower_depth, b.upper_depth)
    stop = np.where(np.isnan(stop), np.where(leg_down, w.z[-1], w.z[0]), stop)
    start = np.where(outside, zs, start)
    tau = np.where(outside, 0.0, tau)
    lo, hi = np.minimum(start, stop), np.maximum(start, stop)

    from_bound = past & ~outside

    def along(zz: FloatArray) -> FloatArray:
        """(x, t) from the leg's start to zz: a bound's own sums (exact at a turning point,
        where a layer sum to an interpolated end speed would lose digits), else a segment."""
        seg = rays.segment(np.minimum(start, zz), np.maximum(start, zz))
        if np.any(from_bound):
            own = rays.bounds(zz, zz)
            seg = np.where(from_bound, np.where(at_lower, own.R, own.P), seg)
        return seg[:2]

    def time_to(zz: FloatArray) -> FloatArray:
        return along(zz)[1]

    t_leg = time_to(stop)
    outside |= tau > t_leg * (1.0 + 1e-12) + 1e-15
    z = np.clip(start + np.where(leg_down, 1.0, -1.0) * tau * cs * 0.5, lo, hi)
    sgn = np.where(leg_down, 1.0, -1.0)
    z = _depth_at_time(
        time_to, tau, T, z, (start, stop), lambda zz: np.interp(zz, w.z, w.c) + off, rays.s, sgn,
        outside, rtol=rtol, max_iter=max_iter,
    )  # fmt: skip
    x_leg = along(z)[0]
    x = np.where(past, first[0] + np.where(closed, m * W[0], 0.0), 0.0) + x_leg
    status = np.where(outside, RayStatus.OUTSIDE, RayStatus.OK).astype(np.int8)
    return np.where(outside, np.nan, z), np.where(outside, np.nan, x), status


@dataclass(frozen=True)
class RayTable:
    """Eigenrays between two fixed depths tabulated over horizontal distance (a ray table).

    What a USBL processor does in real time: the launch angle theta_0(X) and travel time T(X)
    of :func:`eigenray` at n distances, with their exact derivatives
    (:func:`eigenray_derivatives`), interpolated by cubic Hermite polynomials (error O(h⁴)).
    Build once per AUV depth; evaluating costs a few array operations per query.

    Attributes
    ----------
    source_depth, receiver_depth : float
        [m].
    distance : ndarray, shape (n,)
        Nodes X_i [m], from 0.
    launch_angle, travel_time : ndarray, shape (n,)
        theta_0 [rad] and T [s] at the nodes.
    launch_angle_slope, travel_time_slope : ndarray, shape (n,)
        d theta_0/dX [rad/m] and dT/dX [s/m] at the nodes.
    """

    source_depth: float
    receiver_depth: float
    distance: FloatArray
    launch_angle: FloatArray
    travel_time: FloatArray
    launch_angle_slope: FloatArray
    travel_time_slope: FloatArray

    @classmethod
    def build(
        cls,
        profile: SoundSpeedProfile,
        *,
        source_depth: float,
        receiver_depth: float,
        max_distance: float,
        spacing: float = 5.0,
    ) -> RayTable:
        """Tabulate from X = 0 to ``max_distance`` [m] every ``spacing`` [m] (or closer).

        Raises
        ------
        ValueError
            If ``max_distance`` reaches into the shadow zone (no direct ray).
        """
        Xmax = float(check_range("max_distance", max_distance, lo=0.0, lo_open=True, unit="m"))
        h = float(check_range("spacing", spacing, lo=0.0, hi=Xmax, lo_open=True, unit="m"))
        X = np.linspace(0.0, Xmax, int(np.ceil(Xmax / h - 1e-9)) + 1)
        ray = eigenray(
            profile, source_depth=source_depth, receiver_depth=receiver_depth, horizontal_distance=X
        )
        if np.any(ray.status != RayStatus.OK):
            first = float(X[np.argmax(ray.status != RayStatus.OK)])
            raise ValueError(
                f"max_distance must be in (0, {first:g}) m: beyond it no direct ray reaches "
                f"depth {receiver_depth:g} m from {source_depth:g} m (shadow zone)"
            )
        d = eigenray_derivatives(profile, ray)
        return cls(
            source_depth=float(source_depth),
            receiver_depth=float(receiver_depth),
            distance=X,
            launch_angle=ray.launch_angle,
            travel_time=ray.travel_time,
            launch_angle_slope=d.launch_angle_distance,
            travel_time_slope=d.travel_time_distance,
        )

    def __call__(self, horizontal_distance: ArrayLike) -> tuple[FloatArray, ...]:
        """(theta_0, T, d theta_0/dX, dT/dX) at X [m] in [0, max_distance] by Hermite cubics."""
        X = check_range(
            "horizontal_distance",
            horizontal_distance,
            lo=0.0,
            hi=float(self.distance[-1]),
            unit="m",
        )
        nodes = self.distance
        i = np.clip(np.searchsorted(nodes, X, side="right") - 1, 0, nodes.size - 2)
        h = nodes[i + 1] - nodes[i]
        s = (X - nodes[i]) / h
        out = []
        for y, dy in ((self.launch_angle, self.launch_angle_slope),
                      (self.travel_time, self.travel_time_slope)):  # fmt: skip
            y0, y1, m0, m1 = y[i], y[i + 1], dy[i] * h, dy[i + 1] * h
            s2, s3 = s * s, s * s * s
            val = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * y1
            val = val + (s3 - s2) * m1
            der = ((6 * s2 - 6 * s) * y0 + (3 * s2 - 4 * s + 1) * m0 + (6 * s - 6 * s2) * y1
                   + (3 * s2 - 2 * s) * m1) / h  # fmt: skip
            out.extend([val, der])
        theta, dtheta, T, dT = out
        return theta, T, dtheta, dT


# ------------------------------------------------------------------------------------------
# Every eigenray: turning points and reflections
# ------------------------------------------------------------------------------------------
#
# A ray of Snell invariant xi oscillates between an upper and a lower bound around its
# source: a turning point (c(z) = 1/xi) or a reflecting boundary (the surface when the table
# starts at 0 m, the bottom when one is given). With P, Q and R the sums over
# [z_up, z_lo], [z_lo, z_hi] and [z_hi, z_dn] (z_lo, z_hi the shallower and deeper of source
# and receiver), a ray that leaves in direction d and meets k bounds on the way has
#
#     x = alpha P + beta Q + gamma R,   k odd:  (k-1, k, k+1) leaving down, (k+1, k, k-1) up;
#                                       k even: (k, k+1, k) toward the receiver, (k, k-1, k)
#                                               away from it,
#
# and the same for t and every derivative (all are sums over the path). Each bound crossed
# down is a lower turning point or a bottom reflection, each crossed up an upper turning point
# or a surface reflection. The rays are parametrized by phi, the grazing angle they would have
# where the speed is c_* = max c over [z_lo, z_hi]: xi = cos(phi)/c_*, phi in (0, pi/2). The
# bounds jump (x is discontinuous in phi) where 1/xi passes a running maximum of c(z) that is
# a local maximum ("a breakpoint": the shadow edge of a duct); between breakpoints x(phi) is
# continuous. The search tabulates every family on a grid of phi with the breakpoints and the
# extrema of x(phi) (its caustics) inserted, so that each cell is monotone, and refines each
# cell that brackets X by a safeguarded Newton iteration, all cells of all rays at once.

#: the grid of phi in each family's table (plus breakpoints and extrema)
_GRID = 64
#: kinds of a ray's bound
_OPEN, _TURN, _REFLECT = 0, 1, 2


@dataclass(frozen=True)
class _Water:
    """The nodes a ray can use (down to the bottom, if given) and which ends reflect."""

    z: FloatArray
    c: FloatArray
    g: FloatArray
    top_reflects: bool
    bottom_reflects: bool


def _water(profile: SoundSpeedProfile) -> _Water:
    z, c = profile.depth, profile.speed
    if profile.bottom_depth is not None:
        zb = float(profile.bottom_depth)
        keep = z < zb
        z = np.concatenate([z[keep], [zb]])
        c = np.concatenate([c[keep], [np.interp(zb, profile.depth, profile.speed)]])
    return _Water(
        z, c, np.diff(c) / np.diff(z), bool(z[0] == 0.0), profile.bottom_depth is not None
    )


@dataclass(frozen=True)
class _Bounds:
    """The path sums of rays (each array's last axis is the ray) and their two bounds."""

    P: FloatArray  # (5, M): x, t, dx/dxi, dx/dc0, dt/dc0 over [z_up, z_lo]
    Q: FloatArray  # over [z_lo, z_hi]
    R: FloatArray  # over [z_hi, z_dn]
    upper: np.ndarray  # kind of the upper bound: _OPEN, _TURN or _REFLECT
    lower: np.ndarray
    upper_depth: FloatArray  # turning depth, or the boundary's depth
    lower_depth: FloatArray


class _Rays:
    """Rays (c0, cos0, sin0) with per-ray speed offsets in the water ``w``: their path sums
    between two depths (:func:`usblkit._kernels.ray_bounds`, a loop over each ray's nodes)."""

    def __init__(self, w: _Water, c0: FloatArray, cos0: FloatArray, sin0: FloatArray,
                 off: FloatArray, full: bool = True) -> None:  # fmt: skip
        c0, cos0, sin0, off = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                                    for a in (c0, cos0, sin0, off)))  # fmt: skip
        self.w, self.c0, self.cos0, self.sin0, self.off = w, c0, cos0, sin0, off
        self.full = full
        with np.errstate(divide="ignore", invalid="ignore"):
            self.xi = cos0 / c0
            self.cv = c0 / cos0

    def _args(self) -> tuple[Any, Any]:
        w = self.w
        return (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects), (
            self.c0, self.cos0, self.sin0, self.off)  # fmt: skip

    def speed(self, z: FloatArray) -> FloatArray:
        return np.interp(z, self.w.z, self.w.c) + self.off

    def s(self, c: FloatArray) -> FloatArray:
        c0 = self.c0
        return np.sqrt(np.maximum((c0 - c) * (c0 + c) + (c * self.sin0) ** 2, 0.0)) / c0

    def segment(self, za: FloatArray, zb: FloatArray) -> FloatArray:
        """Sums over [za, zb] (per ray, no turning point inside), shape (5, M)."""
        water, rays = self._args()
        za, zb = np.broadcast_to(za, self.c0.shape), np.broadcast_to(zb, self.c0.shape)
        return _kernels.ray_segments(water, rays, za, zb, full=self.full)

    def bounds(self, z_lo: FloatArray, z_hi: FloatArray) -> _Bounds:
        """P, Q, R and the bounds of rays between z_lo <= z_hi (1/xi >= c on [z_lo, z_hi])."""
        water, rays = self._args()
        shape = self.c0.shape
        P, Q, R, kinds, depths = _kernels.ray_bounds(
            water, rays, np.broadcast_to(z_lo, shape), np.broadcast_to(z_hi, shape),
            full=self.full,
        )  # fmt: skip
        return _Bounds(P, Q, R, kinds[0], kinds[1], depths[0], depths[1])


@dataclass(frozen=True)
class _Family:
    """Rays that leave down (or up) and meet ``k`` >= 1 bounds before the receiver."""

    down: bool
    k: int

    @property
    def n_lower(self) -> int:
        return (self.k + 1) // 2 if self.down else self.k // 2

    @property
    def n_upper(self) -> int:
        return self.k - self.n_lower

    @property
    def launch_sign(self) -> float:
        return 1.0 if self.down else -1.0

    @property
    def arrival_sign(self) -> float:
        return self.launch_sign * (1.0 if self.k % 2 == 0 else -1.0)

    def coefficients(self, source_above: np.ndarray) -> FloatArray:
        """(alpha, beta, gamma) on (P, Q, R), shape (3, M)."""
        k = float(self.k)
        if self.k % 2:
            c = (k - 1, k, k + 1) if self.down else (k + 1, k, k - 1)
            return np.broadcast_to(np.array(c)[:, None], (3, source_above.size))
        toward = source_above == self.down
        return np.stack([np.full(source_above.shape, k), np.where(toward, k + 1, k - 1),
                         np.full(source_above.shape, k)])  # fmt: skip

    def valid(self, b: _Bounds) -> np.ndarray:
        ok = np.ones(b.upper.shape, dtype=bool)
        if self.n_lower:
            ok &= b.lower != _OPEN
        if self.n_upper:
            ok &= b.upper != _OPEN
        return ok


def _combine(co: FloatArray, terms: FloatArray) -> FloatArray:
    """sum_j co_j terms_j over (P, Q, R) (co's axis -2, terms' axis 0), a part the ray never
    visits (co = 0) not counted (it is NaN when that side of the table is open)."""
    return np.sum(np.where(co == 0.0, 0.0, co * terms), axis=-2)


@functools.cache
def _family_table(fams: tuple[_Family, ...]) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """Each family's (alpha, beta, gamma) for a source below / above the receiver, shape
    (F, 3, 2), and its numbers of lower and upper bounds, (F,) each."""
    sides = np.array([False, True])
    out = (np.stack([f.coefficients(sides) for f in fams]),
           np.array([f.n_lower for f in fams]), np.array([f.n_upper for f in fams]))  # fmt: skip
    for a in out:
        a.flags.writeable = False
    return out


def _families(max_events: int) -> tuple[_Family, ...]:
    return tuple(_Family(d, k) for k in range(1, max_events + 1) for d in (True, False))


@dataclass(frozen=True)
class _Pairs:
    """Depth pairs (with a speed offset) of a search: the rays' reference speed c_* and the
    source's side."""

    z_lo: FloatArray
    z_hi: FloatArray
    off: FloatArray
    c_star: FloatArray
    source_above: np.ndarray


def _rays_at(
    w: _Water, pairs: _Pairs, idx: np.ndarray, phi: FloatArray, full: bool = True
) -> _Rays:
    return _Rays(w, pairs.c_star[idx], np.cos(phi), np.sin(phi), pairs.off[idx], full)


def _evaluate(
    w: _Water, pairs: _Pairs, idx: np.ndarray, phi: FloatArray, fams: tuple[_Family, ...]
) -> tuple[FloatArray, FloatArray, np.ndarray, _Bounds, _Rays]:
    """x and dx/dphi of every family at rays (pairs[idx], phi), shape (F, M); and validity."""
    rays = _rays_at(w, pairs, idx, phi, full=False)
    b = rays.bounds(pairs.z_lo[idx], pairs.z_hi[idx])
    dxi_dphi = -np.sin(phi) / pairs.c_star[idx]
    co, n_lower, n_upper = _family_table(fams)
    above = pairs.source_above[idx]
    C = co[:, :, above.astype(np.intp)]  # (F, 3, M)
    x = _combine(C, np.stack([b.P[0], b.Q[0], b.R[0]]))
    dx = _combine(C, np.stack([b.P[2], b.Q[2], b.R[2]])) * dxi_dphi
    ok = ((n_lower[:, None] == 0) | (b.lower != _OPEN)[None, :]) & (
        (n_upper[:, None] == 0) | (b.upper != _OPEN)[None, :]
    )
    ok &= np.isfinite(x)
    return x, dx, ok, b, rays


def _blocked(
    w: _Water, pairs: _Pairs, idx: np.ndarray, phi: FloatArray, fams: tuple[_Family, ...]
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """:func:`_evaluate`'s x, dx/dphi and validity."""
    x, dx, ok, _, _ = _evaluate(w, pairs, idx, phi, fams)
    return x, dx, ok


def _phi_of_speed(cv: FloatArray, c_star: FloatArray) -> FloatArray:
    return np.arctan2(np.sqrt(np.maximum((cv - c_star) * (cv + c_star), 0.0)), c_star)


#: the grid's largest step in grazing angle [rad], at any pair's c_* (the former 64 cells)
_STEP = 0.5 * np.pi / _GRID
#: grazing angle [rad] of the first entry of each pair's table (at c_*)
_EDGE = 1e-9
#: relative offset of a breakpoint's two entries from its speed
_BREAK = 1e-12
#: grids of rays kept per profile (one per speed offset)
_GRIDS_KEPT = 8
#: a grid's running sums are made for a speed offset shared by at least this many depth pairs
#: (or already made), and only while nodes x rays stays below _GRID_MAX_ENTRIES (~12 floats
#: each); other pairs' tables are evaluated on the same rays by the exact path sums
_GRID_MIN_PAIRS = 8
_GRID_MAX_ENTRIES = 400_000


@dataclass(frozen=True)
class _Grid:
    """Rays shared by every depth pair of a profile and speed offset: ray k is horizontal
    where the speed is cv[k] (ascending), and ``sums`` holds its running sums over the nodes
    (:func:`usblkit._kernels.ray_grid`; empty where they are not made, :func:`_grid_of`).
    For any c_* the grazing angles arccos(c_*/cv) of the rays faster than c_* are at most
    :data:`_STEP` apart: cv grows by the factor 1/cos(_STEP) from the slowest node to the
    fastest, then as c_max/cos(psi) with psi in steps of _STEP to the vertical. Each local
    maximum C_j of the speeds (a possible breakpoint) adds the rays C_j (1 -+ _BREAK);
    ``left`` is j at the first of the two, -1 elsewhere."""

    cv: FloatArray
    left: np.ndarray
    sums: tuple[Any, ...]


def _speed_peaks(c: FloatArray) -> np.ndarray:
    """The nodes where the speeds ``c`` have a local maximum (possible breakpoints); a
    speed offset adds the same to every node and keeps them."""
    prev = np.r_[-np.inf, c[:-1]]
    nxt = np.r_[c[1:], -np.inf]
    return np.flatnonzero((c >= prev) & (c >= nxt) & ((c > prev) | (c > nxt)))


def _grid_speeds(w: _Water, off: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """The grids' cv and left (:class:`_Grid`) of ``w`` at the speed offsets ``off`` (M,):
    shape (M, K), each row ascending, padded with +inf (left -1) to the longest row."""
    off = np.asarray(off, dtype=float).reshape(-1)
    lo, hi = float(w.c.min()) + off, float(w.c.max()) + off  # the extremes of w.c + off
    ratio = 1.0 / np.cos(_STEP)
    n_turn = np.floor(np.log(hi / lo) / np.log(ratio)).astype(np.int64) + 1
    j = np.arange(int(n_turn.max()))
    turning = lo[:, None] * ratio ** j[None, :]
    turning = np.where((j < n_turn[:, None]) & (turning < hi[:, None]), turning, np.inf)
    steep = hi[:, None] / np.cos(np.r_[_STEP * np.arange(_GRID), 0.5 * np.pi - _EDGE])
    peak = _speed_peaks(w.c)
    c_peak = w.c[peak][None, :] + off[:, None]
    # the ray horizontal exactly at a local maximum grazes it (x jumps on its far side): not
    # an entry, the breakpoint's two rays bracket it
    at_peak = np.any(steep[:, :, None] == c_peak[:, None, :], axis=2)
    steep = np.where(at_peak, np.inf, steep)
    cv = np.concatenate([turning, steep, c_peak * (1.0 - _BREAK), c_peak * (1.0 + _BREAK)],
                        axis=1)  # fmt: skip
    left = np.concatenate([np.full(turning.shape[1] + steep.shape[1], -1), peak,
                           np.full(peak.size, -1)])  # fmt: skip
    order = np.argsort(cv, axis=1, kind="stable")
    return np.take_along_axis(cv, order, axis=1), left[order]


def _grid_of(profile_grids: dict[float, _Grid], w: _Water, off: float, n_pairs: int) -> _Grid:
    """The grid of ``w`` at offset ``off``: with its running sums if they are kept for the
    profile (made once: the profile is frozen) or worth making for ``n_pairs`` pairs
    (:data:`_GRID_MIN_PAIRS`, :data:`_GRID_MAX_ENTRIES`), else without (``sums`` empty)."""
    grid = profile_grids.get(off)
    if grid is not None:
        return grid
    cv2, left2 = _grid_speeds(w, np.array([off]))
    keep = np.isfinite(cv2[0])
    cv, left = cv2[0][keep], left2[0][keep]
    if n_pairs < _GRID_MIN_PAIRS or w.z.size * cv.size > _GRID_MAX_ENTRIES:
        return _Grid(cv, left, ())
    while len(profile_grids) >= _GRIDS_KEPT:
        profile_grids.pop(next(iter(profile_grids)))
    grid = profile_grids[off] = _Grid(cv, left, _kernels.ray_grid((w.z, w.c, w.g), off, cv))
    return grid


def _exact_tables(
    w: _Water,
    pairs: _Pairs,
    m: np.ndarray,
    speeds: tuple[FloatArray, np.ndarray],
    k0: np.ndarray,
    G: int,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """What :func:`usblkit._kernels.grid_tables` gives for pairs ``m`` (without ``reach``),
    from the exact path sums of the same rays (:func:`usblkit._kernels.ray_bounds`), all
    pairs at once; ``speeds``: each pair's grid cv (M, K), +inf padded, and its length."""
    cv, K = speeds
    M = m.size
    k = k0[m][:, None] + np.arange(G)[None, :] - 1  # (M, G), entry 0: the grazing ray
    edge = np.arange(G)[None, :] == 0
    inside = (k < K[:, None]) & ~edge
    cs = np.broadcast_to(pairs.c_star[m][:, None], (M, G))
    kk = np.clip(k, 0, K[:, None] - 1)
    c0 = np.where(inside, cv[np.arange(M)[:, None], kk], cs)
    cos0 = np.where(edge, np.cos(_EDGE), 1.0)
    sin0 = np.where(edge, np.sin(_EDGE), 0.0)
    offs = np.broadcast_to(pairs.off[m][:, None], (M, G))
    c0_, cos_, sin_, off_ = (np.broadcast_to(a, (M, G)).reshape(-1) for a in (c0, cos0, sin0, offs))
    rays = _Rays(w, c0_, cos_, sin_, off_, full=False)
    b = rays.bounds(np.repeat(pairs.z_lo[m], G), np.repeat(pairs.z_hi[m], G))
    valid = (inside | edge).reshape(-1)
    X3 = np.where(valid, np.stack([b.P[0], b.Q[0], b.R[0]]), np.nan).reshape(3, M, G)
    D3 = np.where(valid, np.stack([b.P[2], b.Q[2], b.R[2]]), np.nan).reshape(3, M, G)
    kinds = np.where(valid, np.stack([b.upper, b.lower]), _OPEN).astype(np.int8)
    return X3, D3, kinds.reshape(2, M, G)


def _breakpoint_nodes(w: _Water, pairs: _Pairs, nodes: np.ndarray) -> np.ndarray:
    """(Mp, len(nodes)): whether each of ``nodes`` (local maxima of the speeds) is a
    breakpoint of each pair: below z_hi (above z_lo), faster than c_* and than every node
    between it and the pair (a running maximum from the pair that is a local maximum)."""
    out = np.zeros((pairs.z_lo.size, nodes.size), dtype=bool)
    first_below = np.searchsorted(w.z, pairs.z_hi, side="right")  # first node below z_hi
    last_above = np.searchsorted(w.z, pairs.z_lo, side="left") - 1  # last node above z_lo
    for i, j in enumerate(nodes):
        # the fastest node strictly between the pair and node j (-inf if none)
        head = np.r_[np.maximum.accumulate(w.c[:j][::-1])[::-1], -np.inf]  # max c[m:j]
        tail = np.r_[-np.inf, np.maximum.accumulate(w.c[j + 1 :])]  # max c[j+1:m+1]
        below = (first_below <= j) & (w.c[j] > head[np.minimum(first_below, j)])
        above = (last_above >= j) & (w.c[j] > tail[np.maximum(last_above - j, 0)])
        faster = w.c[j] + pairs.off > pairs.c_star
        out[:, i] = faster & (below | above)
    return out


@dataclass(frozen=True)
class _Entries:
    """The pairs' tables on the shared grid (:func:`_grid_entries`): phi (Mp, G), the sums
    x and dx/dxi of P, Q, R (3, Mp, G), the bounds' kinds (2, Mp, G), cut (Mp, G) and each
    pair's first grid ray k0 (Mp,); ``grids``: the grids with running sums, by speed offset
    (the other pairs' entries come from the exact sums of their grids' rays)."""

    phi: FloatArray
    X3: FloatArray
    D3: FloatArray
    kinds: np.ndarray
    cut: np.ndarray
    k0: np.ndarray
    grids: dict[float, _Grid]


def _grid_entries(
    profile: SoundSpeedProfile,
    w: _Water,
    pairs: _Pairs,
    reach: FloatArray,
    *,
    exact: bool = True,
    window: tuple[FloatArray, FloatArray] | None = None,
) -> _Entries:
    """Each pair's table entries: the grazing ray at c_* (exact), then the grid's rays
    faster than c_* (:func:`usblkit._kernels.grid_tables`); only x_Q before the last entry
    whose x_Q exceeds the pair's largest distance ``reach`` [m] (no root lies there). Pairs
    whose speed offset gets no running sums (:func:`_grid_of`) are evaluated together, each
    on its own grid's rays (:func:`_exact_tables`); without ``exact`` their entries are left
    NaN (what :func:`_may_lead` needs: it searches those pairs' queries anyway). ``window``
    (xi_lo, xi_hi) (Mp,) [s/m]: on the running sums, only the cells whose ray parameters meet
    [xi_lo, xi_hi] (the others NaN: no root there is wanted)."""
    Mp = pairs.z_lo.size
    groups, inv, sizes = np.unique(pairs.off, return_inverse=True, return_counts=True)
    kept = profile._ray_grids
    known = np.isin(groups, np.fromiter(kept, dtype=float, count=len(kept)))
    grids: dict[float, _Grid] = {}
    rows: list[np.ndarray] = []
    for g in np.flatnonzero((sizes >= _GRID_MIN_PAIRS) | known):
        grid = _grid_of(kept, w, float(groups[g]), int(sizes[g]))
        if grid.sums:
            grids[float(groups[g])] = grid
            rows.append(np.flatnonzero(inv == g))
    rest = np.full(Mp, exact)
    for m in rows:
        rest[m] = False
    # each block of pairs: its rows, their grid speeds (1 or M, K), left, lengths (M,)
    blocks: list[tuple[np.ndarray, FloatArray, np.ndarray, np.ndarray, _Grid | None]] = [
        (m, g.cv[None, :], g.left[None, :], np.full(m.size, g.cv.size), g)
        for m, g in zip(rows, grids.values(), strict=True)
    ]
    if np.any(rest):
        m = np.flatnonzero(rest)
        cv, left = _grid_speeds(w, pairs.off[m])
        blocks.append((m, cv, left, np.isfinite(cv).sum(axis=1), None))
    k0 = np.empty(Mp, dtype=np.int64)
    for m, cv, _, _, _ in blocks:  # the first grid ray faster than c_*
        k0[m] = np.sum(cv <= pairs.c_star[m][:, None], axis=1)
    G = 1 + max((int(np.max(K - k0[m])) for m, _, _, K, _ in blocks), default=0)
    X3, D3 = np.full((3, Mp, G), np.nan), np.full((3, Mp, G), np.nan)
    kinds = np.full((2, Mp, G), _OPEN, dtype=np.int8)
    phi = np.full((Mp, G), np.nan)
    cut = np.zeros((Mp, G), dtype=bool)
    peaks = _speed_peaks(w.c)
    column = np.full(w.z.size, peaks.size)  # node -> column of rec (the last: no peak)
    column[peaks] = np.arange(peaks.size)
    rec = np.zeros((Mp, peaks.size + 1), dtype=bool)
    rec[:, :-1] = _breakpoint_nodes(w, pairs, peaks)
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    for m, cv, left, K, on in blocks:
        if on is not None:
            x3, d3, kd = _kernels.grid_tables(water, float(pairs.off[m[0]]), on.sums,
                                              (pairs.z_lo[m], pairs.z_hi[m], pairs.c_star[m]),
                                              k0[m], _EDGE, G, reach[m],
                                              None if window is None
                                              else (window[0][m], window[1][m]))  # fmt: skip
        else:
            x3, d3, kd = _exact_tables(w, pairs, m, (cv, K), k0, G)
        X3[:, m], D3[:, m], kinds[:, m] = x3, d3, kd
        e = np.arange(1, G)
        k = k0[m][:, None] + e[None, :] - 1
        inside = k < K[:, None]
        kk = np.minimum(k, K[:, None] - 1)
        r = np.arange(m.size)[:, None] if cv.shape[0] > 1 else 0
        phi[m, 0] = _EDGE
        phi[m, 1:] = np.where(inside, _phi_of_speed(cv[r, kk], pairs.c_star[m][:, None]), np.nan)
        node = left[r, kk]
        cut[m, 1:] = inside & (node >= 0) & rec[m[:, None], column[np.maximum(node, 0)]]
    return _Entries(phi, X3, D3, kinds, cut, k0, grids)


def _may_lead(
    profile: SoundSpeedProfile,
    w: _Water,
    fams: tuple[_Family, ...],
    pairs: _Pairs,
    which: tuple[np.ndarray, FloatArray, FloatArray, FloatArray, FloatArray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, _Entries]:
    """Per query (its pair's index, distance X [m], the direct ray's time [s], +inf where it
    is shadowed, and the ray parameters [s/m] xi_lo, xi_hi outside which none of its roots
    can: :func:`_direct_window`): whether a turned or reflected ray of ``fams`` might arrive
    first, from the tables (only the cells that meet a window of the pair's queries) and
    bounds of the time of any root in each cell
    (:func:`usblkit._kernels.lead_cells`): False only where none can. Also which queries the
    bounds could not look at (their offset's grid has no running sums: the whole search), the
    cells (3, n) (query, family, cell) where the first arrival may be, and the tables."""
    inverse, X, t_first, xi_lo, xi_hi = which
    reach = np.full(pairs.z_lo.size, -np.inf)
    np.maximum.at(reach, inverse, X)
    window = (np.full(pairs.z_lo.size, np.inf), np.full(pairs.z_lo.size, -np.inf))
    np.minimum.at(window[0], inverse, xi_lo)
    np.maximum.at(window[1], inverse, xi_hi)
    ent = _grid_entries(profile, w, pairs, reach, exact=False, window=window)
    co, n_lower, n_upper = _family_table(fams)
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    out = np.ones(X.size, dtype=bool)
    whole = np.ones(X.size, dtype=bool)
    found = [np.empty((3, 0), dtype=np.int64)]
    for o, grid in ent.grids.items():  # the pairs on other grids (no times) are searched
        m = np.flatnonzero(pairs.off == o)
        local = np.full(pairs.off.size, -1)
        local[m] = np.arange(m.size)
        q = np.flatnonzero(local[inverse] >= 0)
        whole[q] = False
        out[q], cells = _kernels.lead_cells(
            water, o, grid.sums, (pairs.z_lo[m], pairs.z_hi[m], pairs.c_star[m], ent.k0[m]),
            _EDGE, (ent.X3[:, m], ent.D3[:, m], ent.kinds[:, m], ent.phi[m], ent.cut[m]),
            (co, n_lower, n_upper), pairs.source_above[m], local[inverse[q]], X[q],
            t_first[q],
        )  # fmt: skip
        cells[0] = q[cells[0]]
        found.append(cells)
    return out, whole, np.concatenate(found, axis=1), ent


def _cell_rays(
    w: _Water,
    fams: tuple[_Family, ...],
    pairs: _Pairs,
    ent: _Entries,
    cells: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    X: FloatArray,
    tol: FloatArray,
    reach: tuple[FloatArray, FloatArray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, FloatArray]:
    """The roots in given table cells (query q, its pair p, family f, cell j between entries
    j and j + 1 of :func:`_grid_entries`) as :func:`_tables` and :func:`_other_families` find
    them for the pairs' smallest and largest distances ``reach`` [m], solved only there: a
    cell whose dx/dphi changes sign is split at its extremum where :func:`_tables` splits it
    (:func:`_extrema`, once per pair, family and cell), and each part that brackets X (a sign
    change of x - X) is refined (:func:`_refine`) from the same bracket as the whole search
    (the same root to the last bit). Returns (q, p, f, phi) per root."""
    q_i, p_i, f_i, j_i = cells
    co, _, _ = _family_table(fams)
    C = np.moveaxis(co[f_i, :, pairs.source_above[p_i].astype(np.intp)], -1, 0)  # (3, n)
    ends = (j_i, j_i + 1)
    x = [_combine(C, ent.X3[:, p_i, e]) for e in ends]
    phi = [ent.phi[p_i, e] for e in ends]
    dx = [_combine(C, ent.D3[:, p_i, e]) * (-np.sin(ph) / pairs.c_star[p_i])
          for e, ph in zip(ends, phi, strict=True)]  # fmt: skip
    # the extrema :func:`_tables` inserts: a maximum only if a distance of the pair lies
    # beyond both ends, a minimum only if one lies below both, none beyond every distance
    caustic = dx[0] * dx[1] < 0.0
    caustic &= np.where(dx[0] > 0.0, reach[1][p_i] > np.fmax(x[0], x[1]),
                        reach[0][p_i] < np.fmin(x[0], x[1]))  # fmt: skip
    caustic &= C[1] * ent.X3[1, p_i, j_i + 1] <= reach[1][p_i]
    pe, xe = np.full(q_i.size, np.nan), np.full(q_i.size, np.nan)
    if np.any(caustic):
        key = np.stack([p_i, f_i, j_i])[:, caustic]
        uniq, back = np.unique(key, axis=1, return_inverse=True)
        first = np.zeros(uniq.shape[1], dtype=np.intp)
        first[back.reshape(-1)] = np.flatnonzero(caustic)
        p_u, f_u = uniq[0], uniq[1]
        e_phi = _extrema(w, pairs, fams, p_u, f_u, phi[0][first], phi[1][first], dx[0][first],
                         dx[1][first])  # fmt: skip
        e_x, _, e_ok = _blocked_one(w, pairs, p_u, e_phi, fams, f_u)
        pe[caustic] = e_phi[back.reshape(-1)]
        xe[caustic] = np.where(e_ok, e_x, np.nan)[back.reshape(-1)]
    split = caustic & np.isfinite(xe)
    # the brackets: a whole monotone cell, or the two parts of a split one
    lo = np.concatenate([phi[0], np.where(split, pe, np.nan)])
    hi = np.concatenate([np.where(split, pe, phi[1]), phi[1]])
    f_lo = np.concatenate([x[0], np.where(split, xe, np.nan)])
    f_hi = np.concatenate([np.where(split, xe, x[1]), x[1]])
    k = np.r_[np.arange(q_i.size), np.arange(q_i.size)]
    f_lo, f_hi = f_lo - X[q_i[k]], f_hi - X[q_i[k]]
    b = np.flatnonzero(((f_lo < 0.0) != (f_hi < 0.0)) & np.isfinite(f_lo) & np.isfinite(f_hi))
    k = k[b]
    root = _refine(w, pairs, fams, (p_i[k], f_i[k], lo[b], hi[b], f_lo[b], f_hi[b]),
                   X[q_i[k]], tol[q_i[k]])  # fmt: skip
    return q_i[k], p_i[k], f_i[k], root


def _grid_tables(
    profile: SoundSpeedProfile,
    w: _Water,
    pairs: _Pairs,
    fams: tuple[_Family, ...],
    reach: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray, FloatArray]:
    """Each pair's table on the shared grid (:class:`_Grid`): phi (Mp, G), the families' x
    and dx/dphi (F, Mp, G) (NaN where invalid or beyond ``reach``, :func:`_grid_entries`),
    cut (Mp, G) and the direct part's x_Q."""
    Mp = pairs.z_lo.size
    ent = _grid_entries(profile, w, pairs, reach)
    phi, X3, D3, kinds, cut = ent.phi, ent.X3, ent.D3, ent.kinds, ent.cut
    G = phi.shape[1]
    flat = np.nan_to_num(phi.reshape(-1), nan=0.25 * np.pi)
    idx = np.repeat(np.arange(Mp), G)
    co, n_lower, n_upper = _family_table(fams)
    C = co[:, :, pairs.source_above[idx].astype(np.intp)]  # (F, 3, M)
    parts = X3.reshape(3, -1), D3.reshape(3, -1)
    x = _combine(C, parts[0])
    dx = _combine(C, parts[1]) * (-np.sin(flat) / pairs.c_star[idx])
    upper, lower = kinds[0].reshape(-1), kinds[1].reshape(-1)
    ok = ((n_lower[:, None] == 0) | (lower != _OPEN)[None, :]) & (
        (n_upper[:, None] == 0) | (upper != _OPEN)[None, :]
    )
    ok &= np.isfinite(x) & ~np.isnan(phi.reshape(-1))
    F = len(fams)
    x = np.where(ok, x, np.nan).reshape(F, Mp, G)
    dx = np.where(ok, dx, np.nan).reshape(F, Mp, G)
    return phi, x, dx, cut, X3[1, :, :]


def _tables(
    w: _Water,
    pairs: _Pairs,
    fams: tuple[_Family, ...],
    reach: tuple[FloatArray, FloatArray] | None,
    profile: SoundSpeedProfile,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Each family's table of x over phi for each pair, monotone between consecutive entries
    wherever a distance of the pair's queries can be (on ``profile``'s grids of rays).

    ``reach``: the smallest and largest query distance of each pair [m]. A maximum of x in a
    cell is located only if a query lies beyond both ends' x (else no root is near it), a
    minimum only if one lies below both (without ``reach``: every extremum).

    Returns phi and x, shape (F, Mp, G), sorted by phi (NaN padding last), and ``cut`` (F, Mp,
    G): True where the cell from this entry to the next is not continuous (a breakpoint).
    """
    Mp = pairs.z_lo.size
    F = len(fams)
    far = np.full(Mp, np.inf) if reach is None else reach[1]
    phi2, x, dx, cut2, x_q = _grid_tables(profile, w, pairs, fams, far)
    G = phi2.shape[1]
    phi = np.broadcast_to(phi2, (F, Mp, G))
    cut = np.broadcast_to(cut2, (F, Mp, G))
    # the extrema of x(phi) (caustics): a sign change of dx/dphi in a continuous cell
    ext = ~cut[..., :-1] & (dx[..., :-1] * dx[..., 1:] < 0.0)
    if reach is not None:
        x_lo, x_hi = np.fmin(x[..., :-1], x[..., 1:]), np.fmax(x[..., :-1], x[..., 1:])
        rising = dx[..., :-1] > 0.0  # a maximum inside the cell
        ext &= np.where(rising, reach[1][None, :, None] > x_hi,
                        reach[0][None, :, None] < x_lo)  # fmt: skip
        # every family crosses [z_lo, z_hi] beta >= 1 times, and x_Q decreases with phi: in a
        # cell x >= beta x_Q(right end), so a cell beyond every query has no root
        q_right = x_q.reshape(Mp, G)[:, 1:]
        beta = np.stack([f.coefficients(pairs.source_above)[1] for f in fams])  # (F, Mp)
        ext &= beta[:, :, None] * q_right[None] <= reach[1][None, :, None]
    f_i, p_i, j_i = np.nonzero(ext)
    if f_i.size:
        pe = _extrema(w, pairs, fams, p_i, f_i, phi[f_i, p_i, j_i], phi[f_i, p_i, j_i + 1],
                      dx[f_i, p_i, j_i], dx[f_i, p_i, j_i + 1])  # fmt: skip
        xe, _, oke = _blocked_one(w, pairs, p_i, pe, fams, f_i)
        # append the extrema to their family's table and sort again
        count = np.zeros((F, Mp), dtype=int)
        np.add.at(count, (f_i, p_i), 1)
        E = int(count.max())
        slot = np.zeros(f_i.size, dtype=int)
        key = f_i * Mp + p_i
        order_e = np.argsort(key, kind="stable")
        ks = key[order_e]
        first = np.searchsorted(ks, ks, side="left")
        slot[order_e] = np.arange(ks.size) - first
        ephi = np.full((F, Mp, E), np.nan)
        ex = np.full((F, Mp, E), np.nan)
        ephi[f_i, p_i, slot] = pe
        ex[f_i, p_i, slot] = np.where(oke, xe, np.nan)
        phi = np.concatenate([phi, ephi], axis=2)
        x = np.concatenate([x, ex], axis=2)
        cut = np.concatenate([cut, np.zeros(ephi.shape, bool)], axis=2)
        order = np.argsort(phi, axis=2)
        phi = np.take_along_axis(phi, order, axis=2)
        x = np.take_along_axis(x, order, axis=2)
        cut = np.take_along_axis(cut, order, axis=2)
    return np.asarray(phi), x, np.asarray(cut)


def _extrema(
    w: _Water,
    pairs: _Pairs,
    fams: tuple[_Family, ...],
    p_i: np.ndarray,
    f_i: np.ndarray,
    lo: FloatArray,
    hi: FloatArray,
    d_lo: FloatArray,
    d_hi: FloatArray,
    iterations: int = 24,
    rtol: float = 1e-7,
) -> FloatArray:
    """The zero of dx/dphi in each cell (an extremum of x: a caustic) by the Illinois variant
    of regula falsi, to ``rtol`` of the cell: it only splits the cell in two monotone parts
    (an error d in phi changes x at the extremum by x'' d²/2, ~1e-9 m here)."""
    lo, hi, d_lo, d_hi = lo.copy(), hi.copy(), d_lo.copy(), d_hi.copy()
    side = np.zeros(lo.shape, dtype=np.int8)
    active = np.arange(lo.size)
    width = hi - lo
    for _ in range(iterations):
        if active.size == 0:
            break
        a, b, fa, fb = lo[active], hi[active], d_lo[active], d_hi[active]
        m = b - fb * (b - a) / (fb - fa)
        m = np.where((m > a) & (m < b), m, 0.5 * (a + b))
        _, dm, _ = _blocked_one(w, pairs, p_i[active], m, fams, f_i[active])
        left = np.sign(dm) == np.sign(fa)  # the root is right of m
        sd = side[active]
        lo[active] = np.where(left, m, a)
        d_lo[active] = np.where(left, dm, np.where(sd == -1, 0.5 * fa, fa))
        hi[active] = np.where(left, b, m)
        d_hi[active] = np.where(left, np.where(sd == 1, 0.5 * fb, fb), dm)
        side[active] = np.where(left, 1, -1)
        done = (hi[active] - lo[active] <= rtol * width[active]) | (dm == 0.0)
        active = active[~done]
    return 0.5 * (lo + hi)


def _blocked_one(
    w: _Water,
    pairs: _Pairs,
    idx: np.ndarray,
    phi: FloatArray,
    fams: tuple[_Family, ...],
    fam_idx: np.ndarray,
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """x, dx/dphi and validity of family ``fams[fam_idx[m]]`` at ray m (one family per ray)."""
    x, dx, ok = _blocked(w, pairs, idx, phi, fams)
    m = np.arange(idx.size)
    return x[fam_idx, m], dx[fam_idx, m], ok[fam_idx, m]


def _refine(
    w: _Water,
    pairs: _Pairs,
    fams: tuple[_Family, ...],
    cells: tuple[np.ndarray, np.ndarray, FloatArray, FloatArray, FloatArray, FloatArray],
    X: FloatArray,
    tol: FloatArray,
    max_iter: int = 100,
) -> FloatArray:
    """The root phi of x_f(phi) = X in each bracket (pair, family, lo, hi, f(lo), f(hi)) by
    Newton's method safeguarded by bisection (a Newton step must stay in the bracket and at
    most halve it, else the bracket is halved)."""
    p_i, f_i, lo, hi, f_lo, f_hi = cells
    lo, hi = lo.copy(), hi.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(f_hi != f_lo, lo - f_lo * (hi - lo) / (f_hi - f_lo), 0.5 * (lo + hi))
    phi = np.where((phi > lo) & (phi < hi), phi, 0.5 * (lo + hi))
    active = np.arange(phi.size)
    for _ in range(max_iter):
        if active.size == 0:
            break
        x, dx, _ = _blocked_one(w, pairs, p_i[active], phi[active], fams, f_i[active])
        r = x - X[active]
        a_lo, a_hi = lo[active], hi[active]
        done = (np.abs(r) <= tol[active]) | (a_hi - a_lo <= 4e-16 * a_hi)
        same = np.sign(r) == np.sign(f_lo[active])
        a_lo = np.where(same, phi[active], a_lo)
        a_hi = np.where(same, a_hi, phi[active])
        lo[active], hi[active] = a_lo, a_hi
        with np.errstate(divide="ignore", invalid="ignore"):
            step = r / dx
        newton = phi[active] - step
        good = np.isfinite(newton) & (newton > a_lo) & (newton < a_hi)
        good &= np.abs(step) <= 0.5 * (a_hi - a_lo)
        new = np.where(good, newton, 0.5 * (a_lo + a_hi))
        # a converged ray takes its last Newton step too (inside the bracket): the residual
        # falls from the tolerance to rounding, so the root does not depend on the path taken
        phi[active] = np.where(done, np.where(good, newton, phi[active]), new)
        active = active[~done]
    return phi


@dataclass(frozen=True)
class Eigenrays:
    """Every eigenray between two depths at a horizontal distance (:func:`eigenrays`).

    Arrays have the inputs' broadcast shape (...) and, for the rays, a last axis of length
    n = the largest count, sorted by travel time (padding: NaN, and -1 for the counts).

    Attributes
    ----------
    source_depth, receiver_depth, horizontal_distance : ndarray, shape (...)
        The inputs [m].
    count : ndarray of int, shape (...)
        Number of eigenrays found.
    travel_time : ndarray, shape (..., n)
        One-way travel time [s].
    launch_angle, arrival_angle : ndarray, shape (..., n)
        Grazing angles at the source and at the receiver [rad], positive downward.
    ray_parameter : ndarray, shape (..., n)
        Snell's invariant xi = cos(theta)/c [s/m].
    turning_points : ndarray of int, shape (..., n)
        Number of turning points (upper and lower) on the path.
    surface_reflections, bottom_reflections : ndarray of int, shape (..., n)
        Number of reflections at the surface and at the bottom.
    upper_turning_depth, lower_turning_depth : ndarray, shape (..., n)
        Depth of the ray's upper (lower) turning points [m]; NaN if it has none.
    direct : ndarray of bool, shape (..., n)
        True for the direct ray (:func:`eigenray`).
    """

    source_depth: FloatArray
    receiver_depth: FloatArray
    horizontal_distance: FloatArray
    count: np.ndarray
    travel_time: FloatArray
    launch_angle: FloatArray
    arrival_angle: FloatArray
    ray_parameter: FloatArray
    turning_points: np.ndarray
    surface_reflections: np.ndarray
    bottom_reflections: np.ndarray
    upper_turning_depth: FloatArray
    lower_turning_depth: FloatArray
    direct: np.ndarray
    #: for :meth:`arrival`: dx/dxi, c_*, sin(phi), dx/dc0 and dt/dc0 at fixed xi, offset
    distance_slope: FloatArray
    reference_speed: FloatArray
    reference_sine: FloatArray
    distance_offset_slope: FloatArray
    time_offset_slope: FloatArray
    speed_offset: FloatArray

    def arrival(self, i: int = 0) -> Eigenray:
        """The ``i``-th arrival (0: the first) as an :class:`Eigenray`, SHADOW where absent.

        It carries the launch and arrival directions and the offset sensitivities, so that
        :func:`eigenray_derivatives` differentiates it as it does a direct ray.
        """
        shape = self.count.shape
        n = self.travel_time.shape[-1]
        if i >= n:
            pick = np.full(shape, np.nan)

            def col(a: np.ndarray, fill: float = np.nan) -> np.ndarray:
                return np.full(shape, fill)

        else:

            def col(a: np.ndarray, fill: float = np.nan) -> np.ndarray:
                return a[..., i].copy()

            pick = col(self.travel_time)
        found = np.isfinite(pick)
        la, ar = col(self.launch_angle), col(self.arrival_angle)
        common: dict[str, Any] = {
            "source_depth": self.source_depth,
            "receiver_depth": self.receiver_depth,
            "horizontal_distance": self.horizontal_distance,
            "ray_parameter": col(self.ray_parameter),
            "travel_time": pick,
            "launch_angle": la,
            "arrival_angle": ar,
            "distance_slope": col(self.distance_slope),
            "reference_speed": col(self.reference_speed),
            "reference_sine": col(self.reference_sine),
            "speed_offset": self.speed_offset,
            "status": np.where(found, RayStatus.OK, RayStatus.SHADOW).astype(np.int8),
        }
        if i < n and np.all(self.direct[..., i] | ~found):  # direct rays: eigenray's record
            return Eigenray(**common)
        return Eigenray(
            **common,
            launch_sign=np.where(la < 0.0, -1.0, 1.0),
            arrival_sign=np.where(ar < 0.0, -1.0, 1.0),
            distance_offset_slope=col(self.distance_offset_slope),
            time_offset_slope=col(self.time_offset_slope),
            turning_points=np.where(found, col(self.turning_points, -1), -1).astype(int),
            reflections=np.where(
                found, col(self.surface_reflections, -1) + col(self.bottom_reflections, -1), -1
            ).astype(int),
        )


def eigenrays(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    receiver_depth: ArrayLike,
    horizontal_distance: ArrayLike,
    speed_offset: ArrayLike = 0.0,
    max_events: int = 4,
    rtol: float = 1e-12,
) -> Eigenrays:
    """Every eigenray from ``source_depth`` to ``receiver_depth`` at ``horizontal_distance``.

    The direct ray (:func:`eigenray`) and every ray with up to ``max_events`` turning points
    and reflections: turned at c(z) = 1/xi below or above the source, reflected at the
    surface (when the table starts at 0 m) and at the bottom (when
    ``profile.bottom_depth`` is given; else a ray that reaches the end of the table is lost).
    Each family's distance x = alpha P + beta Q + gamma R of the path sums (module comment
    above :class:`_Water`) is tabulated over the rays' grazing angle at the path's fastest
    point, with the breakpoints (shadow edges) and the extrema (caustics) of x inserted, and
    each monotone cell that brackets X is solved by safeguarded Newton, vectorized over every
    cell of every input. A ray is not a reflection loss model: amplitudes are not computed.

    Parameters
    ----------
    profile : SoundSpeedProfile
    source_depth, receiver_depth : array_like
        [m], inside the table (above the bottom), different from each other; broadcast with
        the distance.
    horizontal_distance : array_like
        X [m], >= 0.
    speed_offset : array_like
        Added to the profile's speeds [m/s] (one per ray or one for all).
    max_events : int
        Turning points plus reflections per ray at most, in [0, 20].
    rtol : float
        Stop when abs(x - X) <= rtol max(X, abs(dz)).

    Returns
    -------
    Eigenrays
        Sorted by travel time; ``eigenrays(...).arrival(0)`` is :func:`first_arrival`.
    """
    rays = _search(profile, (source_depth, receiver_depth, horizontal_distance, speed_offset),
                   max_events, rtol, first_only=False)  # fmt: skip
    assert isinstance(rays, Eigenrays)
    return rays


#: :func:`eigenrays`' default stopping rule (what :func:`first_arrival`'s search uses)
_SEARCH_RTOL: float = (eigenrays.__kwdefaults__ or {})["rtol"]


def _search(
    profile: SoundSpeedProfile,
    inputs: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike],
    max_events: int,
    rtol: float,
    *,
    first_only: bool,
) -> Eigenrays | Eigenray:
    """:func:`eigenrays` of (source depth, receiver depth, distance, offset); with
    ``first_only`` the turned and reflected families are searched only where they might
    arrive first (:func:`_direct_window`): the earliest ray is the same, the others may be
    missing, and where the direct ray is first everywhere it is returned as it is (what
    ``.arrival(0)`` of the search gives then)."""
    source_depth, receiver_depth, horizontal_distance, speed_offset = inputs
    zs = profile.check_depth("source_depth", source_depth)
    zr = profile.check_depth("receiver_depth", receiver_depth)
    X = check_nonnegative("horizontal_distance", horizontal_distance, unit="m")
    off = _check_offset(profile, speed_offset)
    n_ev = int(check_range("max_events", max_events, lo=0, hi=20))
    if profile.bottom_depth is not None:
        for name, v in (("source_depth", zs), ("receiver_depth", zr)):
            check_range(name, v, lo=float(profile.depth[0]), hi=profile.bottom_depth, unit="m")
    direct = _direct_ray(profile, (zs, zr, X, off), _RTOL, _MAX_ITER)
    shape = direct.travel_time.shape
    zs_f = np.broadcast_to(zs, shape).reshape(-1)
    zr_f = np.broadcast_to(zr, shape).reshape(-1)
    X_f = np.broadcast_to(X, shape).reshape(-1)
    off_f = np.broadcast_to(np.asarray(off, dtype=float), shape).reshape(-1)
    Q = X_f.size
    w = _water(profile)
    z_lo, z_hi = np.minimum(zs_f, zr_f), np.maximum(zs_f, zr_f)
    fams = _families(n_ev)
    search = np.arange(Q)
    first_rows: list[dict[str, FloatArray]] = []
    if first_only and fams and Q:
        settled, xi_lo, xi_hi = _direct_window(w, direct, z_lo, z_hi, X_f)
        search = search[~settled]
        if search.size:
            first_rows, search = _first_others(profile, w, fams, direct, search,
                                               (zs_f, zr_f, X_f, off_f), rtol,
                                               (xi_lo[search], xi_hi[search]))  # fmt: skip
        if search.size == 0 and not first_rows:
            return direct

    # the direct ray and its offset sensitivities
    ok_d = direct.status.reshape(-1) == RayStatus.OK
    d_ref = direct.reference_speed.reshape(-1)
    d_sin = direct.reference_sine.reshape(-1)
    d_par = _Param(d_ref, np.nan_to_num(direct.ray_parameter.reshape(-1)) * d_ref, d_sin)
    with np.errstate(divide="ignore", invalid="ignore"):
        d_dxc, d_dtc = _offset_sensitivity(profile, d_par, z_lo, z_hi, off_f)
    rows: list[dict[str, FloatArray]] = [
        {
            "q": np.arange(Q)[ok_d],
            "t": direct.travel_time.reshape(-1)[ok_d],
            "launch": direct.launch_angle.reshape(-1)[ok_d],
            "arrive": direct.arrival_angle.reshape(-1)[ok_d],
            "xi": direct.ray_parameter.reshape(-1)[ok_d],
            "turns": np.zeros(int(ok_d.sum())),
            "surface": np.zeros(int(ok_d.sum())),
            "bottom": np.zeros(int(ok_d.sum())),
            "z_up": np.full(int(ok_d.sum()), np.nan),
            "z_dn": np.full(int(ok_d.sum()), np.nan),
            "direct": np.ones(int(ok_d.sum())),
            "dxdxi": direct.distance_slope.reshape(-1)[ok_d],
            "c_ref": d_ref[ok_d],
            "sin_ref": d_sin[ok_d],
            "dxc": d_dxc[ok_d],
            "dtc": d_dtc[ok_d],
        }
    ]
    rows.extend(first_rows)
    if fams and search.size:
        found = _other_families(w, profile, fams, zs_f[search], zr_f[search], X_f[search],
                                off_f[search], rtol)  # fmt: skip
        rows.extend({**r, "q": search[r["q"].astype(np.intp)].astype(float)} for r in found)
    return _collect(rows, shape, zs_f, zr_f, X_f, off_f)


def _first_others(
    profile: SoundSpeedProfile,
    w: _Water,
    fams: tuple[_Family, ...],
    direct: Eigenray,
    search: np.ndarray,
    flat: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    rtol: float,
    window: tuple[FloatArray, FloatArray],
) -> tuple[list[dict[str, FloatArray]], np.ndarray]:
    """The turned and reflected rays that may come first of the queries ``search`` (indices
    into the flat inputs, the direct ray not certified first; ``window``: theirs of
    :func:`_direct_window`), as rows for :func:`_collect`: the roots of the table cells
    :func:`_may_lead` keeps (:func:`_cell_rays`); and the queries its bounds could not look
    at (the whole search, :func:`_other_families`)."""
    zs, zr, X, off = (a[search] for a in flat)
    pairs, inverse = _pairs_of(profile, zs, zr, off)
    t_d = direct.travel_time.reshape(-1)[search]
    t_first = np.where(np.isnan(t_d), np.inf, t_d)
    keep, whole, cells, ent = _may_lead(profile, w, fams, pairs, (inverse, X, t_first, *window))
    rows = []
    if cells.shape[1]:
        tol = rtol * np.maximum(X, np.abs(zr - zs))
        q, p, f, phi = _cell_rays(w, fams, pairs, ent, (cells[0], inverse[cells[0]], cells[1],
                                                        cells[2]), X, tol,
                                  _batch_reach(flat, search, inverse))  # fmt: skip
        if q.size:
            r = _describe(w, pairs, fams, p, f, phi, q, zs[q], zr[q])
            rows.append({**r, "q": search[q].astype(float)})
    return rows, search[keep & whole]


def _direct_window(
    w: _Water, direct: Eigenray, z_lo: FloatArray, z_hi: FloatArray, X: FloatArray
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """True where no turned or reflected ray can arrive before the direct ray (flat inputs):
    :func:`_bound_window`'s lower bound above the direct ray's time, with a margin far above
    the solvers' tolerances; and elsewhere the ray parameters xi_lo, xi_hi [s/m] outside which
    no root can (-inf, +inf where the bounds do not say)."""
    T_d = direct.travel_time.reshape(-1)
    lb, xi_lo, xi_hi = _bound_window(w, direct, z_lo, z_hi, X)
    with np.errstate(invalid="ignore"):
        return lb > T_d * (1.0 + 1e-9) + 1e-12, xi_lo, xi_hi


def _bound_window(
    w: _Water, direct: Eigenray, z_lo: FloatArray, z_hi: FloatArray, X: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A lower bound [s] on the travel time of every turned or reflected eigenray of flat
    queries that have a direct ray (NaN elsewhere), and the ray parameters xi_lo, xi_hi
    [s/m] outside which every such root is later than the direct ray by the margin of
    :func:`_direct_window` (-inf, +inf where the bounds do not narrow it).

    With tau = t - xi x the vertical delay of a path part (the integral of
    sqrt(1/c² - xi²) dz, >= 0, non-increasing in xi: d tau/d xi = -x) and P, Q, R the parts
    above, between and below the two depths (module comment above :class:`_Water`): a
    family's x_f = alpha x_P + beta x_Q + gamma x_R with beta >= 1, so its root xi_f has
    x_Q(xi_f) <= X = x_Q(xi_d) and xi_f <= xi_d (x_Q increases with xi); every family has
    alpha >= 2 or gamma >= 2 on a side that is not open, so tau_f >= tau_Q + 2 m with
    m = min(tau_P, tau_R) (an open side: +inf). A root's time is F_f(xi_f), with
    F_f(xi) = xi X + tau_f(xi) and F_f' = X - x_f, F_f'' = -dx_f/dxi.

    Rays with 1/xi above c_t, the fastest speed above z_lo and below z_hi, turn nowhere: on
    [0, 1/c_t) every part is over a fixed interval, x_f increases with xi, F_f is concave and a
    root is its maximum there. Where xi_d < 1/c_t (no ray of the search can turn) that gives
    T_f >= F_f(xi_d) >= T_d + 2 m(xi_d). Elsewhere, with s = 1/(c_t (1 + 1e-9)): a root in
    [0, s] has T_f >= F_f(s) >= F_Q(s) + 2 m(s), and on [s, xi_d] F_f >= F_Q(s) + 2 m(xi_d)
    (F_Q = xi X + tau_Q increases up to xi_d, m falls), so T_f >= F_Q(s) + 2 m(xi_d): one
    evaluation of the delays at the direct ray (:func:`usblkit._kernels.ray_delays`: summed
    outward from the depths only until they settle the query, a lower bound) and, where a
    part can turn, one path sum of Q at s. Where that does not settle the query, [s, xi_d]
    is cut at s = p_0 < p_1 < ... < p_K = xi_d and on each part F_f >= F_Q(p_k) + 2 m(p_{k+1})
    (K - 1 more evaluations of each). A root in [0, s] has T_f >= F_f(s) >= F_Q(s) + 2 m(p_1),
    the first part's bound; so a root earlier than the margin lies in a part whose bound is
    not above it: [xi_lo, xi_hi] spans those parts (from 0 where the first is one), widened
    by 1e-9 relative.
    """
    ok = direct.status.reshape(-1) == RayStatus.OK
    out = np.full(ok.shape, np.nan)
    xi_lo, xi_hi = np.full(ok.shape, -np.inf), np.full(ok.shape, np.inf)
    if not np.any(ok):
        return out, xi_lo, xi_hi
    xi = direct.ray_parameter.reshape(-1)[ok]
    c_ref = direct.reference_speed.reshape(-1)[ok]
    off = direct.speed_offset.reshape(-1)[ok]
    lo, hi, Xo = z_lo[ok], z_hi[ok], X[ok]
    T_d = direct.travel_time.reshape(-1)[ok]
    limit = T_d * (1.0 + 1e-9) + 1e-12  # what settles the direct ray (_direct_window)
    # c_t: the nodes' running maxima from the top down to z_lo and from the bottom up to z_hi
    above = np.maximum.accumulate(w.c)[np.searchsorted(w.z, lo, side="right") - 1]
    below = np.maximum.accumulate(w.c[::-1])[::-1][np.searchsorted(w.z, hi, side="left")]
    c_t = np.maximum(np.maximum(above, np.interp(lo, w.z, w.c)),
                     np.maximum(below, np.interp(hi, w.z, w.c))) + off  # fmt: skip
    base = T_d.copy()
    turn = np.flatnonzero(xi * c_t >= 1.0)
    if turn.size:
        cv = c_t[turn] * (1.0 + 1e-9)
        one = np.ones(turn.size)
        q = _Rays(w, cv, one, np.zeros(turn.size), off[turn]).segment(lo[turn], hi[turn])
        s = 1.0 / cv
        base[turn] = s * Xo[turn] + (q[1] - s * q[0])
    # m at xi_d, each delay summed only as far as settling the query needs (a lower bound)
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    rays = (c_ref, xi * c_ref, direct.reference_sine.reshape(-1)[ok], off)
    m = np.min(_kernels.ray_delays(water, rays, lo, hi, 0.5 * (limit - base) + 1e-12), axis=0)
    lb = base + 2.0 * m
    # where that does not settle the query: [s, xi_d] in _SPLITS parts
    again = turn[~(lb[turn] > limit[turn])]
    if again.size:
        s_a = 1.0 / (c_t[again] * (1.0 + 1e-9))
        u = 1.0 - (1.0 - np.arange(1, _SPLITS) / _SPLITS) ** 2  # denser toward xi_d
        p = (s_a[None, :] + (xi[again] - s_a)[None, :] * u[:, None]).reshape(-1)
        k = np.tile(again, u.size)
        ones = np.ones(p.size)
        qk = _Rays(w, 1.0 / p, ones, np.zeros(p.size), off[k]).segment(lo[k], hi[k])
        # F_Q at p_0 = s, ..., p_{K-1}; m at p_1, ..., p_K = xi_d
        FQk = (p * Xo[k] + (qk[1] - p * qk[0])).reshape(u.size, again.size)
        FQ = np.concatenate([base[again][None, :], FQk])
        need = 0.5 * (limit[again][None, :] - FQ[:-1]) + 1e-12
        dk = _kernels.ray_delays(water, (1.0 / p, ones, np.zeros(p.size), off[k]), lo[k], hi[k],
                                 need.reshape(-1))  # fmt: skip
        M = np.concatenate([np.min(dk, axis=0).reshape(u.size, again.size), m[again][None, :]])
        B = FQ + 2.0 * M  # (K, n): each part's bound
        lb[again] = np.min(B, axis=0)
        # the parts whose bound does not settle the query, p_k to p_{k+1} (p_0 from 0)
        ends = np.concatenate([np.full((1, again.size), -np.inf),
                               p.reshape(u.size, again.size), xi[again][None, :]])  # fmt: skip
        low = ~(B > limit[again][None, :])
        k_a = np.argmax(low, axis=0)
        k_b = B.shape[0] - 1 - np.argmax(low[::-1], axis=0)
        cols = np.arange(again.size)
        lo_a, hi_a = np.full(lb.size, -np.inf), np.full(lb.size, np.inf)
        lo_a[again] = ends[k_a, cols] * (1.0 - 1e-9)
        hi_a[again] = ends[k_b + 1, cols] * (1.0 + 1e-9)
        xi_lo[np.flatnonzero(ok)] = lo_a
        xi_hi[np.flatnonzero(ok)] = hi_a
    out[ok] = lb
    return out, xi_lo, xi_hi


#: parts of [s, xi_d] in :func:`_bound_window` where one does not settle the direct ray
_SPLITS = 4


def _pair_groups(zs: FloatArray, zr: FloatArray, off: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """The distinct (z_lo, z_hi, offset, source above) of flat inputs (rows) and each input's
    row."""
    key = np.stack([np.minimum(zs, zr), np.maximum(zs, zr), off, (zs <= zr).astype(float)], 1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    return uniq, inverse.reshape(-1)


def _pairs_of(
    profile: SoundSpeedProfile, zs: FloatArray, zr: FloatArray, off: FloatArray
) -> tuple[_Pairs, np.ndarray]:
    """The distinct depth pairs (with offset and side) of flat inputs, and each input's."""
    uniq, inverse = _pair_groups(zs, zr, off)
    c_star = _max_speed(profile, uniq[:, 0], uniq[:, 1], uniq[:, 2])
    pairs = _Pairs(uniq[:, 0], uniq[:, 1], uniq[:, 2], np.asarray(c_star), uniq[:, 3] > 0.5)
    return pairs, inverse


def _other_families(
    w: _Water,
    profile: SoundSpeedProfile,
    fams: tuple[_Family, ...],
    zs: FloatArray,
    zr: FloatArray,
    X: FloatArray,
    off: FloatArray,
    rtol: float,
) -> list[dict[str, FloatArray]]:
    """The turned and reflected eigenrays of flat inputs, as rows for :func:`_collect`."""
    z_lo, z_hi = np.minimum(zs, zr), np.maximum(zs, zr)
    pairs, inverse = _pairs_of(profile, zs, zr, off)
    reach = (np.full(pairs.z_lo.size, np.inf), np.full(pairs.z_lo.size, -np.inf))
    np.minimum.at(reach[0], inverse, X)
    np.maximum.at(reach[1], inverse, X)
    phi_t, x_t, cut_t = _tables(w, pairs, fams, reach, profile)
    tol = rtol * np.maximum(X, z_hi - z_lo)
    out: list[dict[str, FloatArray]] = []
    G = phi_t.shape[2]
    step = max(1, (1 << 22) // max(len(fams) * G, 1))
    for a in range(0, X.size, step):
        q = np.arange(a, min(a + step, X.size))
        p = inverse[q]
        f = x_t[:, p, :] - X[None, q, None]  # (F, q, G)
        lo_neg = f[..., :-1] < 0.0
        hi_neg = f[..., 1:] < 0.0
        bracket = (lo_neg != hi_neg) & np.isfinite(f[..., :-1]) & np.isfinite(f[..., 1:])
        bracket &= ~cut_t[:, p, :-1]
        f_i, q_i, j_i = np.nonzero(bracket)
        if f_i.size == 0:
            continue
        p_i = p[q_i]
        cells = (
            p_i,
            f_i,
            phi_t[f_i, p_i, j_i],
            phi_t[f_i, p_i, j_i + 1],
            f[f_i, q_i, j_i],
            f[f_i, q_i, j_i + 1],
        )
        qq = q[q_i]
        phi = _refine(w, pairs, fams, cells, X[qq], tol[qq])
        out.append(_describe(w, pairs, fams, p_i, f_i, phi, qq, zs[qq], zr[qq]))
    return out


def _batch_reach(
    flat: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    search: np.ndarray,
    inverse: np.ndarray,
) -> tuple[FloatArray, FloatArray]:
    """The smallest and largest distance [m] of each depth pair of the queries ``search``
    (their pair ``inverse``) over the whole batch of flat inputs (zs, zr, X, offset): what
    :func:`_other_families` takes for the batch."""
    zs, zr, X, off = flat
    _, group = _pair_groups(zs, zr, off)
    lo, hi = np.full(X.size, np.inf), np.full(X.size, -np.inf)
    np.minimum.at(lo, group, X)
    np.maximum.at(hi, group, X)
    rep = np.empty(int(inverse.max()) + 1, dtype=np.intp)
    rep[inverse] = group[search]
    return lo[rep], hi[rep]


def _describe(
    w: _Water,
    pairs: _Pairs,
    fams: tuple[_Family, ...],
    p_i: np.ndarray,
    f_i: np.ndarray,
    phi: FloatArray,
    q: np.ndarray,
    zs: FloatArray,
    zr: FloatArray,
) -> dict[str, FloatArray]:
    """Travel time, angles, events and sensitivities of solved rays (family f_i at phi)."""
    rays = _rays_at(w, pairs, p_i, phi)
    b = rays.bounds(pairs.z_lo[p_i], pairs.z_hi[p_i])
    terms = np.stack([b.P, b.Q, b.R])
    n = p_i.size
    co = np.empty((3, n))
    ls, rs = np.empty(n), np.empty(n)
    nl, nu = np.empty(n), np.empty(n)
    for f, fam in enumerate(fams):
        m = f_i == f
        co[:, m] = fam.coefficients(pairs.source_above[p_i[m]])
        ls[m], rs[m], nl[m], nu[m] = fam.launch_sign, fam.arrival_sign, fam.n_lower, fam.n_upper
    tot = np.stack([_combine(co, terms[:, i]) for i in range(terms.shape[1])])
    cs, cr = rays.speed(zs), rays.speed(zr)
    xi = rays.xi
    lturn, uturn = b.lower == _TURN, b.upper == _TURN
    return {
        "q": q,
        "t": tot[1],
        "launch": ls * np.arctan2(rays.s(cs), xi * cs),
        "arrive": rs * np.arctan2(rays.s(cr), xi * cr),
        "xi": xi,
        "turns": np.where(lturn, nl, 0) + np.where(uturn, nu, 0),
        "surface": np.where(b.upper == _REFLECT, nu, 0),
        "bottom": np.where(b.lower == _REFLECT, nl, 0),
        "z_up": np.where(uturn & (nu > 0), b.upper_depth, np.nan),
        "z_dn": np.where(lturn & (nl > 0), b.lower_depth, np.nan),
        "direct": np.zeros(n),
        "dxdxi": tot[2],
        "c_ref": pairs.c_star[p_i],
        "sin_ref": np.sin(phi),
        "dxc": tot[3],
        "dtc": tot[4],
    }


def _collect(
    rows: list[dict[str, FloatArray]],
    shape: tuple[int, ...],
    zs: FloatArray,
    zr: FloatArray,
    X: FloatArray,
    off: FloatArray,
) -> Eigenrays:
    """Rows of solved rays (query index "q") into padded arrays sorted by travel time."""
    cat = {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
    q = cat["q"].astype(np.intp)
    Q = X.size
    # sort by query, then time; drop duplicates (one ray found in two degenerate families)
    order = np.lexsort((cat["t"], q))
    cat = {k: v[order] for k, v in cat.items()}
    q = q[order]
    same_q = np.r_[False, q[1:] == q[:-1]]
    t, xi = cat["t"], cat["xi"]
    dup = same_q & (np.abs(np.diff(t, prepend=np.nan)) <= 1e-12 * t)
    dup &= np.abs(np.diff(xi, prepend=np.nan)) <= 1e-10 * np.abs(xi)
    keep = ~dup & np.isfinite(t)
    cat = {k: v[keep] for k, v in cat.items()}
    q = q[keep]
    count = np.bincount(q, minlength=Q)
    n = max(int(count.max(initial=0)), 1)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    slot = np.arange(q.size) - start[q]

    def grid(k: str, fill: float = np.nan) -> np.ndarray:
        a = np.full((Q, n), fill)
        a[q, slot] = cat[k]
        return a.reshape(*shape, n)

    ints = {k: grid(k, -1).astype(int) for k in ("turns", "surface", "bottom")}
    return Eigenrays(
        source_depth=zs.reshape(shape),
        receiver_depth=zr.reshape(shape),
        horizontal_distance=X.reshape(shape),
        count=count.reshape(shape),
        travel_time=grid("t"),
        launch_angle=grid("launch"),
        arrival_angle=grid("arrive"),
        ray_parameter=grid("xi"),
        turning_points=ints["turns"],
        surface_reflections=ints["surface"],
        bottom_reflections=ints["bottom"],
        upper_turning_depth=grid("z_up"),
        lower_turning_depth=grid("z_dn"),
        direct=grid("direct", 0.0).astype(bool),
        distance_slope=grid("dxdxi"),
        reference_speed=grid("c_ref"),
        reference_sine=grid("sin_ref"),
        distance_offset_slope=grid("dxc"),
        time_offset_slope=grid("dtc"),
        speed_offset=off.reshape(shape),
    )


def first_arrival(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    receiver_depth: ArrayLike,
    horizontal_distance: ArrayLike,
    speed_offset: ArrayLike = 0.0,
    max_events: int = 4,
) -> Eigenray:
    """The earliest of :func:`eigenrays` (the arrival a USBL detector locks onto).

    Where the direct ray is the first arrival the result is :func:`eigenray`'s, bit for bit;
    in water of one sound speed it always is (a straight line is the fastest path), and
    :func:`eigenray` is returned as it is. SHADOW where no ray reaches the receiver.
    """
    if np.all(profile.speed == profile.speed[0]):
        return eigenray(
            profile,
            source_depth=source_depth,
            receiver_depth=receiver_depth,
            horizontal_distance=horizontal_distance,
            speed_offset=speed_offset,
        )
    inputs = (source_depth, receiver_depth, horizontal_distance, speed_offset)
    rays = _search(profile, inputs, max_events, _SEARCH_RTOL, first_only=True)
    return rays if isinstance(rays, Eigenray) else rays.arrival(0)


def arrival(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    receiver_depth: ArrayLike,
    horizontal_distance: ArrayLike,
    speed_offset: ArrayLike = 0.0,
) -> Eigenray:
    """The ray ``profile.arrival`` names (:data:`usblkit.vocab.ARRIVALS`): what the USBL
    models measure. ``"first"``: :func:`first_arrival`; ``"direct"``: :func:`eigenray`.

    A batch that repeats its geometry (a Monte Carlo whose draws leave the ray unchanged: phase
    or timing noise, a misalignment) is solved once per distinct (source depth, receiver
    depth, horizontal distance, speed offset) and spread back: a ray is a function of its own
    four inputs (to the solvers' tolerance; a batch equals single calls to 1e-12).
    """
    fn = load(ARRIVALS.get(profile.arrival).ray)
    inputs = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (source_depth, receiver_depth,
                                               horizontal_distance, speed_offset))
    )  # fmt: skip
    rows = np.stack([a.ravel() for a in inputs], axis=-1)
    if rows.shape[0] >= _DEDUPE_MIN:
        distinct, where = np.unique(rows, axis=0, return_inverse=True)
        if 2 * distinct.shape[0] <= rows.shape[0]:
            once: Eigenray = fn(
                profile, source_depth=distinct[:, 0], receiver_depth=distinct[:, 1],
                horizontal_distance=distinct[:, 2], speed_offset=distinct[:, 3],
            )  # fmt: skip
            return _spread(once, where.reshape(inputs[0].shape))
    ray: Eigenray = fn(
        profile,
        source_depth=source_depth,
        receiver_depth=receiver_depth,
        horizontal_distance=horizontal_distance,
        speed_offset=speed_offset,
    )
    return ray


#: Batches at least this long are searched for repeated geometry by :func:`arrival`.
_DEDUPE_MIN = 64


def _spread(ray: Eigenray, where: np.ndarray) -> Eigenray:
    """``ray`` (one entry per distinct geometry) taken at the indices ``where``."""
    taken: dict[str, Any] = {
        f.name: (None if (v := getattr(ray, f.name)) is None else np.asarray(v)[where])
        for f in fields(ray)
    }
    return Eigenray(**taken)
