"""Tests of usblkit.ocean and usblkit.profiles.

Oracles: quadrature of x(xi) = int xi c / sqrt(1 - xi² c²) dz and t(xi) = int dz / (c s)
layer by layer (scipy.integrate.quad), the arc-length ray equations integrated with
scipy.integrate.solve_ivp (DOP853, restarted at every node where dc/dz jumps), circle geometry
in one linear layer, the straight line in isovelocity water, finite differences for the
derivatives, and gsw called directly for the CTD path.
"""

from __future__ import annotations

import math

import gsw
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad, solve_ivp

from usblkit import ocean
from usblkit.ocean import RayStatus, SoundSpeedProfile
from usblkit.profiles import load_profile, parse_ctd_csv, parse_profile_csv

MUNK50 = SoundSpeedProfile(
    depth=np.linspace(0.0, 1500.0, 51), speed=ocean.munk_speed(np.linspace(0.0, 1500.0, 51))
)
# gradients of both signs and an isovelocity layer (1480 m/s from 100 to 200 m)
MIXED = SoundSpeedProfile(
    depth=[0.0, 40.0, 100.0, 200.0, 450.0, 900.0],
    speed=[1500.0, 1510.0, 1480.0, 1480.0, 1470.0, 1490.0],
)


def _p(xi: object) -> ocean._Param:
    """A ray given by its Snell invariant xi [s/m] (reference speed 1400 m/s, below any c)."""
    return ocean._Param.from_xi(np.asarray(xi, dtype=float), np.asarray(1400.0))


# -- profiles ------------------------------------------------------------------------------


def test_profile_validation_messages() -> None:
    with pytest.raises(ValueError, match="strictly increasing; got 10 m followed by 10 m"):
        SoundSpeedProfile(depth=[0.0, 10.0, 10.0], speed=[1500.0] * 3)
    with pytest.raises(ValueError, match=r"profile speed must be in \(0, 10000\] m/s; got -1"):
        SoundSpeedProfile(depth=[0.0, 10.0], speed=[1500.0, -1.0])
    with pytest.raises(ValueError, match="same length"):
        SoundSpeedProfile(depth=[0.0, 10.0], speed=[1500.0])
    with pytest.raises(ValueError, match="at least 2"):
        SoundSpeedProfile(depth=[0.0], speed=[1500.0])
    with pytest.raises(ValueError, match="profile speed must be finite"):
        SoundSpeedProfile(depth=[0.0, 1.0], speed=[1500.0, np.nan])
    with pytest.raises(ValueError, match=r"depth must be in \[0, 1500\] m; got 2000"):
        MUNK50.speed_at(2000.0)
    with pytest.raises(ValueError, match="receiver_depth must be in"):
        ocean.eigenray(MUNK50, source_depth=0.0, receiver_depth=1600.0, horizontal_distance=1.0)
    p = SoundSpeedProfile(depth=[0.0, 10.0], speed=[1500.0, 1490.0])
    with pytest.raises(ValueError, match="read-only"):
        p.depth[0] = 1.0


def test_munk_hand_values() -> None:
    # eta(0) = -2: c = 1500 (1 + 0.00737 (-3 + e²)); on the axis eta = 0: c = 1500 exactly
    assert_allclose(ocean.munk_speed(0.0), 1500.0 * (1 + 0.00737 * (-3 + math.e**2)), rtol=1e-15)
    assert ocean.munk_speed(1300.0) == 1500.0
    p = SoundSpeedProfile.munk()
    assert p.depth[0] == 0.0
    assert p.depth[-1] == 5000.0
    assert p.n_layers == 500
    assert_allclose(p.speed_at(1300.0), 1500.0, rtol=1e-15)
    assert np.argmin(p.speed) == 130  # the sound axis
    iso = SoundSpeedProfile.isovelocity(1500.0)
    assert_allclose(iso.speed_at([0.0, 5000.0]), 1500.0, rtol=0)
    assert_allclose(MIXED.gradient, [0.25, -0.5, 0.0, -0.04, 20 / 450], rtol=1e-14)


def test_from_ctd_is_teos10_through_gsw() -> None:
    p = np.array([0.0, 10.0, 50.0, 100.0])
    t = np.array([15.0, 14.0, 10.0, 8.0])
    sp = np.array([35.0, 35.0, 35.1, 35.2])
    prof = SoundSpeedProfile.from_ctd(
        pressure=p, temperature=t, practical_salinity=sp, latitude=45.0, longitude=-10.0
    )
    sa = gsw.SA_from_SP(sp, p, -10.0, 45.0)
    c = gsw.sound_speed(sa, gsw.CT_from_t(sa, t, p), p)
    assert_allclose(prof.speed, c, rtol=1e-15)
    assert_allclose(prof.depth, -gsw.z_from_p(p, 45.0), rtol=1e-15, atol=0)
    # an independent anchor: 0 degC, S = 35, surface: 1449.1 m/s (Del Grosso / Chen-Millero)
    cold = SoundSpeedProfile.from_ctd(
        depth=[0.0, 1.0], temperature=[0.0, 0.0], practical_salinity=[35.0, 35.0],
        latitude=0.0, longitude=0.0,
    )  # fmt: skip
    assert_allclose(cold.speed[0], 1449.1, atol=0.3)
    # depths given instead of pressures; a cast starting at 2 m gets a surface node
    prof2 = SoundSpeedProfile.from_ctd(
        depth=[2.0, 20.0], temperature=[15.0, 12.0], practical_salinity=[35.0, 35.0],
        latitude=45.0, longitude=-10.0,
    )  # fmt: skip
    assert_allclose(prof2.depth, [0.0, 2.0, 20.0], rtol=1e-12)
    assert prof2.speed[0] == prof2.speed[1]
    with pytest.raises(ValueError, match="exactly one of pressure"):
        SoundSpeedProfile.from_ctd(
            temperature=[1.0], practical_salinity=[35.0], latitude=0.0, longitude=0.0
        )
    with pytest.raises(ValueError, match=r"temperature must be in \[-3, 40\] degC; got 55"):
        SoundSpeedProfile.from_ctd(
            pressure=[0.0, 5.0], temperature=[55.0, 1.0], practical_salinity=[35.0, 35.0],
            latitude=0.0, longitude=0.0,
        )  # fmt: skip


def test_csv_readers_and_named_profiles(tmp_path) -> None:  # type: ignore[no-untyped-def]
    table = "# a comment\ndepth_m,speed_m_s\n0,1500\n100,1490.5\n"
    prof = parse_profile_csv(table)
    assert_allclose(prof.depth, [0.0, 100.0]) and assert_allclose(prof.speed, [1500.0, 1490.5])
    with pytest.raises(ValueError, match="missing column 'speed_m_s'"):
        parse_profile_csv("depth_m,c\n0,1\n1,2\n")
    with pytest.raises(ValueError, match="column 'speed_m_s', data row 2: 'x' is not a number"):
        parse_profile_csv("depth_m,speed_m_s\n0,1500\n1,x\n")
    with pytest.raises(ValueError, match="strictly increasing"):
        parse_profile_csv("depth_m,speed_m_s\n5,1500\n1,1500\n")
    ctd = (
        "# latitude_deg: 59\n# longitude_deg: 20\n"
        "pressure_dbar,temperature_degC,practical_salinity\n0,10,7\n50,3,7.5\n"
    )
    c = parse_ctd_csv(ctd)
    sa = gsw.SA_from_SP([7.0, 7.5], [0.0, 50.0], 20.0, 59.0)
    ref = gsw.sound_speed(sa, gsw.CT_from_t(sa, [10.0, 3.0], [0.0, 50.0]), [0.0, 50.0])
    assert_allclose(c.speed, ref, rtol=1e-15)
    with pytest.raises(ValueError, match="latitude_deg"):
        parse_ctd_csv(ctd.replace("# latitude_deg: 59\n", ""))
    f = tmp_path / "t.csv"
    f.write_text(table)
    assert_allclose(load_profile(str(f)).speed, [1500.0, 1490.5])
    baltic = load_profile("baltic-ctd")
    assert baltic.depth[-1] == pytest.approx(100.03, abs=0.01)  # 101 dbar at 59 N
    assert 1425.0 < baltic.speed.min() < 1430.0
    assert 1455.0 < baltic.speed[0] < 1456.0
    assert load_profile("isovelocity-1480").speed[0] == 1480.0
    assert load_profile("munk").n_layers == 500
    with pytest.raises(ValueError, match="not a named profile"):
        load_profile("nowhere")


# -- layer closed forms against quadrature -------------------------------------------------


def _quad_x_t(profile: SoundSpeedProfile, xi: float, z0: float, z1: float) -> tuple[float, float]:
    """x and t by adaptive quadrature of Snell's-law integrands, one layer at a time."""
    nodes = np.concatenate([[z0], profile.depth[(profile.depth > z0) & (profile.depth < z1)], [z1]])

    def c(z: float) -> float:
        return float(np.interp(z, profile.depth, profile.speed))

    x = t = 0.0
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        x += quad(
            lambda z: xi * c(z) / math.sqrt(1 - (xi * c(z)) ** 2), a, b, epsabs=0, epsrel=1e-13
        )[0]
        t += quad(
            lambda z: 1 / (c(z) * math.sqrt(1 - (xi * c(z)) ** 2)), a, b, epsabs=0, epsrel=1e-13
        )[0]
    return x, t


@pytest.mark.parametrize("profile", [MUNK50, MIXED], ids=["munk50", "mixed"])
def test_layer_closed_forms_match_quadrature(profile: SoundSpeedProfile) -> None:
    z0, z1 = 3.0, 777.0
    cmax = float(np.max(profile.speed_at(np.linspace(z0, z1, 2001))))
    xis = np.array([0.0, 0.2, 0.6, 0.9, 0.99]) / cmax
    x, dx = ocean._distance_and_slope(profile, _p(xis), z0, z1)
    t = ocean._travel_time(profile, _p(xis), z0, z1)
    # the general (per-ray depths) path gives the same numbers
    xg, dxg = ocean._distance_and_slope(profile, _p(xis), np.full(5, z0), np.full(5, z1))
    tg = ocean._travel_time(profile, _p(xis), np.full(5, z0), np.full(5, z1))
    assert_allclose(xg, x, rtol=1e-13) and assert_allclose(tg, t, rtol=1e-13)
    assert_allclose(dxg, dx, rtol=1e-13)
    for k, xi in enumerate(xis):
        xq, tq = _quad_x_t(profile, float(xi), z0, z1)
        assert_allclose(x[k], xq, rtol=1e-9, atol=1e-9)
        assert_allclose(t[k], tq, rtol=1e-9)
        # dt/dxi = xi dx/dxi, and dx/dxi by central differences
        h = 1e-6 * (1.0 / cmax)
        xp, _ = ocean._distance_and_slope(profile, _p([xi + h]), z0, z1)
        xm, _ = ocean._distance_and_slope(profile, _p([max(xi - h, 0.0)]), z0, z1)
        assert_allclose(dx[k], (xp[0] - xm[0]) / (xi + h - max(xi - h, 0.0)), rtol=2e-6)


def test_offset_sensitivity_by_finite_differences() -> None:
    xi = np.array([0.1, 0.5, 0.95]) / 1550.0
    dxc, dtc = ocean._offset_sensitivity(MUNK50, _p(xi), 10.0, 900.0)
    h = 1e-3
    xp, _ = ocean._distance_and_slope(MUNK50.shifted(h), _p(xi), 10.0, 900.0)
    xm, _ = ocean._distance_and_slope(MUNK50.shifted(-h), _p(xi), 10.0, 900.0)
    tp = ocean._travel_time(MUNK50.shifted(h), _p(xi), 10.0, 900.0)
    tm = ocean._travel_time(MUNK50.shifted(-h), _p(xi), 10.0, 900.0)
    assert_allclose(dxc, (xp - xm) / (2 * h), rtol=1e-6)
    assert_allclose(dtc, (tp - tm) / (2 * h), rtol=1e-6)


# -- rays against the ray equations (ODE) ---------------------------------------------------


def _ode_ray(profile: SoundSpeedProfile, z0: float, theta0: float, z_end: float) -> np.ndarray:
    """Integrate dx/ds = cos th, dz/ds = sin th, dth/ds = -cos th c'(z)/c, dt/ds = 1/c."""
    z, c = profile.depth, profile.speed
    g = np.diff(c) / np.diff(z)
    y = np.array([0.0, z0, theta0, 0.0])
    down = z_end > z0
    while (y[1] < z_end - 1e-12) if down else (y[1] > z_end + 1e-12):
        i = int(
            np.clip(np.searchsorted(z, y[1], side="right" if down else "left") - 1, 0, len(g) - 1)
        )
        target = min(z[i + 1], z_end) if down else max(z[i], z_end)
        gi = g[i]

        def rhs(
            _s: float, q: np.ndarray, gi: float = gi, ci: float = c[i], zi: float = z[i]
        ) -> list[float]:
            cz = ci + gi * (q[1] - zi)
            return [math.cos(q[2]), math.sin(q[2]), -math.cos(q[2]) * gi / cz, 1.0 / cz]

        def hit(_s: float, q: np.ndarray, target: float = target) -> float:
            return q[1] - target

        hit.terminal = True  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (0.0, 1e6), y, method="DOP853", rtol=1e-13, atol=1e-10, events=hit)
        y = sol.y_events[0][0].copy()
        y[1] = target
    return y


@pytest.mark.parametrize(
    ("profile", "z0", "z1", "theta0"),
    [
        (MUNK50, 5.0, 800.0, math.radians(20.0)),
        (MUNK50, 5.0, 1400.0, math.radians(60.0)),
        (MIXED, 2.0, 850.0, math.radians(35.0)),
        (MIXED, 850.0, 2.0, math.radians(-35.0)),  # up-going
    ],
)
def test_trace_ray_matches_ray_equations(
    profile: SoundSpeedProfile, z0: float, z1: float, theta0: float
) -> None:
    ray = ocean.trace_ray(profile, source_depth=z0, launch_angle=theta0, receiver_depth=z1)
    assert ray.status == RayStatus.OK
    x, _, th, t = _ode_ray(profile, z0, theta0, z1)
    assert_allclose(ray.horizontal_distance, x, rtol=1e-9)
    assert_allclose(ray.travel_time, t, rtol=1e-9)
    assert_allclose(ray.arrival_angle, th, rtol=1e-9)
    # Snell's invariant along the integrated ray
    assert_allclose(
        math.cos(th) / profile.speed_at(z1), math.cos(theta0) / profile.speed_at(z0), rtol=1e-10
    )


# -- circle geometry in one linear layer ----------------------------------------------------


def test_one_linear_layer_is_a_circle_turning_and_shadow() -> None:
    g = 0.05  # speed rising with depth: a ray going down turns
    prof = SoundSpeedProfile(depth=[0.0, 2000.0], speed=[1500.0, 1500.0 + g * 2000.0])
    th0 = math.radians(10.0)
    ray = ocean.trace_ray(prof, source_depth=0.0, launch_angle=th0, receiver_depth=2000.0)
    xi = math.cos(th0) / 1500.0
    R = 1.0 / (g * xi)  # radius of the arc
    assert ray.status == RayStatus.TURNED
    assert_allclose(ray.turning_depth, (1.0 / xi - 1500.0) / g, rtol=1e-12)
    assert_allclose(ray.turning_depth, R * (1 - math.cos(th0)), rtol=1e-9)  # apex of the circle
    assert_allclose(ray.horizontal_distance, R * math.sin(th0), rtol=1e-12)  # to the apex
    assert np.isnan(ray.arrival_angle)
    # the same ray to a depth above its apex reaches it
    ok = ocean.trace_ray(prof, source_depth=0.0, launch_angle=th0, receiver_depth=10.0)
    assert ok.status == RayStatus.OK
    # speed falling with depth from a source at the top: the grazing ray (horizontal at the
    # source) bounds the direct rays; at depth h it has travelled sqrt(2 R h - h²), R = c0/|g|
    down = SoundSpeedProfile(depth=[0.0, 1000.0], speed=[1500.0, 1450.0])
    R0, h = 1500.0 / 0.05, 800.0
    x_max = math.sqrt(2 * R0 * h - h * h)
    ray = ocean.eigenray(
        down, source_depth=0.0, receiver_depth=h, horizontal_distance=[x_max * 0.999, x_max * 1.001]
    )
    assert list(ray.status) == [RayStatus.OK, RayStatus.SHADOW]
    assert np.isnan(ray.travel_time[1])
    assert np.isnan(ray.launch_angle[1])
    assert ray.launch_angle[0] > 0
    assert ray.launch_angle[0] < math.radians(2.0)
    grazing = ocean.trace_ray(down, source_depth=h, launch_angle=-1e-300, receiver_depth=0.0)
    assert grazing.status == RayStatus.TURNED  # up-going from the slow side, horizontal at once
    near = ocean.eigenray(
        down, source_depth=0.0, receiver_depth=h, horizontal_distance=x_max * (1 - 1e-9)
    )
    assert near.status == RayStatus.OK
    assert near.launch_angle < 1e-3


# -- eigenrays ----------------------------------------------------------------------------


def test_eigenray_isovelocity_is_the_straight_line() -> None:
    iso = SoundSpeedProfile.isovelocity(1500.0)
    X = np.array([0.0, 1.0, 500.0, 3000.0, 1e5])
    r = ocean.eigenray(iso, source_depth=2.0, receiver_depth=802.0, horizontal_distance=X)
    assert_allclose(r.launch_angle, np.arctan2(800.0, X), rtol=1e-14, atol=1e-15)
    assert_allclose(r.arrival_angle, r.launch_angle, rtol=1e-14, atol=1e-15)
    assert_allclose(r.travel_time, np.hypot(X, 800.0) / 1500.0, rtol=1e-14)
    up = ocean.eigenray(iso, source_depth=802.0, receiver_depth=2.0, horizontal_distance=X)
    assert_allclose(up.launch_angle, -np.arctan2(800.0, X), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("profile", [MUNK50, MIXED], ids=["munk50", "mixed"])
def test_eigenray_hits_the_target_and_matches_the_ode(profile: SoundSpeedProfile) -> None:
    X = np.linspace(0.0, 2500.0, 300)  # >= 256: the tabulated starting guess
    r = ocean.eigenray(profile, source_depth=5.0, receiver_depth=700.0, horizontal_distance=X)
    assert np.all(r.status == RayStatus.OK)
    few = ocean.eigenray(
        profile, source_depth=5.0, receiver_depth=700.0, horizontal_distance=X[::37]
    )
    assert_allclose(few.launch_angle, r.launch_angle[::37], rtol=1e-12, atol=1e-14)
    assert_allclose(few.travel_time, r.travel_time[::37], rtol=1e-13)
    for k in (1, 120, 299):
        x, _, th, t = _ode_ray(profile, 5.0, float(r.launch_angle[k]), 700.0)
        assert_allclose(x, X[k], rtol=1e-9)
        assert_allclose(t, r.travel_time[k], rtol=1e-9)
        assert_allclose(th, r.arrival_angle[k], rtol=1e-9)
    # per-ray depths (the general path) agree with the one-pair fast path
    gen = ocean.eigenray(
        profile,
        source_depth=np.full(3, 5.0),
        receiver_depth=700.0,
        horizontal_distance=X[[1, 120, 299]],
    )
    assert_allclose(gen.launch_angle, r.launch_angle[[1, 120, 299]], rtol=1e-12)


def test_eigenray_derivatives_by_finite_differences() -> None:
    X = np.array([200.0, 1500.0, 3000.0])
    zr = 800.0
    r = ocean.eigenray(MUNK50, source_depth=5.0, receiver_depth=zr, horizontal_distance=X)
    d = ocean.eigenray_derivatives(MUNK50, r)

    def ray(
        profile: SoundSpeedProfile = MUNK50, X: np.ndarray = X, zr: float = zr, zs: float = 5.0
    ) -> ocean.Eigenray:
        return ocean.eigenray(profile, source_depth=zs, receiver_depth=zr, horizontal_distance=X)

    hX, hz, hc = 1e-3, 1e-3, 1e-3
    up, dn = MUNK50.shifted(hc), MUNK50.shifted(-hc)
    fd = {
        "X": [(ray(X=X + hX).launch_angle - ray(X=X - hX).launch_angle) / (2 * hX),
              (ray(X=X + hX).travel_time - ray(X=X - hX).travel_time) / (2 * hX)],
        "z": [(ray(zr=zr + hz).launch_angle - ray(zr=zr - hz).launch_angle) / (2 * hz),
              (ray(zr=zr + hz).travel_time - ray(zr=zr - hz).travel_time) / (2 * hz)],
        "c": [(ray(up).launch_angle - ray(dn).launch_angle) / (2 * hc),
              (ray(up).travel_time - ray(dn).travel_time) / (2 * hc)],
    }  # fmt: skip
    assert_allclose(d.launch_angle_distance, fd["X"][0], rtol=1e-6)
    assert_allclose(d.travel_time_distance, fd["X"][1], rtol=1e-6)
    assert_allclose(d.launch_angle_receiver_depth, fd["z"][0], rtol=1e-6)
    assert_allclose(d.travel_time_receiver_depth, fd["z"][1], rtol=1e-6)
    assert_allclose(d.launch_angle_speed_offset, fd["c"][0], rtol=1e-6)
    hs = 1e-3  # the source at 5 m is inside the first 30 m layer
    fd_s = (ray(zs=5.0 + hs).launch_angle - ray(zs=5.0 - hs).launch_angle) / (2 * hs)
    assert_allclose(d.launch_angle_source_depth, fd_s, rtol=1e-6)
    fd_st = (ray(zs=5.0 + hs).travel_time - ray(zs=5.0 - hs).travel_time) / (2 * hs)
    assert_allclose(d.travel_time_source_depth, fd_st, rtol=1e-6)
    # up-going (receiver above the source): the same identities with the signs flipped
    up = ocean.eigenray(MUNK50, source_depth=800.0, receiver_depth=5.0, horizontal_distance=X)
    du = ocean.eigenray_derivatives(MUNK50, up)

    def upray(zs: float = 800.0, zr: float = 5.0) -> ocean.Eigenray:
        return ocean.eigenray(MUNK50, source_depth=zs, receiver_depth=zr, horizontal_distance=X)

    assert_allclose(
        du.launch_angle_source_depth,
        (upray(zs=800.0 + hs).launch_angle - upray(zs=800.0 - hs).launch_angle) / (2 * hs),
        rtol=1e-6,
    )
    assert_allclose(
        du.launch_angle_receiver_depth,
        (upray(zr=5.0 + hs).launch_angle - upray(zr=5.0 - hs).launch_angle) / (2 * hs),
        rtol=1e-6,
    )
    assert_allclose(
        du.travel_time_receiver_depth,
        (upray(zr=5.0 + hs).travel_time - upray(zr=5.0 - hs).travel_time) / (2 * hs),
        rtol=1e-6,
    )
    assert_allclose(d.travel_time_speed_offset, fd["c"][1], rtol=1e-6)


def test_forward_inverse_round_trip() -> None:
    X = np.linspace(10.0, 4000.0, 400)
    for prof, zr in ((MUNK50, 800.0), (MIXED, 600.0), (load_profile("baltic-ctd"), 90.0)):
        Xp = X if prof is not MIXED else X / 2
        Xp = Xp if zr > 100 else X / 20
        r = ocean.eigenray(prof, source_depth=2.0, receiver_depth=zr, horizontal_distance=Xp)
        ok = r.status == RayStatus.OK
        assert ok.sum() > 300
        end = ocean.ray_endpoint_at_time(
            prof, source_depth=2.0, launch_angle=r.launch_angle[ok], travel_time=r.travel_time[ok]
        )
        assert np.all(end.status == RayStatus.OK)
        assert_allclose(end.depth, zr, atol=1e-6, rtol=0)
        assert_allclose(end.horizontal_distance, Xp[ok], atol=1e-6, rtol=0)
        back = ocean.trace_ray(
            prof, source_depth=2.0, launch_angle=r.launch_angle[ok], receiver_depth=zr
        )
        assert_allclose(back.horizontal_distance, Xp[ok], atol=1e-6, rtol=0)


def test_endpoint_statuses() -> None:
    g = 0.05
    prof = SoundSpeedProfile(depth=[0.0, 2000.0], speed=[1500.0, 1600.0])
    th0 = math.radians(10.0)
    turn = ocean.trace_ray(prof, source_depth=0.0, launch_angle=th0, receiver_depth=2000.0)
    late = ocean.ray_endpoint_at_time(
        prof, source_depth=0.0, launch_angle=th0, travel_time=float(turn.travel_time) * 1.01,
        follow_turns=False,
    )  # fmt: skip
    assert late.status == RayStatus.TURNED
    assert np.isnan(late.depth)
    direct = ocean.ray_endpoint_at_time(
        prof.with_arrival("direct"), source_depth=0.0, launch_angle=th0,
        travel_time=float(turn.travel_time) * 1.01,
    )  # fmt: skip
    assert direct.status == RayStatus.TURNED  # the direct model's inverse stops there
    # followed past the turning point: back up along the mirror image of the way down
    back = ocean.ray_endpoint_at_time(
        prof, source_depth=0.0, launch_angle=th0, travel_time=float(turn.travel_time) * 1.5
    )
    down = ocean.ray_endpoint_at_time(
        prof, source_depth=0.0, launch_angle=th0, travel_time=float(turn.travel_time) * 0.5
    )
    assert back.status == RayStatus.OK
    assert_allclose(back.depth, down.depth, rtol=1e-10)
    assert_allclose(
        back.horizontal_distance,
        2 * turn.horizontal_distance - down.horizontal_distance,
        rtol=1e-10,
    )
    deep = ocean.ray_endpoint_at_time(
        prof, source_depth=0.0, launch_angle=math.pi / 2, travel_time=10.0
    )
    assert deep.status == RayStatus.OUTSIDE
    vertical = ocean.ray_endpoint_at_time(
        prof, source_depth=0.0, launch_angle=math.pi / 2, travel_time=0.5
    )
    # vertical ray: t = ln(c(z)/c0)/g
    assert_allclose(vertical.depth, (1500.0 * math.exp(g * 0.5) - 1500.0) / g, rtol=1e-12)
    with pytest.raises(ValueError, match="launch_angle must point"):
        ocean.trace_ray(prof, source_depth=100.0, launch_angle=0.1, receiver_depth=10.0)
    with pytest.raises(ValueError, match="must differ"):
        ocean.eigenray(prof, source_depth=10.0, receiver_depth=10.0, horizontal_distance=1.0)


def test_harmonic_mean_speed() -> None:
    prof = SoundSpeedProfile(depth=[0.0, 100.0], speed=[1500.0, 1400.0])
    # int dz / c = ln(1500/1400)/1 over a gradient of -1/s
    assert_allclose(
        prof.harmonic_mean_speed(0.0, 100.0), 100.0 / math.log(1500.0 / 1400.0), rtol=1e-12
    )


def test_per_ray_speed_offset_equals_a_shifted_profile() -> None:
    offs = np.array([-3.0, 0.0, 5.0])
    X = np.array([300.0, 1500.0, 2800.0])
    r = ocean.eigenray(MUNK50, source_depth=5.0, receiver_depth=800.0, horizontal_distance=X,
                       speed_offset=offs)  # fmt: skip
    d = ocean.eigenray_derivatives(MUNK50, r)
    for k, o in enumerate(offs):
        ref = ocean.eigenray(
            MUNK50.shifted(o), source_depth=5.0, receiver_depth=800.0, horizontal_distance=X[k]
        )
        dref = ocean.eigenray_derivatives(MUNK50.shifted(o), ref)
        assert_allclose(r.launch_angle[k], ref.launch_angle, rtol=1e-12)
        assert_allclose(r.travel_time[k], ref.travel_time, rtol=1e-12)
        assert_allclose(d.launch_angle_speed_offset[k], dref.launch_angle_speed_offset, rtol=1e-9)
        tr = ocean.trace_ray(
            MUNK50.shifted(o), source_depth=5.0, launch_angle=0.3, receiver_depth=700.0
        )
        assert_allclose(
            ocean.trace_ray(MUNK50, source_depth=5.0, launch_angle=0.3, receiver_depth=700.0,
                            speed_offset=offs).travel_time[k],
            tr.travel_time, rtol=1e-12,
        )  # fmt: skip
        end = ocean.ray_endpoint_at_time(
            MUNK50, source_depth=5.0, launch_angle=r.launch_angle, travel_time=r.travel_time,
            speed_offset=offs,
        )  # fmt: skip
        assert_allclose(end.depth, 800.0, atol=1e-6)
        assert_allclose(end.horizontal_distance, X, atol=1e-6)
    with pytest.raises(ValueError, match="speed_offset must be in"):
        ocean.eigenray(MUNK50, source_depth=5.0, receiver_depth=800.0, horizontal_distance=1.0,
                       speed_offset=-2000.0)  # fmt: skip


def test_ray_table_interpolates_eigenrays() -> None:
    """Cubic Hermite with exact slopes: the error falls as h⁴ (16x per halving of h)."""
    X = np.random.default_rng(2).uniform(0.0, 3000.0, 200)
    r = ocean.eigenray(MUNK50, source_depth=5.0, receiver_depth=800.0, horizontal_distance=X)
    d = ocean.eigenray_derivatives(MUNK50, r)
    errors = []
    for h in (10.0, 5.0):
        table = ocean.RayTable.build(
            MUNK50, source_depth=5.0, receiver_depth=800.0, max_distance=3000.0, spacing=h
        )
        th, T, dth, dT = table(X)
        errors.append(
            (
                np.max(np.abs(th - r.launch_angle)),
                np.max(np.abs(T - r.travel_time)),
                np.max(np.abs(dth - d.launch_angle_distance)),
                np.max(np.abs(dT - d.travel_time_distance)),
            )
        )
    e10, e5 = np.array(errors)
    assert np.all(e10[:2] / e5[:2] > 10)  # values: fourth order (observed ~16)
    assert np.all(e10[2:] / e5[2:] > 5)  # slopes: third order (~8)
    assert e5[0] < 1e-10
    assert e5[1] < 1e-11
    with pytest.raises(ValueError, match="shadow zone"):
        ocean.RayTable.build(MUNK50, source_depth=5.0, receiver_depth=100.0, max_distance=9000.0)
