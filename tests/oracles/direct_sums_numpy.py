"""NumPy oracle of the compiled direct-ray layer sums (tests only).

The direct eigenray's sums for a depth pair per ray (``usblkit.ocean._distance_and_slope``,
``_travel_time``, ``_offset_sensitivity`` and ``_max_speed`` when the depths are arrays) are a
compiled loop over each ray's layers (:func:`usblkit._kernels.direct_sums`,
:func:`usblkit._kernels.max_speeds`); these are the whole-array NumPy versions the module ran
before (a Python loop over the layers, each a NumPy operation on every ray), in the same order
of operations per layer, so the two agree to the last bit or to rounding
(``tests/test_ocean_compiled.py``). The closed forms themselves are checked against numerical
integration of the ray equations (``tests/test_rays.py``, ``tests/oracles/rays_ode.py``).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.ocean import SoundSpeedProfile, _log1p_ratio, _Param

_Depth = Any


def layers(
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


def distance_and_slope(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Horizontal distance x(xi) [m] of the direct ray over [z_lo, z_hi] and dx/dxi [m²/s].

    ``offset`` [m/s] is added to the profile's speeds (a scalar, or one per ray).
    """
    xi = ray.xi
    x = np.zeros(np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi)))
    dx = np.zeros_like(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            x += np.where(dz > 0.0, xi * (ca + cb) * dz / (sa + sb), 0.0)
            dx += np.where(dz > 0.0, (ca + cb) * dz / ((sa + sb) * sa * sb), 0.0)
    return x, dx


def travel_time(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> FloatArray:
    """Travel time t(xi) [s] of the direct ray over [z_lo, z_hi] (layer closed form)."""
    xi = ray.xi
    t = np.zeros(np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi)))
    xi2 = xi * xi
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            g = (cb - ca) / np.where(dz > 0.0, dz, 1.0)
            k = xi2 * (ca + cb) * dz / ((sa + sb) * (1.0 + sb))
            tl = dz / ca * _log1p_ratio(g * dz / ca) + k * _log1p_ratio(k * g)
            t += np.where(dz > 0.0, tl, 0.0)
    return t


def offset_sensitivity(
    profile: SoundSpeedProfile, ray: _Param, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> tuple[FloatArray, FloatArray]:
    """dx/dc0 [s] and dt/dc0 [s²/m] at fixed xi (``usblkit.ocean._offset_sensitivity``)."""
    xi = ray.xi
    shape = np.broadcast_shapes(np.shape(xi), np.shape(z_lo), np.shape(z_hi))
    dxc, dtc = np.zeros(shape), np.zeros(shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        for dz, ca, cb in layers(profile, z_lo, z_hi, offset):
            sa, sb = ray.s(ca), ray.s(cb)
            w = (ca + cb) * dz
            dxc += np.where(dz > 0.0, xi * w / (sa * sb * (cb * sa + ca * sb)), 0.0)
            num = -w * (1.0 - xi * xi * (ca * ca + cb * cb))
            dtc += np.where(dz > 0.0, num / ((ca * sa + cb * sb) * ca * sa * cb * sb), 0.0)
    return dxc, dtc


def max_speed(
    profile: SoundSpeedProfile, z_lo: _Depth, z_hi: _Depth, offset: Any = 0.0
) -> FloatArray:
    """max c(z) over [z_lo, z_hi] [m/s] (at an end or at an interior node)."""
    cmax = np.maximum(
        np.interp(z_lo, profile.depth, profile.speed), np.interp(z_hi, profile.depth, profile.speed)
    )
    for zi, ci in zip(profile.depth[1:-1], profile.speed[1:-1], strict=True):
        inside = (z_lo < zi) & (zi < z_hi)
        cmax = np.where(inside, np.maximum(cmax, ci), cmax)
    return cmax + offset
