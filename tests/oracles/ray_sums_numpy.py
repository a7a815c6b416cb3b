"""NumPy oracle of the compiled ray path sums (tests only).

:func:`usblkit._kernels.ray_bounds` and :func:`usblkit._kernels.ray_segments` (behind
``usblkit.ocean``'s turned and reflected eigenrays and :func:`usblkit.ocean.ray_endpoint_at_time`)
are loops over each ray's nodes; this is the same computation as whole-array NumPy operations
(what the module ran before): the layer terms at every node, their running sums, and a
segment's sum as the difference of two running sums. The compiled loop adds the whole layers
one by one instead, so the two agree to rounding (``tests/test_ocean_compiled.py``); both are
checked against numerical integration of the ray equations through the public functions
(``tests/test_ocean_arrivals.py``, ``tests/oracles/rays_ode.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from usblkit._types import FloatArray
from usblkit.ocean import _OPEN, _REFLECT, _TURN, _Bounds, _log1p_ratio, _Rays, _Water


def _layer_terms(
    ca: Any, cb: Any, sa: Any, sb: Any, dz: Any, g: Any, xi: Any, full: bool = True
) -> FloatArray:
    """(x, t, dx/dxi, dx/dc0, dt/dc0) of a pass through a layer part from speed ca to cb over dz
    (s = abs(sin theta) at its ends; the module docstring's closed forms), stacked first; only
    (x, dx/dxi) unless ``full``."""
    w = (ca + cb) * dz
    q = sa + sb
    x = xi * w / q
    if not full:
        return np.stack(np.broadcast_arrays(x, w / (q * sa * sb)))
    k = xi * xi * w / (q * (1.0 + sb))
    t = dz / ca * _log1p_ratio(g * dz / ca) + k * _log1p_ratio(k * g)
    dxi = w / (q * sa * sb)
    dxc = xi * w / (sa * sb * (cb * sa + ca * sb))
    dtc = -w * (1.0 - xi * xi * (ca * ca + cb * cb)) / ((ca * sa + cb * sb) * ca * sa * cb * sb)
    return np.stack(np.broadcast_arrays(x, t, dxi, dxc, dtc))


def _turn_terms(ca: Any, sa: Any, cv: Any, g_abs: Any, xi: Any, full: bool = True) -> FloatArray:
    """(x, t, dx/dxi, dx/dc0, dt/dc0) from speed ca to the turning point (c = cv = 1/xi) in a
    layer of gradient magnitude g_abs: x = s_a/(g xi), t = ln(c_v (1 + s_a)/c_a)/g [2, §3.3];
    dx/dxi = -1/(g xi² s_a), dx/dc0 = -xi c_a/(g s_a), dt/dc0 = -(xi² c_a/(s_a (1 + s_a))
    + 1/c_a)/g."""
    x = sa / (g_abs * xi)
    if not full:
        return np.stack(np.broadcast_arrays(x, -1.0 / (g_abs * xi * xi * sa)))
    dcv = cv * cv * sa * sa / (cv + ca)  # c_v - c_a without cancellation
    t = np.log1p((dcv + cv * sa) / ca) / g_abs
    dxi = -1.0 / (g_abs * xi * xi * sa)
    dxc = -xi * ca / (g_abs * sa)
    dtc = -(xi * xi * ca / (sa * (1.0 + sa)) + 1.0 / ca) / g_abs
    return np.stack(np.broadcast_arrays(x, t, dxi, dxc, dtc))


class Rays(_Rays):
    """Rays (c0, cos0, sin0) with per-ray speed offsets: the layer terms at every node
    (``speed`` and ``s`` are :class:`usblkit.ocean._Rays`'s)."""

    def __init__(self, w: _Water, c0: FloatArray, cos0: FloatArray, sin0: FloatArray,
                 off: FloatArray, full: bool = True,
                 span: tuple[FloatArray, FloatArray] | None = None) -> None:  # fmt: skip
        self.w, self.c0, self.cos0, self.sin0, self.off = w, c0, cos0, sin0, off
        self.full = full
        with np.errstate(divide="ignore", invalid="ignore"):
            self.xi = cos0 / c0
            self.cv = c0 / cos0
        C = w.c[None, :] + off[:, None]
        A = (c0[:, None] - C) * (c0[:, None] + C) + (C * sin0[:, None]) ** 2
        S = np.sqrt(np.maximum(A, 0.0)) / c0[:, None]
        self.C, self.A, self.S = C, A, S
        # the running sums are needed only over the nodes the rays can use (``span``: the
        # rays' source-receiver interval, for :meth:`bounds` of that interval only)
        a, b = (0, w.z.size - 1) if span is None else self._needed(*span)
        self.col0 = a
        sl = slice(a, b + 1)
        ok = (A[:, sl][:, :-1] > 0.0) & (A[:, sl][:, 1:] > 0.0)
        Cs, Ss = C[:, sl], S[:, sl]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            terms = _layer_terms(
                Cs[:, :-1], Cs[:, 1:], Ss[:, :-1], Ss[:, 1:], np.diff(w.z[sl]), w.g[a:b],
                self.xi[:, None], full,
            )  # fmt: skip
        terms = np.where(ok, terms, 0.0)
        K = np.zeros((terms.shape[0], c0.size, b - a + 1))
        np.cumsum(terms, axis=2, out=K[:, :, 1:])
        self.K = K

    def _needed(self, z_lo: FloatArray, z_hi: FloatArray) -> tuple[int, int]:
        """First and last node any ray uses between its bounds (an open side: none beyond)."""
        z, n, blocked = self.w.z, self.w.z.size, self.A <= 0.0
        hit = (z[None, :] > z_hi[:, None]) & blocked
        far = n - 1 if self.w.bottom_reflects else np.searchsorted(z, z_hi, side="left")
        last = np.where(hit.any(axis=1), np.argmax(hit, axis=1), far)
        hit = (z[None, :] < z_lo[:, None]) & blocked
        near = 0 if self.w.top_reflects else np.searchsorted(z, z_lo, side="right") - 1
        first = np.where(hit.any(axis=1), n - 1 - np.argmax(hit[:, ::-1], axis=1), near)
        a = int(np.clip(np.min(first, initial=n - 2), 0, n - 2))
        b = int(np.clip(np.max(last, initial=1), a + 1, n - 1))
        return a, b

    def _sums(self, rows: np.ndarray, node: np.ndarray) -> FloatArray:
        """The running sums from the first used node to ``node`` (per ray), shape (n_t, M)."""
        j = np.clip(node - self.col0, 0, self.K.shape[2] - 1)
        return self.K[:, rows, j]

    def segment(self, za: FloatArray, zb: FloatArray) -> FloatArray:
        """Sums over [za, zb] (per ray, za <= zb, no turning point inside), shape (5, M)."""
        z, n, rows = self.w.z, self.w.z.size, np.arange(za.size)
        ia = np.clip(np.searchsorted(z, za, side="right") - 1, 0, n - 2)
        ib = np.clip(np.searchsorted(z, zb, side="left") - 1, 0, n - 2)
        ca, cb = self.speed(za), self.speed(zb)
        sa, sb = self.s(ca), self.s(cb)
        xi, g = self.xi, self.w.g
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            f = self.full
            one = _layer_terms(ca, cb, sa, sb, zb - za, g[ia], xi, f)
            head = _layer_terms(ca, self.C[rows, ia + 1], sa, self.S[rows, ia + 1],
                                z[ia + 1] - za, g[ia], xi, f)  # fmt: skip
            tail = _layer_terms(self.C[rows, ib], cb, self.S[rows, ib], sb, zb - z[ib], g[ib], xi,
                                f)  # fmt: skip
            mid = self._sums(rows, ib) - self._sums(rows, ia + 1)
            out = np.where(ia >= ib, one, head + mid + tail)
        return np.where(zb > za, out, 0.0)

    def bounds(self, z_lo: FloatArray, z_hi: FloatArray) -> _Bounds:
        """P, Q, R and the bounds of rays between z_lo <= z_hi (1/xi >= c on [z_lo, z_hi])."""
        w, n = self.w, self.w.z.size
        z = w.z
        # lower bound: the first node below z_hi that the ray cannot reach
        hit = (z[None, :] > z_hi[:, None]) & (self.A <= 0.0)
        has = hit.any(axis=1)
        j = np.maximum(np.argmax(hit, axis=1) - 1, 0)  # the turning layer
        zt0 = np.maximum(z_hi, z[j])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ct = self.speed(zt0)
            st = self.s(ct)
            gl = np.abs(w.g[j])
            turn = self.segment(z_hi, zt0) + _turn_terms(ct, st, self.cv, gl, self.xi, self.full)
            z_turn = zt0 + self.cv * self.cv * st * st / ((self.cv + ct) * gl)
        if w.bottom_reflects:
            floor, kind, depth = self.segment(z_hi, np.full(z_hi.shape, z[-1])), _REFLECT, z[-1]
        else:
            floor, kind, depth = np.full((self.K.shape[0], z_hi.size), np.nan), _OPEN, np.nan
        R = np.where(has, turn, floor)
        lower = np.where(has, _TURN, kind).astype(np.int8)
        lower_depth = np.where(has, z_turn, np.full(z_hi.shape, depth))
        # upper bound: the first node above z_lo that the ray cannot reach
        hit = (z[None, :] < z_lo[:, None]) & (self.A <= 0.0)
        has = hit.any(axis=1)
        k = np.minimum(n - 1 - np.argmax(hit[:, ::-1], axis=1), n - 2)  # the turning layer
        zt0 = np.minimum(z_lo, z[k + 1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ct = self.speed(zt0)
            st = self.s(ct)
            gu = np.abs(w.g[k])
            turn = self.segment(zt0, z_lo) + _turn_terms(ct, st, self.cv, gu, self.xi, self.full)
            z_turn = zt0 - self.cv * self.cv * st * st / ((self.cv + ct) * gu)
        if w.top_reflects:
            roof, kind, depth = self.segment(np.full(z_lo.shape, z[0]), z_lo), _REFLECT, z[0]
        else:
            roof, kind, depth = np.full((self.K.shape[0], z_lo.size), np.nan), _OPEN, np.nan
        P = np.where(has, turn, roof)
        upper = np.where(has, _TURN, kind).astype(np.int8)
        upper_depth = np.where(has, z_turn, np.full(z_lo.shape, depth))
        return _Bounds(P, self.segment(z_lo, z_hi), R, upper, lower, upper_depth, lower_depth)
