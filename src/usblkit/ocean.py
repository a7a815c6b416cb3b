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

from collections.abc import Iterator
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_nonnegative, check_range

__all__ = [
    "Eigenray",
    "EigenrayDerivatives",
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

    Raises
    ------
    ValueError
        If the table is not as above.
    """

    depth: FloatArray
    speed: FloatArray
    name: str = ""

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
        return SoundSpeedProfile(self.depth, self.speed + float(offset), name=self.name)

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


def _layers(
    profile: SoundSpeedProfile, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> Iterator[tuple[Any, Any, Any]]:
    """Yield (dz, c_a, c_b) of every layer's overlap with [z_lo, z_hi] that is non-empty."""
    z, c, g = profile.depth, profile.speed, profile.gradient
    # only the layers that overlap [min z_lo, max z_hi] can contribute
    first = max(int(np.searchsorted(z, np.min(z_lo), side="right")) - 1, 0)
    last = min(int(np.searchsorted(z, np.max(z_hi), side="left")), profile.n_layers)
    scalar = np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0
    for i in range(first, last):
        if scalar:
            a, b = max(float(z_lo), z[i]), min(float(z_hi), z[i + 1])
            if b <= a:
                continue
            dz = b - a
        else:
            a = np.clip(z_lo, z[i], z[i + 1])
            b = np.clip(z_hi, z[i], z[i + 1])
            dz = b - a
            if not np.any(dz > 0.0):
                continue
        yield dz, c[i] + offset + g[i] * (a - z[i]), c[i] + offset + g[i] * (b - z[i])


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


def _distance_and_slope(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Horizontal distance x(xi) [m] of the direct ray over [z_lo, z_hi] and dx/dxi [m²/s].

    ``offset`` [m/s] is added to the profile's speeds (a scalar, or one per ray).
    """
    if np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0 and np.ndim(offset) == 0:
        return _distance_and_slope_fixed_depths(profile, ray, float(z_lo), float(z_hi), offset)
    xi = ray.xi
    x = np.zeros(np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi)))
    dx = np.zeros_like(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in _layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            x += np.where(dz > 0.0, xi * (ca + cb) * dz / (sa + sb), 0.0)
            dx += np.where(dz > 0.0, (ca + cb) * dz / ((sa + sb) * sa * sb), 0.0)
    return x, dx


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
    if np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0 and np.ndim(offset) == 0:
        return _travel_time_fixed_depths(profile, ray, float(z_lo), float(z_hi), offset)
    xi = ray.xi
    t = np.zeros(np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi)))
    xi2 = xi * xi
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in _layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            g = (cb - ca) / np.where(dz > 0.0, dz, 1.0)
            k = xi2 * (ca + cb) * dz / ((sa + sb) * (1.0 + sb))
            tl = dz / ca * _log1p_ratio(g * dz / ca) + k * _log1p_ratio(k * g)
            t += np.where(dz > 0.0, tl, 0.0)
    return t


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
    xi = ray.xi
    shape = np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi))
    dxc, dtc = np.zeros(shape), np.zeros(shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in _layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            w = (ca + cb) * dz
            dxc += np.where(dz > 0.0, xi * w / (sa * sb * (cb * sa + ca * sb)), 0.0)
            num = -w * (1.0 - xi * xi * (ca * ca + cb * cb))
            dtc += np.where(dz > 0.0, num / ((ca * sa + cb * sb) * ca * sa * cb * sb), 0.0)
    return dxc, dtc


def _max_speed(
    profile: SoundSpeedProfile, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> FloatArray:
    """max c(z) over [z_lo, z_hi] [m/s] (at an end or at an interior node)."""
    cmax = np.maximum(
        np.interp(z_lo, profile.depth, profile.speed), np.interp(z_hi, profile.depth, profile.speed)
    )
    if np.ndim(z_lo) == 0 and np.ndim(z_hi) == 0:
        inside = profile.speed[(profile.depth > z_lo) & (profile.depth < z_hi)]
        return (max(float(cmax), float(inside.max())) if inside.size else cmax) + offset
    for zi, ci in zip(profile.depth[1:-1], profile.speed[1:-1], strict=True):
        inside = (z_lo < zi) & (zi < z_hi)
        cmax = np.where(inside, np.maximum(cmax, ci), cmax)
    return cmax + offset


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
    scale = np.maximum(Xa, dz)
    for _ in range(max_iter):
        root = np.sqrt(1.0 + u * u)
        ray = _Param(c_ref, u / root, 1.0 / root)
        x, dxdxi = _distance_and_slope(profile, ray, z_lo, z_hi, off)
        resid = x - Xa
        if np.all(np.abs(resid) <= rtol * scale):
            break
        dxdu = dxdxi / (c_ref * root**3)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(np.abs(resid) <= rtol * scale, 0.0, resid / dxdu)
        u = np.maximum(u - step, 0.0)
    else:
        raise RuntimeError("eigenray: Newton's method did not converge (please report)")

    ray = _Param(c_ref, np.where(shadow, np.nan, ray.cos0), np.where(shadow, np.nan, ray.sin0))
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
    Signs: derivatives are those of the signed angles (positive downward) of a ray from the
    source toward the receiver; ``receiver_depth`` derivatives move the receiver.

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
    sign = np.where(zr > zs, 1.0, -1.0)
    z_lo, z_hi = np.minimum(zs, zr), np.maximum(zs, zr)
    off = ray.speed_offset
    cs = np.interp(zs, profile.depth, profile.speed) + off
    cr = np.interp(zr, profile.depth, profile.speed) + off
    param = _Param(ray.reference_speed, xi * ray.reference_speed, ray.reference_sine)
    ss, sr = param.s(cs), param.s(cr)
    x_xi = ray.distance_slope
    if _is_uniform(z_lo) and _is_uniform(z_hi):
        lo, hi = float(np.asarray(z_lo).flat[0]), float(np.asarray(z_hi).flat[0])
        dx_dc, dt_dc = _offset_sensitivity(profile, param, lo, hi, _uniform(off))
    else:
        dx_dc, dt_dc = _offset_sensitivity(profile, param, z_lo, z_hi, off)
    with np.errstate(divide="ignore", invalid="ignore"):
        dxi_dX = 1.0 / x_xi
        # moving a deeper receiver down lengthens x by cot(theta_r); a shallower one, the reverse
        dxi_dzr = -sign * (xi * cr / sr) / x_xi
        dxi_dc = -dx_dc / x_xi
        dxi_dzs = sign * (xi * cs / ss) / x_xi
        gs = source_side_gradient(profile, zs, down=sign > 0)
        k = -sign / ss
        return EigenrayDerivatives(
            launch_angle_distance=k * cs * dxi_dX,
            launch_angle_receiver_depth=k * cs * dxi_dzr,
            launch_angle_speed_offset=k * (cs * dxi_dc + xi),
            travel_time_distance=xi,
            travel_time_receiver_depth=sign * sr / cr,
            travel_time_speed_offset=dt_dc - xi * dx_dc,
            launch_angle_source_depth=k * (cs * dxi_dzs + xi * gs),
            travel_time_source_depth=-sign * ss / cs,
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


def ray_endpoint_at_time(
    profile: SoundSpeedProfile,
    *,
    source_depth: ArrayLike,
    launch_angle: ArrayLike,
    travel_time: ArrayLike,
    speed_offset: ArrayLike = 0.0,
    rtol: float = 1e-13,
    max_iter: int = 100,
) -> RayEndpoint:
    """Depth and horizontal distance of a direct ray after ``travel_time`` (the fix's inverse).

    Solves t(xi; z_s -> z) = T for z by a safeguarded Newton iteration (dt/dz = 1/(c s),
    bisection whenever a step leaves the bracket), then x follows in closed form.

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
    for _ in range(max_iter):
        f = time_to(z) - Tg
        done = np.abs(f) <= rtol * np.maximum(Tg, 1e-300)
        if np.all(done | (status != 0)):
            break
        before = f < 0.0  # not yet far enough along the ray
        lo = np.where(before, z, lo)
        hi = np.where(before, hi, z)
        c = np.interp(z, profile.depth, profile.speed) + off
        with np.errstate(divide="ignore", invalid="ignore"):
            znew = z - sgn * f * c * ray.s(c)
        inside = (znew - lo) * (znew - hi) < 0.0
        z = np.where(done, z, np.where(inside, znew, 0.5 * (lo + hi)))
    ok = status == 0
    x, _ = _distance_and_slope(profile, ray, np.minimum(zs, z), np.maximum(zs, z), off)
    return RayEndpoint(
        depth=np.where(ok, z, np.nan), horizontal_distance=np.where(ok, x, np.nan), status=status
    )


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
