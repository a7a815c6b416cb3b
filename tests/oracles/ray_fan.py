"""Turned and reflected eigenrays by brute force: a dense fan of rays (tests only).

For one query (source and receiver depth, horizontal distance X, speed offset) every family
of up to ``max_events`` turning points and reflections (x = alpha x_P + beta x_Q + gamma x_R
of ``usblkit.ocean``'s path sums, the same for t) is evaluated on a dense fan of 1500 grazing
angles at the path's fastest speed; each sign change of x - X between neighbours is bisected
60 times and kept only where x meets X (a jump of x at a breakpoint does not). A ray's time is
taken as xi X + tau (tau = t - xi x), which is stationary at the root. No table, bound, caustic
search or Newton step of the module is used: only its path sums (tested against their own
NumPy oracle and, through the public functions, against the ODE oracle ``rays_ode``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usblkit import ocean


@dataclass(frozen=True)
class FanRays:
    """The rays found: travel time [s], family index (``ocean._families``) and grazing angle
    phi at the reference speed ``c_star`` [rad] of each."""

    time: np.ndarray
    family: np.ndarray
    phi: np.ndarray
    c_star: float


def fan_rays(
    profile: ocean.SoundSpeedProfile,
    zs: float,
    zr: float,
    X: float,
    off: float = 0.0,
    max_events: int = 4,
) -> FanRays:
    """Every turned or reflected eigenray of the query that the fan brackets."""
    w = ocean._water(profile)
    z_lo, z_hi = min(zs, zr), max(zs, zr)
    cs = float(ocean._max_speed(profile, z_lo, z_hi, off))
    co, n_lower, n_upper = ocean._family_table(ocean._families(max_events))
    C = co[:, :, int(zs <= zr)]  # (F, 3)

    def at(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = phi.size
        rays = ocean._Rays(w, np.full(n, cs), np.cos(phi), np.sin(phi), np.full(n, off))
        b = rays.bounds(np.full(n, z_lo), np.full(n, z_hi))
        parts = np.stack([b.P, b.Q, b.R])  # (3, 5, n)
        x = sum(np.where(C[:, j, None] == 0, 0.0, C[:, j, None] * parts[j, 0]) for j in range(3))
        t = sum(np.where(C[:, j, None] == 0, 0.0, C[:, j, None] * parts[j, 1]) for j in range(3))
        ok = (
            ((n_lower[:, None] == 0) | (b.lower != ocean._OPEN)[None])
            & ((n_upper[:, None] == 0) | (b.upper != ocean._OPEN)[None])
            & np.isfinite(x)
        )
        xi = np.cos(phi) / cs
        return x, t + xi[None] * (X - x), ok  # (F, n): x and the fan function xi X + tau

    phi = np.r_[np.geomspace(1e-10, 0.02, 600), np.linspace(0.02, 0.5 * np.pi - 1e-6, 901)[1:]]
    x, _, ok = at(phi)
    f = x - X
    f_i, j_i = np.nonzero(ok[:, :-1] & ok[:, 1:] & ((f[:, :-1] < 0.0) != (f[:, 1:] < 0.0)))
    lo, hi, f_lo = phi[j_i], phi[j_i + 1], f[f_i, j_i]
    k = np.arange(lo.size)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        xm, _, _ = at(mid)
        right = (xm[f_i, k] - X < 0.0) == (f_lo < 0.0)
        lo, hi = np.where(right, mid, lo), np.where(right, hi, mid)
    mid = 0.5 * (lo + hi)
    xm, Fm, okm = at(mid)
    root = okm[f_i, k] & (np.abs(xm[f_i, k] - X) <= 1e-6 * max(X, 1.0))
    return FanRays(Fm[f_i, k][root], f_i[root], mid[root], cs)
