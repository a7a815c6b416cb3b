"""Every eigenray and the first arrival (usblkit.ocean.eigenrays / first_arrival).

Oracle: tests/oracles/rays_ode.py, the arc-length ray equations integrated by scipy's DOP853
layer by layer with the surface and bottom as mirrors, eigenrays found by a launch-angle scan
and Brent's method (no closed form and no root search of usblkit). The issue's targets are
2 µs in time and 2e-4° in angle; the closed forms meet the oracle to ~1e-12, so the tests ask
for 1e-9 s and 1e-8 rad (still far above the oracle's own error).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from tests.oracles import ray_fan, rays_ode

from usblkit import ocean
from usblkit.ocean import RayStatus, SoundSpeedProfile

# an SBE 9-like cast: a mixed layer (a surface duct, +0.9 m/s over 0-55 m) over a thermocline
DUCT = SoundSpeedProfile(
    depth=[0.0, 55.0, 60.0, 100.0, 300.0, 1000.0],
    speed=[1541.34, 1542.24, 1538.0, 1533.0, 1510.0, 1482.0],
)
# a steep gradient below a near-isovelocity layer, the table from 2 m (no surface)
STEEP = SoundSpeedProfile(depth=[2.0, 100.0, 130.0, 1000.0], speed=[1500.0, 1500.2, 1540.0, 1541.0])
T_TOL, A_TOL = 1e-9, 1e-8


def _oracle(profile: SoundSpeedProfile, zs: float, zr: float, X: float, **kw: object) -> list:
    return rays_ode.eigenrays(
        profile.depth, profile.speed, source_depth=zs, receiver_depth=zr, distance=X,
        bottom=profile.bottom_depth, **kw,  # type: ignore[arg-type]
    )  # fmt: skip


def _same_rays(rays: ocean.Eigenrays, oracle: list, i: tuple[int, ...] = ()) -> None:
    n = int(rays.count[i]) if i else int(rays.count)
    assert n == len(oracle), (rays.travel_time[i], [o.time for o in oracle])
    for k, o in enumerate(oracle):
        assert_allclose(rays.travel_time[(*i, k)], o.time, atol=T_TOL, rtol=0)
        assert_allclose(rays.launch_angle[(*i, k)], o.launch_angle, atol=A_TOL, rtol=0)
        assert_allclose(rays.arrival_angle[(*i, k)], o.arrival_angle, atol=A_TOL, rtol=0)
        turns = sum(e in "UL" for e in o.events)
        assert rays.turning_points[(*i, k)] == turns
        assert rays.surface_reflections[(*i, k)] == o.events.count("S")
        assert rays.bottom_reflections[(*i, k)] == o.events.count("B")
        if "L" in o.events:
            lower = [d for d, e in zip(o.turning_depths, [e for e in o.events if e in "UL"],
                                       strict=True) if e == "L"]  # fmt: skip
            assert_allclose(rays.lower_turning_depth[(*i, k)], lower[0], atol=1e-6)


def test_surface_duct_turned_first_arrival_where_the_direct_ray_is_shadowed() -> None:
    """Array at 5 m, AUV at 40 m: beyond the direct ray's shadow edge (~2568 m here) the
    first arrival has one turning point below the AUV (the duct's refracted ray)."""
    X = 3305.0
    assert ocean.eigenray(DUCT, source_depth=5.0, receiver_depth=40.0,
                          horizontal_distance=X).status == RayStatus.SHADOW  # fmt: skip
    rays = ocean.eigenrays(DUCT, source_depth=5.0, receiver_depth=40.0, horizontal_distance=X)
    _same_rays(rays, _oracle(DUCT, 5.0, 40.0, X, angles=np.radians(np.linspace(-8, 8, 321))))
    first = ocean.first_arrival(DUCT, source_depth=5.0, receiver_depth=40.0,
                                horizontal_distance=X)  # fmt: skip
    assert first.status == RayStatus.OK
    assert first.turning_points == 1
    assert first.reflections == 0
    assert first.launch_angle > 0.0 > first.arrival_angle  # down, turns, arrives going up
    assert_allclose(first.travel_time, rays.travel_time[0], rtol=0)


@pytest.mark.slow  # the oracle's grazing rays need short ODE steps (~90 s)
def test_steep_gradient_three_eigenrays_turned_one_first_by_milliseconds() -> None:
    X = 1560.0
    rays = ocean.eigenrays(STEEP, source_depth=10.0, receiver_depth=60.0, horizontal_distance=X)
    # the scan refined just above the critical angle arccos(c(10 m)/c(130 m)) = 13.0846°,
    # where the rays that graze the fast water turn (a narrow fan of launch angles)
    crit = math.degrees(math.acos(float(STEEP.speed_at(10.0)) / 1540.0))
    grid = np.r_[np.linspace(-16, 16, 321), crit + np.logspace(-8, -1, 141)]
    oracle = _oracle(STEEP, 10.0, 60.0, X, angles=np.radians(np.sort(grid)))
    _same_rays(rays, oracle)
    assert rays.count == 3
    assert not rays.direct[0]
    assert rays.turning_points[0] == 1
    lead = float(rays.travel_time[rays.direct][0] - rays.travel_time[0])
    assert 1e-3 < lead < 3e-3  # the detector's lock is ~2 ms before the direct ray
    direct = ocean.eigenray(STEEP, source_depth=10.0, receiver_depth=60.0, horizontal_distance=X)
    assert_allclose(rays.travel_time[rays.direct], direct.travel_time, rtol=0)


@pytest.mark.slow
def test_shadow_edge_and_two_near_equal_arrivals() -> None:
    """Either side of the direct ray's shadow edge, and near the caustic of the turned family
    of MIXED-like water where two turned rays arrive within microseconds."""
    edge = 2568.1
    for X in (edge - 2.0, edge + 2.0):
        rays = ocean.eigenrays(DUCT, source_depth=5.0, receiver_depth=40.0, horizontal_distance=X)
        _same_rays(rays, _oracle(DUCT, 5.0, 40.0, X, angles=np.radians(
            np.r_[np.linspace(-8, 1.4, 95), np.linspace(1.4, 1.8, 401), np.linspace(1.8, 8, 63)]
        )))  # fmt: skip
    # the turned family of the steep gradient has a minimum distance (a caustic): just above
    # it two turned rays with nearly the same time
    water = SoundSpeedProfile(depth=[0.0, 100.0, 200.0, 1000.0], speed=[1500.0, 1500.5, 1530.0,
                                                                        1530.0])  # fmt: skip
    X = np.linspace(1800.0, 2100.0, 61)
    rays = ocean.eigenrays(water, source_depth=30.0, receiver_depth=80.0, horizontal_distance=X,
                           max_events=1)  # fmt: skip
    turned = np.sum(rays.turning_points == 1, axis=-1)
    j = int(np.argmax(turned == 2))  # the first distance past the caustic
    assert j > 0
    assert turned[j - 1] == 0
    lo = float(X[j - 1])
    fine = np.linspace(lo, float(X[j]), 41)
    r2 = ocean.eigenrays(water, source_depth=30.0, receiver_depth=80.0, horizontal_distance=fine,
                         max_events=1)  # fmt: skip
    k = int(np.argmax(np.sum(r2.turning_points == 1, axis=-1) == 2))
    t = r2.travel_time[k][r2.turning_points[k] == 1]
    assert abs(t[1] - t[0]) < 5e-6  # near-equal arrivals
    oracle = _oracle(water, 30.0, 80.0, float(fine[k]), max_events=1,
                     angles=np.radians(np.linspace(-14.0, 14.0, 1401)))  # fmt: skip
    _same_rays(ocean.eigenrays(water, source_depth=30.0, receiver_depth=80.0,
                               horizontal_distance=fine[k], max_events=1), oracle)  # fmt: skip


def test_bottom_reflections_and_isovelocity_images() -> None:
    c, zs, zr, D = 1500.0, 20.0, 70.0, 100.0
    iso = SoundSpeedProfile.isovelocity(c, max_depth=500.0).with_bottom(D)
    X = np.array([50.0, 300.0, 1200.0])
    rays = ocean.eigenrays(iso, source_depth=zs, receiver_depth=zr, horizontal_distance=X,
                           max_events=2)  # fmt: skip
    # images: direct, surface (zs + zr), bottom (2D - zs - zr), surface-bottom pairs
    images = np.sort(np.stack([np.hypot(X, zr - zs), np.hypot(X, zs + zr),
                               np.hypot(X, 2 * D - zs - zr), np.hypot(X, 2 * D - zr + zs),
                               np.hypot(X, 2 * D + zr - zs)], axis=-1), axis=-1) / c  # fmt: skip
    assert np.all(rays.count == 5)
    assert_allclose(rays.travel_time, images, rtol=1e-12)  # Newton stops at 1e-12 in x
    first = ocean.first_arrival(iso, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
    direct = ocean.eigenray(iso, source_depth=zs, receiver_depth=zr, horizontal_distance=X)
    for name in ("travel_time", "launch_angle", "arrival_angle", "ray_parameter"):
        assert np.array_equal(getattr(first, name), getattr(direct, name))  # bit for bit
    duct = DUCT.with_bottom(200.0)
    X1 = 1500.0
    _same_rays(ocean.eigenrays(duct, source_depth=5.0, receiver_depth=150.0,
                               horizontal_distance=X1, max_events=2),
               _oracle(duct, 5.0, 150.0, X1, max_events=2,
                       angles=np.radians(np.linspace(-40, 40, 321))))  # fmt: skip


def test_batches_equal_single_calls_and_offsets_equal_shifted_profiles() -> None:
    X = np.array([1500.0, 2600.0, 3305.0, 4000.0])
    zr = np.array([30.0, 40.0, 40.0, 45.0])
    off = np.array([0.0, 0.5, -1.0, 2.0])
    batch = ocean.eigenrays(DUCT, source_depth=5.0, receiver_depth=zr, horizontal_distance=X,
                            speed_offset=off)  # fmt: skip
    for k in range(X.size):
        one = ocean.eigenrays(DUCT.shifted(off[k]), source_depth=5.0, receiver_depth=zr[k],
                              horizontal_distance=X[k])  # fmt: skip
        n = int(one.count)
        assert batch.count[k] == n
        assert_allclose(batch.travel_time[k, :n], one.travel_time[:n], rtol=1e-12)
        assert_allclose(batch.launch_angle[k, :n], one.launch_angle[:n], rtol=1e-9, atol=1e-12)


def test_first_arrival_derivatives_by_finite_differences() -> None:
    """The turned first arrival through eigenray_derivatives (the USBL model's Jacobian)."""
    base = {"source_depth": 5.0, "receiver_depth": 40.0, "horizontal_distance": 3305.0}

    def at(**kw: float) -> ocean.Eigenray:
        args = {**base, **kw}
        off = args.pop("off", 0.0)
        return ocean.first_arrival(DUCT, speed_offset=off, **args)

    ray = at()
    assert ray.turning_points == 1
    d = ocean.eigenray_derivatives(DUCT, ray)
    for name, key, h in (
        ("distance", "horizontal_distance", 0.5),
        ("receiver_depth", "receiver_depth", 1e-3),
        ("source_depth", "source_depth", 1e-3),
        ("speed_offset", "off", 1e-3),
    ):
        up, dn = at(**{key: base.get(key, 0.0) + h}), at(**{key: base.get(key, 0.0) - h})
        assert up.turning_points == dn.turning_points == 1
        assert_allclose(
            getattr(d, "launch_angle_" + name),
            (up.launch_angle - dn.launch_angle) / (2 * h),
            rtol=2e-4,
        )
        assert_allclose(getattr(d, "travel_time_" + name),
                        (up.travel_time - dn.travel_time) / (2 * h), rtol=2e-5)  # fmt: skip


def test_inverse_follows_the_turned_first_arrival() -> None:
    X = np.array([2600.0, 3305.0, 4000.0])
    first = ocean.first_arrival(DUCT, source_depth=5.0, receiver_depth=40.0, horizontal_distance=X)
    assert np.all(first.status == RayStatus.OK)
    end = ocean.ray_endpoint_at_time(DUCT, source_depth=5.0, launch_angle=first.launch_angle,
                                     travel_time=first.travel_time)  # fmt: skip
    assert_allclose(end.depth, 40.0, atol=1e-6)
    assert_allclose(end.horizontal_distance, X, atol=1e-6)
    stop = ocean.ray_endpoint_at_time(DUCT.with_arrival("direct"), source_depth=5.0,
                                      launch_angle=first.launch_angle,
                                      travel_time=first.travel_time)  # fmt: skip
    assert np.all(stop.status == RayStatus.TURNED)
    # followed through many turning points and reflections, against the ODE
    th, T = math.radians(1.2), 6.0
    end = ocean.ray_endpoint_at_time(DUCT, source_depth=5.0, launch_angle=th, travel_time=T)
    ode = rays_ode.shoot(DUCT.depth, DUCT.speed, source_depth=5.0, launch_angle=th,
                         distance=float(end.horizontal_distance), max_events=50)  # fmt: skip
    assert ode is not None
    assert len(ode.events) >= 4
    assert_allclose(ode.depth, end.depth, atol=1e-6)
    assert_allclose(ode.time, T, atol=T_TOL)


def test_arrival_registry_and_bad_input() -> None:
    assert ocean.arrival(DUCT, source_depth=5.0, receiver_depth=40.0,
                         horizontal_distance=3305.0).status == RayStatus.OK  # fmt: skip
    assert ocean.arrival(DUCT.with_arrival("direct"), source_depth=5.0, receiver_depth=40.0,
                         horizontal_distance=3305.0).status == RayStatus.SHADOW  # fmt: skip
    with pytest.raises(ValueError, match="arrival must be one of 'first', 'direct'; got 'x'"):
        DUCT.with_arrival("x")
    with pytest.raises(ValueError, match=r"bottom_depth must be in \(0, 1000\] m; got 2000"):
        DUCT.with_bottom(2000.0)
    with pytest.raises(ValueError, match="max_events must be in"):
        ocean.eigenrays(DUCT, source_depth=5.0, receiver_depth=40.0, horizontal_distance=1.0,
                        max_events=50)  # fmt: skip
    with pytest.raises(ValueError, match="receiver_depth must be in"):
        ocean.eigenrays(DUCT.with_bottom(100.0), source_depth=5.0, receiver_depth=150.0,
                        horizontal_distance=1.0)  # fmt: skip


def test_a_registered_arrival_reaches_the_scenario_and_the_usbl_model() -> None:
    from usblkit import usbl
    from usblkit.scenario import load_scenario
    from usblkit.vocab import ARRIVALS, Arrival

    calls: list[int] = []

    def last(profile: SoundSpeedProfile, **kw: object) -> ocean.Eigenray:
        calls.append(1)
        rays = ocean.eigenrays(profile, **kw)  # type: ignore[arg-type]
        return rays.arrival(int(rays.count.max()) - 1)  # the latest (one input here)

    with ARRIVALS.added("latest", Arrival(last, follows_turns=True), description="the latest"):
        sc = load_scenario("paper").with_overrides({"environment.arrival": "latest"})
        water = sc.sound_speed_profile()
        assert water.arrival == "latest"
        m = usbl.sea_measurements([0.0, 0.0, 0.0], [[300.0, 0.0, 40.0]], array=sc.array(),
                                  profile=DUCT.with_arrival("latest"))  # fmt: skip
        assert calls
        late = ocean.eigenrays(DUCT, source_depth=0.0, receiver_depth=40.0,
                               horizontal_distance=300.0)  # fmt: skip
        assert_allclose(m.travel_time[0], late.travel_time[int(late.count) - 1], rtol=1e-12)
    with pytest.raises(ValueError, match=r"\[environment\].arrival = 'latest' is invalid"):
        load_scenario("paper").with_overrides({"environment.arrival": "latest"})


_MUNK_Z = np.linspace(0.0, 5000.0, 501)
_MUNK = SoundSpeedProfile(depth=_MUNK_Z, speed=ocean.munk_speed(_MUNK_Z))


def _same_record(got: ocean.Eigenray, ref: ocean.Eigenray) -> None:
    """Every field of two Eigenray records: floats to 1e-12 (a batch against single calls,
    :func:`ocean.arrival`), integers and the record's kind (direct or not) equal."""
    for f in ("source_depth", "receiver_depth", "horizontal_distance", "ray_parameter",
              "travel_time", "launch_angle", "arrival_angle", "distance_slope",
              "reference_speed", "reference_sine", "speed_offset", "distance_offset_slope",
              "time_offset_slope"):  # fmt: skip
        a, b = getattr(got, f), getattr(ref, f)
        assert (a is None) == (b is None), f
        if a is not None:
            assert_allclose(a, b, rtol=1e-12, atol=1e-300, err_msg=f)
    for f in ("status", "launch_sign", "arrival_sign", "turning_points", "reflections"):
        a, b = getattr(got, f), getattr(ref, f)
        assert (a is None) == (b is None), f
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=f)


def _random_queries(profile: SoundSpeedProfile, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """Source depths in the upper 40 % of the water, receiver depths anywhere, distances up
    to 2.5 depths (a twentieth of that for some), speed offsets on half: zs, zr, X, offset."""
    rng = np.random.default_rng(seed)
    top = float(profile.depth[0])
    bottom = float(profile.bottom_depth or profile.depth[-1])
    zs = rng.uniform(top, min(bottom, top + 0.4 * (bottom - top)), n)
    zr = rng.uniform(top, bottom, n)
    zr = np.where(zr == zs, zr + 1.0, zr)
    X = rng.uniform(0.0, 2.5 * (bottom - top), n) * rng.choice([0.05, 1.0], n)
    off = np.where(rng.random(n) < 0.5, 0.0, rng.normal(0.0, 1.5, n))
    return zs, zr, X, off


@pytest.mark.parametrize(
    ("profile", "mixed"),
    [(_MUNK, True), (_MUNK.with_bottom(3210.0), True), (DUCT, True),
     (DUCT.with_bottom(200.0), False), (STEEP, True)],
    ids=["munk-500", "munk-bottom", "duct", "duct-bottom", "steep"],
)  # fmt: skip
def test_first_arrival_is_the_earliest_of_every_eigenray(
    profile: SoundSpeedProfile, mixed: bool
) -> None:
    """first_arrival against the whole search's earliest ray (eigenrays(...).arrival(0)) on
    random geometry with and without speed offsets, where the direct ray is first, where a
    turned or reflected one is, and in the direct ray's shadow; and single calls."""
    n = 120
    zs, zr, X, off = _random_queries(profile, n, 7)
    args = {"source_depth": zs, "receiver_depth": zr, "horizontal_distance": X,
            "speed_offset": off}  # fmt: skip
    ref = ocean.eigenrays(profile, **args).arrival(0)
    got = ocean.first_arrival(profile, **args)
    _same_record(got, ref)
    # the batch holds earliest rays that turned or reflected (a record with their counts)
    assert (ref.turning_points is not None) == mixed
    for k in range(0, n, 17):
        one = {key: v[k] for key, v in args.items()}
        ref_one = ocean.eigenrays(profile, **one).arrival(0)
        _same_record(ocean.first_arrival(profile, **one), ref_one)


def test_first_arrival_where_a_turned_ray_overtakes_the_direct_one() -> None:
    """Across the range where the steep gradient's turned ray overtakes the direct ray
    (leads from zero to microseconds and to milliseconds): the earliest ray of the whole
    search, so a bound that dropped a turned ray leading by a hair would fail here."""
    X = np.r_[np.linspace(1445.7, 1445.9, 41), np.linspace(1440.0, 1600.0, 33)]
    args = {"source_depth": 10.0, "receiver_depth": 60.0, "horizontal_distance": X}
    ref = ocean.eigenrays(STEEP, **args)
    assert 0 < np.sum(~ref.direct[:, 0]) < X.size
    lead = np.nanmin(np.where(ref.direct, ref.travel_time, np.nan), axis=-1) - ref.travel_time[:, 0]
    assert np.min(lead[lead > 0.0]) < 1e-7  # a turned ray first by less than 0.1 µs
    _same_record(ocean.first_arrival(STEEP, **args), ref.arrival(0))


@pytest.mark.parametrize(
    "profile", [_MUNK, _MUNK.with_bottom(3210.0), DUCT, DUCT.with_bottom(200.0), STEEP],
    ids=["munk-500", "munk-bottom", "duct", "duct-bottom", "steep"],
)  # fmt: skip
def test_the_direct_rays_bound_on_the_other_rays_holds_on_a_dense_fan(
    profile: SoundSpeedProfile,
) -> None:
    """``ocean._bound_window``'s lower bound (the bound on every turned or reflected ray's time that
    lets first_arrival skip their search) against brute-force eigenrays of a dense fan
    (tests/oracles/ray_fan.py) on random geometry and, in the steep gradient, where its turned
    ray overtakes the direct one (the concave-branch bound taken where a part can turn fails
    there); the bound settles most random Munk pairs. Where it does not, every ray of the fan
    earlier than the direct one (by the certificate's margin) has its ray parameter inside the
    window ``ocean._direct_window`` gives (the tables are made only there): a window that
    dropped the last unsettled part of [s, xi_d] misses the steep gradient's turned ray."""
    n = 24
    zs, zr, X, off = _random_queries(profile, n, 11)
    if profile is STEEP:  # across the overtaking range
        k = np.arange(n) % 2 == 0
        zs, zr, off = np.where(k, 10.0, zs), np.where(k, 60.0, zr), np.where(k, 0.0, off)
        X = np.where(k, np.linspace(1440.0, 1600.0, n), X)
    direct = ocean.eigenray(profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X,
                            speed_offset=off)  # fmt: skip
    bound = ocean._bound_window(ocean._water(profile), direct, np.minimum(zs, zr),
                                np.maximum(zs, zr), X)[0]  # fmt: skip
    settled, xi_lo, xi_hi = ocean._direct_window(
        ocean._water(profile), direct, np.minimum(zs, zr), np.maximum(zs, zr), X
    )
    ok = direct.status == RayStatus.OK
    assert np.all(np.isnan(bound[~ok]))
    assert np.all((xi_lo[~ok] == -np.inf) & (xi_hi[~ok] == np.inf))
    tight = inside = 0
    for q in np.flatnonzero(ok):
        fan = ray_fan.fan_rays(profile, float(zs[q]), float(zr[q]), float(X[q]), float(off[q]))
        t = fan.time
        if t.size:
            assert np.min(t) >= bound[q] - 1e-12 * np.min(t), (q, np.min(t), bound[q])
            tight += np.min(t) < direct.travel_time[q]
            early = t <= direct.travel_time[q] * (1.0 + 1e-9) + 1e-12
            assert not (settled[q] and np.any(early)), q
            xi = np.cos(fan.phi[early]) / fan.c_star
            assert np.all((xi >= xi_lo[q]) & (xi <= xi_hi[q])), (q, xi, xi_lo[q], xi_hi[q])
            narrowed = np.isfinite(xi_lo[q]) or xi_hi[q] < direct.ray_parameter[q]
            inside += int(np.sum(early)) * narrowed
    if profile is STEEP:
        assert tight >= 3  # turned rays first: the bound must stay below them
        assert inside >= 3  # ... and inside windows that the parts narrowed
    if profile is _MUNK:
        settled = bound[ok] > direct.travel_time[ok] * (1.0 + 1e-9) + 1e-12
        assert np.mean(settled) >= 0.6


def test_no_eigenray_grazes_a_local_maximum_of_the_speed() -> None:
    """In the duct (fastest node at 55 m, inside the water) a ray horizontal exactly at that
    speed grazes the maximum and x jumps beside it: the search once solved a spurious
    eigenray at the jump, 87 ms before the true first arrival (the ODE oracle and the fan
    find three rays here: two turned below 55 m, one surface-reflected)."""
    zs, zr, X, off = 125.81085068954336, 239.0701945341359, 2443.9721033556257, 0.028386263209758282
    rays = ocean.eigenrays(DUCT, source_depth=zs, receiver_depth=zr, horizontal_distance=X,
                           speed_offset=off)  # fmt: skip
    fan = np.sort(ray_fan.fan_rays(DUCT, zs, zr, X, off).time)
    assert int(rays.count) == fan.size == 3
    assert_allclose(rays.travel_time, fan, atol=T_TOL, rtol=0)
    first = ocean.first_arrival(DUCT, source_depth=zs, receiver_depth=zr, horizontal_distance=X,
                                speed_offset=off)  # fmt: skip
    assert_allclose(first.travel_time, fan[0], atol=T_TOL, rtol=0)
