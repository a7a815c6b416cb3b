"""The compiled ray path sums against their NumPy oracle.

``usblkit._kernels.ray_bounds`` and ``ray_segments`` (the only implementation behind
``usblkit.ocean``'s turned and reflected eigenrays and ``ray_endpoint_at_time``) against
``tests/oracles/ray_sums_numpy.py`` (the whole-array NumPy version the module ran before: running
sums over every node, a segment as a difference of two of them). The kernel adds whole layers
one by one, so the sums agree to rounding, not bit for bit; the bounds' kinds are equal and
their depths agree to rounding. Both stand on the ray equations integrated by SciPy through
the public functions (tests/test_ocean_arrivals.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from tests.oracles import direct_sums_numpy as direct
from tests.oracles import ray_fan
from tests.oracles.ray_sums_numpy import Rays

from usblkit import _kernels, ocean

_MUNK_Z = np.linspace(0.0, 5000.0, 501)
PROFILES = {
    "munk-500-layers": ocean.SoundSpeedProfile(depth=_MUNK_Z, speed=ocean.munk_speed(_MUNK_Z)),
    "munk-with-bottom": ocean.SoundSpeedProfile(
        depth=_MUNK_Z, speed=ocean.munk_speed(_MUNK_Z), bottom_depth=3210.0
    ),
    "duct": ocean.SoundSpeedProfile(
        depth=[0.0, 55.0, 60.0, 100.0, 300.0, 1000.0],
        speed=[1541.34, 1542.24, 1538.0, 1533.0, 1510.0, 1482.0],
    ),
    "steep-no-surface": ocean.SoundSpeedProfile(
        depth=[2.0, 100.0, 130.0, 1000.0], speed=[1500.0, 1500.2, 1540.0, 1541.0]
    ),
}


def _rays(profile: ocean.SoundSpeedProfile, n: int, seed: int) -> tuple:
    """Random depth pairs (some on nodes), offsets and grazing angles at the path's c_*."""
    rng = np.random.default_rng(seed)
    w = ocean._water(profile)
    top, bottom = float(w.z[0]), float(w.z[-1])
    a, b = rng.uniform(top, bottom, (2, n))
    on_node = rng.random(n) < 0.2
    a = np.where(on_node, w.z[rng.integers(0, w.z.size, n)], a)
    z_lo, z_hi = np.minimum(a, b), np.maximum(a, b)
    off = np.where(rng.random(n) < 0.5, 0.0, rng.normal(0.0, 2.0, n))
    c_star = np.asarray(ocean._max_speed(profile, z_lo, z_hi, off))
    phi = np.concatenate([rng.uniform(1e-9, 0.5 * np.pi - 1e-9, n - 3), [1e-9, 1e-4, 1.5]])
    return w, (c_star, np.cos(phi), np.sin(phi), off), z_lo, z_hi


def _close(got: np.ndarray, ref: np.ndarray) -> None:
    """Equal to rounding: NaN where the oracle's is; else within 1e-11 relative, or 1e-12 of
    the largest sum of the batch (the oracle's difference of two running sums loses digits)."""
    assert_array_equal(np.isnan(got), np.isnan(ref))
    ok = ~np.isnan(ref)
    g, r = got[ok], ref[ok]
    scale = np.max(np.abs(r), initial=0.0)
    assert np.all(np.abs(g - r) <= 1e-11 * np.abs(r) + 1e-12 * scale), np.max(np.abs(g - r))


@pytest.mark.parametrize("name", list(PROFILES))
@pytest.mark.parametrize("full", [True, False])
def test_bounds_are_the_numpy_bounds(name: str, full: bool) -> None:
    w, rays, z_lo, z_hi = _rays(PROFILES[name], 400, seed=3)
    got = ocean._Rays(w, *rays, full=full).bounds(z_lo, z_hi)
    ref = Rays(w, *rays, full=full).bounds(z_lo, z_hi)
    assert_array_equal(got.upper, ref.upper)
    assert_array_equal(got.lower, ref.lower)
    assert_allclose(got.upper_depth, ref.upper_depth, rtol=1e-13, atol=1e-9)
    assert_allclose(got.lower_depth, ref.lower_depth, rtol=1e-13, atol=1e-9)
    assert len(set(ref.lower.tolist()) | set(ref.upper.tolist())) >= 2  # turned and not
    rows = [0, 1, 2, 3, 4] if full else [0, 2]
    for part in ("P", "Q", "R"):
        g, r = getattr(got, part), getattr(ref, part)
        r = r if full else np.stack([r[0], np.zeros_like(r[0]), r[1]])  # the oracle's (x, dx/dxi)
        for k in rows:
            _close(g[k], r[k])


@pytest.mark.parametrize("name", list(PROFILES))
def test_delays_are_the_numpy_bounds_delays(name: str) -> None:
    """``usblkit._kernels.ray_delays`` (the vertical delays tau = t - xi x above z_lo and
    below z_hi, summed layer by layer until they reach ``need``): with no limit, the NumPy
    oracle's t - xi x of P and R (+inf where a side is open); with one, a lower bound that
    reaches the limit or is the whole delay."""
    w, rays, z_lo, z_hi = _rays(PROFILES[name], 400, seed=9)
    ref = Rays(w, *rays).bounds(z_lo, z_hi)
    xi = rays[1] / rays[0]
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    tau = np.stack([ref.P[1] - xi * ref.P[0], ref.R[1] - xi * ref.R[0]])
    tau = np.where(np.isnan(tau), np.inf, tau)
    got = _kernels.ray_delays(water, rays, z_lo, z_hi, np.full(z_lo.size, np.inf))
    assert_array_equal(np.isinf(got), np.isinf(tau))
    fin = np.isfinite(tau)
    scale = np.stack([ref.P[1], ref.R[1]])[fin]
    assert np.all(np.abs(got[fin] - tau[fin]) <= 1e-12 * scale + 1e-15)
    need = np.random.default_rng(2).uniform(0.0, 1.0, z_lo.size) * np.nanmax(
        np.where(fin, tau, np.nan), axis=0, initial=0.0)  # fmt: skip
    part = _kernels.ray_delays(water, rays, z_lo, z_hi, need)
    assert np.all(part <= got + 1e-12 * np.abs(np.where(np.isfinite(got), got, 0.0)))
    assert np.all((part >= need[None, :]) | np.isclose(part, got, rtol=0, atol=1e-12 * scale.max()))
    assert np.sum(part < got) >= 50  # stopped early


@pytest.mark.parametrize("name", list(PROFILES))
def test_segments_are_the_numpy_segments(name: str) -> None:
    w, rays, z_lo, z_hi = _rays(PROFILES[name], 400, seed=5)
    # segments between the source and the first bound hold no turning point
    b = Rays(w, *rays).bounds(z_lo, z_hi)
    stop = np.where(np.isnan(b.lower_depth), w.z[-1], np.minimum(b.lower_depth, w.z[-1]))
    for za, zb in ((z_lo, z_hi), (z_hi, 0.5 * (z_hi + stop)), (z_hi, z_lo)):
        got = ocean._Rays(w, *rays).segment(za, zb)
        ref = Rays(w, *rays).segment(za, zb)
        for k in range(5):
            _close(got[k], ref[k])


@pytest.mark.parametrize("name", list(PROFILES))
def test_direct_sums_are_the_numpy_sums(name: str) -> None:
    """x, dx/dxi, t, dx/dc0, dt/dc0 and c_* of direct rays, a depth pair per ray: the same
    bits (same per-layer operations in the same order), up to a few ulps of the sums."""
    profile = PROFILES[name]
    w, (c_star, cos0, sin0, off), z_lo, z_hi = _rays(profile, 400, seed=11)
    z_lo, z_hi = np.minimum(z_lo, profile.depth[-1]), np.minimum(z_hi, profile.depth[-1])
    assert_array_equal(ocean._max_speed(profile, z_lo, z_hi, off),
                       direct.max_speed(profile, z_lo, z_hi, off))  # fmt: skip
    ray = ocean._Param(c_star, cos0, sin0)
    pairs = (
        (ocean._distance_and_slope, direct.distance_and_slope),
        (ocean._offset_sensitivity, direct.offset_sensitivity),
    )
    for fn, ref in pairs:
        for g, r in zip(fn(profile, ray, z_lo, z_hi, off), ref(profile, ray, z_lo, z_hi, off),
                        strict=True):  # fmt: skip
            assert_allclose(g, r, rtol=1e-14, atol=0)
    t = ocean._travel_time(profile, ray, z_lo, z_hi, off)
    assert_allclose(t, direct.travel_time(profile, ray, z_lo, z_hi, off), rtol=1e-14, atol=0)


@pytest.mark.parametrize("name", list(PROFILES))
@pytest.mark.parametrize("offset", [0.0, -1.7])
def test_grid_tables_are_the_numpy_bounds(name: str, offset: float) -> None:
    """``usblkit._kernels.grid_tables`` (a table of rays on a grid of turning speeds shared by
    every depth pair: the whole layers from running sums over the grid rays,
    ``ray_grid``) against the NumPy oracle's bounds of the same rays, one by one: entry 0 the
    pair's grazing ray, entries 1.. the grid rays faster than the pair's c_*."""
    from usblkit import _kernels

    profile = PROFILES[name]
    w, (c_star, _, _, _), z_lo, z_hi = _rays(profile, 60, seed=17)
    c_star = np.asarray(ocean._max_speed(profile, z_lo, z_hi, offset))
    speeds = w.c + offset
    cv = np.sort(np.r_[np.linspace(speeds.min(), speeds.max(), 40), speeds.max() * 1.3,
                       speeds[1:-1] * (1.0 + 1e-12)])  # fmt: skip
    grid = _kernels.ray_grid((w.z, w.c, w.g), offset, cv)
    k0 = np.searchsorted(cv, c_star, side="right")
    width = 1 + int(np.max(cv.size - k0))
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    X3, D3, kinds = _kernels.grid_tables(water, offset, grid, (z_lo, z_hi, c_star), k0, 1e-9,
                                         width)  # fmt: skip
    for e in range(width):
        k = k0 + e - 1
        has = (k < cv.size) if e else np.ones(k.shape, bool)
        if not np.any(has):
            continue
        if e == 0:
            rays = (c_star, np.full(c_star.shape, np.cos(1e-9)), np.full(c_star.shape, 1e-9))
        else:
            cvk = cv[np.minimum(k, cv.size - 1)]
            rays = (cvk, np.ones(cvk.shape), np.zeros(cvk.shape))
        rays = tuple(a[has] for a in rays)
        ref = Rays(w, *rays, np.full(int(has.sum()), offset), full=False).bounds(
            z_lo[has], z_hi[has]
        )
        assert_array_equal(kinds[0, has, e], ref.upper)
        assert_array_equal(kinds[1, has, e], ref.lower)
        for part, r in enumerate((ref.P, ref.Q, ref.R)):
            _close(X3[part, has, e], r[0])
            _close(D3[part, has, e], r[1])
        assert np.all(np.isnan(X3[:, ~has, e]))
        # the travel times of the same entries (``grid_times``, the running sums of t)
        full = Rays(w, *rays, np.full(int(has.sum()), offset)).bounds(z_lo[has], z_hi[has])
        T3 = _kernels.grid_times(water, offset, grid, (z_lo[has], z_hi[has], c_star[has]),
                                 k[has] if e else np.full(int(has.sum()), -1), 1e-9)  # fmt: skip
        for part, r in enumerate((full.P, full.Q, full.R)):
            _close(T3[part], r[1])


@pytest.mark.parametrize("name", list(PROFILES))
def test_grid_tables_in_a_window_are_the_whole_tables_there(name: str) -> None:
    """``grid_tables`` with a window of ray parameters per pair: the entries of every cell
    whose ray parameters (entry 0 cos(edge)/c_*, entry e the grid ray's 1/cv) meet the
    window, from the first such cell to the last, are the whole table's bit for bit (also
    with a finite reach); every other entry is NaN and open; a window of the whole line is
    the whole table."""
    from usblkit import _kernels

    profile = PROFILES[name]
    w, _, z_lo, z_hi = _rays(profile, 60, seed=31)
    c_star = np.asarray(ocean._max_speed(profile, z_lo, z_hi, 0.0))
    cv = np.sort(np.r_[np.linspace(w.c.min(), w.c.max(), 40), w.c.max() * 1.3])
    grid = _kernels.ray_grid((w.z, w.c, w.g), 0.0, cv)
    k0 = np.searchsorted(cv, c_star, side="right")
    G = 1 + int(np.max(cv.size - k0))
    water = (w.z, w.c, w.g, w.top_reflects, w.bottom_reflects)
    # the entries' ray parameters, NaN past the grid
    k = k0[:, None] + np.arange(G)[None, :] - 1
    xi = np.where(k < cv.size, 1.0 / cv[np.minimum(k, cv.size - 1)], np.nan)
    xi[:, 0] = np.cos(1e-9) / c_star
    rng = np.random.default_rng(2)
    a, b = np.sort(rng.uniform(0.3 / w.c.max(), 1.0 / c_star, (2, c_star.size)), axis=0)
    a[::7], b[::7] = -np.inf, np.inf  # the whole line
    a[3::7], b[3::7] = 0.0, 0.1 / w.c.max()  # steeper than every entry: none
    reach = rng.uniform(0.0, 3.0 * (w.z[-1] - w.z[0]), c_star.size)
    for r in (None, reach):
        whole = _kernels.grid_tables(water, 0.0, grid, (z_lo, z_hi, c_star), k0, 1e-9, G, r)
        part = _kernels.grid_tables(water, 0.0, grid, (z_lo, z_hi, c_star), k0, 1e-9, G, r,
                                    (a, b))  # fmt: skip
        meets = (np.fmin(xi[:, :-1], xi[:, 1:]) <= b[:, None]) & (
            np.fmax(xi[:, :-1], xi[:, 1:]) >= a[:, None]
        )
        for i in range(c_star.size):
            j = np.flatnonzero(meets[i])
            span = np.zeros(G, dtype=bool)
            if np.isinf(a[i]) and np.isinf(b[i]):
                span[:] = True
            elif j.size:
                span[j[0] : j[-1] + 2] = True
            for got, ref in zip(part, whole, strict=True):
                assert_array_equal(got[:, i, span], ref[:, i, span])
            assert np.all(np.isnan(part[0][:, i, ~span]) & np.isnan(part[1][:, i, ~span]))
            assert np.all(part[2][:, i, ~span] == ocean._OPEN)
        assert np.sum(meets.any(axis=1)) >= 20
        assert np.sum(~meets.any(axis=1)) >= 5


@pytest.mark.parametrize("name", list(PROFILES))
def test_tables_without_running_sums_are_the_same_tables(name: str) -> None:
    """A speed offset shared by few depth pairs gets no running sums: its tables come from the
    exact path sums of the same grid rays (``ocean._exact_tables``), equal to rounding."""
    profile = PROFILES[name]
    w, (_, _, _, off), z_lo, z_hi = _rays(profile, 40, seed=23)
    off = np.full(z_lo.size, 0.8)
    c_star = np.asarray(ocean._max_speed(profile, z_lo, z_hi, off))
    pairs = ocean._Pairs(z_lo, z_hi, off, c_star, np.arange(z_lo.size) % 2 == 0)
    far = np.full(z_lo.size, np.inf)
    fresh = ocean.SoundSpeedProfile(depth=profile.depth, speed=profile.speed,
                                    bottom_depth=profile.bottom_depth)  # fmt: skip
    grid = ocean._grid_entries(fresh, w, pairs, far)  # 40 pairs: running sums
    assert next(iter(grid.grids.values())).sums
    exact = ocean._grid_entries(ocean.SoundSpeedProfile(
        depth=profile.depth, speed=profile.speed, bottom_depth=profile.bottom_depth),
        w, ocean._Pairs(z_lo[:5], z_hi[:5], off[:5], c_star[:5], pairs.source_above[:5]),
        far[:5])  # fmt: skip
    assert not exact.grids  # no running sums for 5 pairs
    G = exact.phi.shape[1]
    assert_array_equal(exact.kinds, grid.kinds[:, :5, :G])
    assert_array_equal(exact.cut, grid.cut[:5, :G])
    for part in range(3):
        for a, b in ((exact.X3, grid.X3), (exact.D3, grid.D3)):
            _close(a[part].reshape(-1), b[part, :5, :G].reshape(-1))


@pytest.mark.parametrize("name", list(PROFILES))
def test_pairs_with_their_own_offsets_are_tabulated_together(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A Monte Carlo draws a speed offset per fix: 30 pairs with 30 offsets get the tables each
    would get alone (its own grid of rays, exact sums), in one evaluation of the path sums
    (a loop over the offsets took 3/4 of a ray-traced error budget)."""
    profile = PROFILES[name]
    w, _, z_lo, z_hi = _rays(profile, 30, seed=31)
    off = np.random.default_rng(31).normal(0.0, 2.0, z_lo.size)
    c_star = np.asarray(ocean._max_speed(profile, z_lo, z_hi, off))
    pairs = ocean._Pairs(z_lo, z_hi, off, c_star, np.arange(z_lo.size) % 3 == 0)
    far = np.full(z_lo.size, np.inf)
    calls = []
    bounds = ocean._kernels.ray_bounds
    monkeypatch.setattr(ocean._kernels, "ray_bounds",
                        lambda *a, **k: calls.append(1) or bounds(*a, **k))  # fmt: skip
    together = ocean._grid_entries(profile, w, pairs, far)
    assert len(calls) == 1
    monkeypatch.setattr(ocean._kernels, "ray_bounds", bounds)
    for i in range(z_lo.size):
        one = ocean._Pairs(z_lo[i : i + 1], z_hi[i : i + 1], off[i : i + 1], c_star[i : i + 1],
                           pairs.source_above[i : i + 1])  # fmt: skip
        alone = ocean._grid_entries(profile, w, one, far[:1])
        G = alone.phi.shape[1]
        assert np.all(np.isnan(together.phi[i, G:]))
        assert_array_equal(together.phi[i, :G], alone.phi[0])
        assert_array_equal(together.cut[i, :G], alone.cut[0])
        assert_array_equal(together.kinds[:, i, :G], alone.kinds[:, 0])
        assert_array_equal(together.X3[:, i, :G], alone.X3[:, 0])
        assert_array_equal(together.D3[:, i, :G], alone.D3[:, 0])


def test_may_lead_keeps_every_query_whose_earliest_ray_is_not_direct() -> None:
    """``usblkit._kernels.lead_cells`` (behind first_arrival) against the whole search: every
    query whose earliest eigenray turned or reflected is kept (the steep gradient across the
    range where its turned ray overtakes the direct one; random pairs on Munk), and on Munk
    most of those whose earliest is the direct ray are settled."""
    steep = ocean.SoundSpeedProfile(depth=[2.0, 100.0, 130.0, 1000.0],
                                    speed=[1500.0, 1500.2, 1540.0, 1541.0])  # fmt: skip
    rng = np.random.default_rng(29)
    X = np.r_[np.linspace(1445.7, 1445.9, 21), np.linspace(1000.0, 1600.0, 41)]
    cases = [(steep, np.full(X.size, 10.0), np.full(X.size, 60.0), X),
             (PROFILES["munk-500-layers"], *rng.uniform(0.0, 2000.0, (2, 150)),
              rng.uniform(0.0, 5000.0, 150))]  # fmt: skip
    for profile, zs, zr, X in cases:
        rays = ocean.eigenrays(profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
        direct = ocean.eigenray(profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
        pairs, inverse = ocean._pairs_of(profile, zs, zr, np.zeros(X.size))
        t_first = np.where(np.isnan(direct.travel_time), np.inf, direct.travel_time)
        whole_line = (np.full(X.size, -np.inf), np.full(X.size, np.inf))
        keep, whole, _, _ = ocean._may_lead(profile, ocean._water(profile), ocean._families(4),
                                            pairs, (inverse, X, t_first, *whole_line))  # fmt: skip
        later = rays.direct[:, 0]  # the direct ray is the earliest
        assert np.sum(~later) >= 5
        assert np.all(keep[~later] | whole[~later])
    assert np.sum(~keep[later]) >= 0.5 * np.sum(later)  # Munk: most are settled


@pytest.mark.parametrize("name", ["steep-no-surface", "duct", "munk-500-layers"])
def test_lead_cells_hold_the_first_arrival_of_a_dense_fan(name: str) -> None:
    """The cells ``usblkit._kernels.lead_cells`` keeps (bounds of the time of a root in each
    table cell, from its ends' times and ray parameters; the smallest upper bound of a
    bracketed root caps them) against brute-force eigenrays of a dense fan
    (tests/oracles/ray_fan.py): where a turned or reflected ray of the fan comes before the
    direct one (or the direct ray is shadowed), the table cell holding the earliest is kept;
    where the query is not kept no ray of the fan comes first; the same with the tables made
    only in the windows of ray parameters ``ocean._direct_window`` leaves. An upper bound
    taken from the wrong end, or the concave and convex cases swapped, drops the first
    arrival here."""
    profile = PROFILES[name]
    w = ocean._water(profile)
    rng = np.random.default_rng(5)
    top, bottom = float(w.z[0]), float(w.z[-1])
    n = 36
    zs = rng.uniform(top, top + 0.4 * (bottom - top), n)
    zr = rng.uniform(top, bottom, n)
    X = rng.uniform(0.0, 2.5 * (bottom - top), n)
    if name == "steep-no-surface":  # across the range where the turned ray overtakes
        zs[::2], zr[::2], X[::2] = 10.0, 60.0, np.linspace(1440.0, 1600.0, n // 2)
    if name == "duct":  # the direct ray's shadow beyond ~2568 m, a duct's turned rays
        zs[::2], zr[::2], X[::2] = 5.0, 40.0, np.linspace(2000.0, 4000.0, n // 2)
    direct = ocean.eigenray(profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
    pairs, inverse = ocean._pairs_of(profile, zs, zr, np.zeros(n))
    t_first = np.where(np.isnan(direct.travel_time), np.inf, direct.travel_time)
    profile._ray_grids.clear()
    grid = ocean._grid_of(profile._ray_grids, w, 0.0, ocean._GRID_MIN_PAIRS)  # running sums
    assert grid.sums
    _, xi_lo, xi_hi = ocean._direct_window(w, direct, np.minimum(zs, zr), np.maximum(zs, zr), X)
    whole_line = (np.full(n, -np.inf), np.full(n, np.inf))
    fans = [ray_fan.fan_rays(profile, float(zs[q]), float(zr[q]), float(X[q])) for q in range(n)]
    for window in (whole_line, (xi_lo, xi_hi)):
        _check_lead_cells(profile, fans, (X, t_first, *window), pairs, inverse)


def _check_lead_cells(
    profile: ocean.SoundSpeedProfile,
    fans: list[ray_fan.FanRays],
    queries: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    pairs: ocean._Pairs,
    inverse: np.ndarray,
) -> None:
    """The cells ``ocean._may_lead`` keeps (queries: X, t_first, window) hold the dense fan's
    first arrival."""
    X, t_first, xi_lo, xi_hi = queries
    which = (inverse, X, t_first, xi_lo, xi_hi)
    keep, whole, cells, ent = ocean._may_lead(profile, ocean._water(profile), ocean._families(4),
                                              pairs, which)  # fmt: skip
    assert not np.any(whole)
    first = 0
    for q, fan in enumerate(fans):
        if fan.time.size == 0 or np.min(fan.time) >= t_first[q] * (1.0 - 1e-12):
            continue
        first += 1
        assert keep[q], q
        k = int(np.argmin(fan.time))
        p = inverse[q]
        phi = ent.phi[p]
        j = int(np.searchsorted(phi[np.isfinite(phi)], fan.phi[k], side="right")) - 1
        mine = cells[:, cells[0] == q]
        assert np.any((mine[1] == fan.family[k]) & (mine[2] == j)), (q, fan.family[k], j, mine)
    assert first >= 4
