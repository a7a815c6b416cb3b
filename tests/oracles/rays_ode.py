"""An independent eigenray oracle: the ray equations integrated numerically (scipy).

The arc-length ray equations of a range-independent medium [Jensen et al., Computational Ocean
Acoustics, §3.2], with xi = cos(theta)/c constant and zeta = sin(theta)/c,

    dx/ds = c xi,   dz/ds = c zeta,   dzeta/ds = -(dc/dz)/c²,   dT/ds = 1/c,

integrated by DOP853 layer by layer (restarted at every node, where dc/dz jumps), with the
surface (z = 0) and, if given, the bottom as mirrors and terminal at x = X. Turning points are
where zeta changes sign. Eigenrays are found by scanning the launch angle and solving
z(X; theta0) = z_r by Brent's method in each bracket whose rays meet the same sequence of
events. Nothing here uses usblkit's closed forms or root search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


@dataclass(frozen=True)
class OdeRay:
    """Where a launched ray is when it reaches the horizontal distance X."""

    depth: float
    time: float
    arrival_angle: float
    turning_depths: tuple[float, ...]
    reflections: tuple[str, ...]  # "surface" / "bottom", in order
    events: str  # the sequence: "U"/"L" turning, "S"/"B" reflections

    @property
    def signature(self) -> tuple[str, bool]:
        return self.events, self.arrival_angle > 0.0


def shoot(
    depth: np.ndarray,
    speed: np.ndarray,
    *,
    source_depth: float,
    launch_angle: float,
    distance: float,
    bottom: float | None = None,
    max_events: int = 8,
) -> OdeRay | None:
    """Integrate one ray to x = distance; None if it leaves the table or has too many events."""
    z_nodes = np.asarray(depth, float)
    c_nodes = np.asarray(speed, float)
    if bottom is not None:
        keep = z_nodes < bottom
        z_nodes = np.r_[z_nodes[keep], bottom]
        c_nodes = np.r_[c_nodes[keep], np.interp(bottom, depth, speed)]
    c0 = float(np.interp(source_depth, z_nodes, c_nodes))
    xi = math.cos(launch_angle) / c0
    y = np.array([0.0, source_depth, math.sin(launch_angle) / c0, 0.0])
    turns: list[float] = []
    refl: list[str] = []
    events = ""
    top_reflects = z_nodes[0] == 0.0
    for _ in range(10_000):
        # restart on the invariant: zeta² = 1/c(z)² - xi² at the node (no drift across nodes)
        c_here = float(np.interp(y[1], z_nodes, c_nodes))
        y[2] = math.copysign(math.sqrt(max(1.0 / c_here**2 - xi * xi, 0.0)), y[2])
        down = y[2] > 0.0
        z = y[1]
        # the layer the ray is in, given its direction at a node
        i = int(np.searchsorted(z_nodes, z, side="right" if down else "left")) - 1
        i = min(max(i, 0), z_nodes.size - 2)
        za, zb = z_nodes[i], z_nodes[i + 1]
        g = (c_nodes[i + 1] - c_nodes[i]) / (zb - za)
        ca = c_nodes[i]

        def rhs(s: float, q: np.ndarray, ca: float = ca, g: float = g, za: float = za) -> list:
            c = ca + g * (q[1] - za)
            return [c * xi, c * q[2], -g / (c * c), 1.0 / c]

        def top(s: float, q: np.ndarray, za: float = za) -> float:
            return q[1] - za

        def bot(s: float, q: np.ndarray, zb: float = zb) -> float:
            return q[1] - zb

        def far(s: float, q: np.ndarray) -> float:
            return q[0] - distance

        def turn(s: float, q: np.ndarray) -> float:
            return q[2]

        for ev in (top, bot, far):
            ev.terminal = True  # type: ignore[attr-defined]
        top.direction, bot.direction, far.direction = -1.0, 1.0, 1.0  # type: ignore[attr-defined]
        turn.terminal = False  # type: ignore[attr-defined]
        step = math.inf
        for _attempt in range(6):
            sol = solve_ivp(
                rhs, (0.0, 1e7), y, method="DOP853", rtol=1e-13,
                atol=[1e-10, 1e-10, 1e-19, 1e-14], events=(top, bot, far, turn), max_step=step,
            )  # fmt: skip
            # a turning point outside the layer: a grazing ray crossed a node and came back
            # within one step (the crossing was missed); again with shorter steps
            zt = [q[1] for q in sol.y_events[3]]
            if all(za - 1e-12 <= v <= zb + 1e-12 for v in zt):
                break
            depth_out = max(max(v - zb, za - v) for v in zt)
            step = 0.5 * math.sqrt(2.0 * (ca / abs(g) if g else 1e9) * depth_out) + 1e-6
        for yt in sol.y_events[3]:
            turns.append(float(yt[1]))
            events += "L" if g > 0 else "U"
        if sol.t_events[2].size:  # reached X
            q = sol.y_events[2][0]
            c = ca + g * (q[1] - za)
            return OdeRay(
                depth=float(q[1]),
                time=float(q[3]),
                arrival_angle=math.atan2(q[2] * c, xi * c),
                turning_depths=tuple(turns),
                reflections=tuple(refl),
                events=events,
            )
        if sol.t_events[0].size:
            y = sol.y_events[0][0].copy()
            y[1] = za
            if i == 0:
                if not top_reflects:
                    return None
                y[2] = -y[2]
                refl.append("surface")
                events += "S"
        elif sol.t_events[1].size:
            y = sol.y_events[1][0].copy()
            y[1] = zb
            if i == z_nodes.size - 2:
                if bottom is None:
                    return None
                y[2] = -y[2]
                refl.append("bottom")
                events += "B"
        else:
            return None
        if len(events) > max_events:
            return None
    return None


@dataclass(frozen=True)
class OdeEigenray:
    launch_angle: float
    time: float
    arrival_angle: float
    events: str
    turning_depths: tuple[float, ...]


def eigenrays(
    depth: np.ndarray,
    speed: np.ndarray,
    *,
    source_depth: float,
    receiver_depth: float,
    distance: float,
    bottom: float | None = None,
    max_events: int = 4,
    angles: np.ndarray | None = None,
) -> list[OdeEigenray]:
    """Every eigenray with at most ``max_events`` events found by a launch-angle scan."""
    grid = np.radians(np.linspace(-30.0, 30.0, 241)) if angles is None else angles
    kw = {"source_depth": source_depth, "distance": distance, "bottom": bottom,
          "max_events": max_events}  # fmt: skip

    def at(th: float) -> OdeRay | None:
        return shoot(depth, speed, launch_angle=th, **kw)  # type: ignore[arg-type]

    rays = [at(float(th)) for th in grid]
    found: list[OdeEigenray] = []
    for j in range(grid.size - 1):
        a, b = rays[j], rays[j + 1]
        if a is None or b is None or a.signature != b.signature:
            continue
        fa, fb = a.depth - receiver_depth, b.depth - receiver_depth
        if fa * fb > 0.0:
            continue

        def miss(th: float, sig: tuple[str, bool] = a.signature) -> float:
            r = at(th)
            if r is None or r.signature != sig:
                raise ValueError("bracket changed its events")
            return r.depth - receiver_depth

        th = brentq(miss, float(grid[j]), float(grid[j + 1]), xtol=1e-15, rtol=1e-15)
        r = at(th)
        assert r is not None
        if len(r.events) <= max_events:
            found.append(OdeEigenray(th, r.time, r.arrival_angle, r.events, r.turning_depths))
    return sorted(found, key=lambda e: e.time)
