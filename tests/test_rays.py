"""The ray picture (analysis.ray_picture), its figure and ``usblkit rays``.

Oracles: the ray equations integrated in arc length with scipy.integrate.solve_ivp (DOP853,
events at the sampled depths, both branches of a turning ray), a straight line in isovelocity
water, and the at-sea straight-ray processor of usblkit.usbl (beyond.refraction_bias) for the
straight-ray fix.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from usblkit import analysis, beyond
from usblkit.ocean import SoundSpeedProfile

sys.path.insert(0, str(Path(__file__).parent))
from _figure_checks import print_problems  # noqa: E402

MUNK = SoundSpeedProfile.munk(max_depth=1500.0, spacing=10.0)
# speed rising with depth below 100 m: rays launched shallower than ~12° turn inside the table
RISING = SoundSpeedProfile(
    depth=[0.0, 100.0, 600.0, 1200.0], speed=[1500.0, 1495.0, 1515.0, 1540.0]
)


def _ode_crossings(profile: SoundSpeedProfile, z0: float, theta0: float, depths: np.ndarray,
                   s_max: float) -> list[np.ndarray]:  # fmt: skip
    """x where the integrated ray crosses each depth (in order along the ray).

    State (x, z, zeta) with xi = cos(theta0)/c(z0) fixed: dx/ds = c xi, dz/ds = c zeta,
    dzeta/ds = -(dc/dz)/c² (Jensen et al. 2011, eq. 3.23), integrated layer by layer (c linear
    in each: a terminal event at either boundary restarts the integration in the next layer,
    so no step straddles a kink of c); a ray that turns does so smoothly inside a layer, and
    steps of at most 5 m keep a step from spanning both crossings of a depth near the turn.
    """
    z, c = profile.depth, profile.speed
    g = np.diff(c) / np.diff(z)
    c0 = float(np.interp(z0, z, c))
    xi = math.cos(theta0) / c0
    y = np.array([0.0, z0, math.sin(theta0) / c0])
    found: list[list[float]] = [[] for _ in depths]
    s = 0.0
    while s < s_max and z[0] <= y[1] <= z[-1]:
        down = y[2] > 0.0
        i = int(np.clip(np.searchsorted(z, y[1], side="right" if down else "left") - 1, 0,
                        g.size - 1))  # fmt: skip

        def rhs(_s: float, q: np.ndarray, i: int = i) -> list[float]:
            cz = c[i] + g[i] * (q[1] - z[i])
            return [cz * xi, cz * q[2], -g[i] / cz**2]

        def edge(_s: float, q: np.ndarray, lo: float = z[i], hi: float = z[i + 1]) -> float:
            return (q[1] - lo) * (hi - q[1])

        edge.terminal = True  # type: ignore[attr-defined]
        targets = [lambda _s, q, zt=float(zt): q[1] - zt for zt in depths]
        sol = solve_ivp(rhs, (0.0, s_max - s), y, method="DOP853", rtol=1e-13, atol=1e-10,
                        events=[edge, *targets], max_step=5.0)  # fmt: skip
        for k, ye in enumerate(sol.y_events[1:]):
            found[k] += [float(v) for v in np.reshape(ye, (-1, 3))[:, 0]]
        if sol.t_events[0].size == 0:
            break
        s += float(sol.t_events[0][0])
        y = sol.y_events[0][0].copy()
        y[1] = z[i] if abs(y[1] - z[i]) < abs(y[1] - z[i + 1]) else z[i + 1]
        for k, zt in enumerate(depths):  # a sampled depth on the node: the terminal event's
            if abs(zt - y[1]) < 1e-9:
                found[k].append(float(y[0]))
        y[1] += 1e-9 if y[2] > 0 else -1e-9  # into the next layer
    return [np.unique(np.round(f, 6)) if f else np.empty(0) for f in found]


def test_fan_rays_follow_the_ray_equations_through_their_turning_point() -> None:
    pic = analysis.ray_picture(
        RISING, array_depth=5.0, auv_depth=400.0, horizontal_distance=[1000.0],
        max_depth=1200.0, launch_angles=np.radians([5.0, 8.0, 30.0]), n_points=60,
    )  # fmt: skip
    assert pic.fan_turned.tolist() == [True, True, False]
    for k, theta in enumerate(pic.fan_launch_angle):
        path = pic.fan_path[k]
        path = path[np.isfinite(path[:, 0])]
        zs = np.unique(np.round(path[1:-1, 1], 9))  # the sampled depths, not the turning point
        zs = zs[(zs > 5.0 + 1e-9) & ((zs < zs.max() - 1e-6) | ~pic.fan_turned[k])]
        crossings = _ode_crossings(RISING, 5.0, float(theta), zs, s_max=2.5 * path[-1, 0] + 2e3)
        for zt, xs in zip(zs, crossings, strict=True):
            mine = np.sort(path[np.isclose(path[:, 1], zt, rtol=0, atol=1e-9), 0])
            # a turned ray crosses a depth above its turning point twice: down and up
            n = 2 if pic.fan_turned[k] else 1
            assert xs.size >= n, (k, zt)
            assert_allclose(mine[0], xs[0], rtol=1e-9, atol=1e-6)  # down: exact
            # up: mirrored about the turning point, whose distance ocean.trace_ray gives to
            # ~1e-7 (test_turning_point_distance_is_exact below)
            assert_allclose(mine[1:], xs[1:n], rtol=1e-6)


@pytest.mark.xfail(
    strict=True,
    reason="ocean.trace_ray's distance to a turning point is off by ~1e-7 relative: abs(sin) "
    "at the turning depth comes from sqrt(1 - xi² c²) of a rounded c = 1/xi (~1e-8, not 0)",
)
def test_turning_point_distance_is_exact() -> None:
    from scipy.integrate import quad

    from usblkit import ocean

    th = math.radians(8.0)
    turned = ocean.trace_ray(RISING, source_depth=5.0, launch_angle=th, receiver_depth=1100.0)
    at = ocean.trace_ray(RISING, source_depth=5.0, launch_angle=th, receiver_depth=200.0)
    zt, xi = float(turned.turning_depth), math.cos(th) / float(RISING.speed_at(5.0))
    g = (RISING.speed[2] - RISING.speed[1]) / (RISING.depth[2] - RISING.depth[1])

    def dx_du(u: float) -> float:  # x = int xi c / sqrt(1 - xi² c²) dz, z = zt - u²
        cz = RISING.speed[1] + g * (zt - u * u - RISING.depth[1])
        return 2.0 * u * xi * cz / math.sqrt(1.0 - (xi * cz) ** 2)

    ref = quad(dx_du, 0.0, math.sqrt(zt - 200.0), epsabs=1e-10, epsrel=1e-13)[0]
    x = float(turned.horizontal_distance) - float(at.horizontal_distance)
    assert_allclose(x, ref, rtol=1e-9)


def test_eigenray_paths_follow_the_ray_equations_and_reach_the_auvs() -> None:
    X = [500.0, 1000.0, 3000.0]
    pic = analysis.ray_picture(MUNK, array_depth=5.0, auv_depth=800.0, horizontal_distance=X,
                               n_points=40)  # fmt: skip
    for k, x_auv in enumerate(X):
        path = pic.eigenray_path[k]
        assert_allclose(path[-1], [x_auv, 800.0], atol=1e-6)  # it ends at the AUV
        zs = path[1:, 1]
        xs = np.concatenate(_ode_crossings(MUNK, 5.0, float(pic.eigenray_launch_angle[k]), zs,
                                           s_max=2.0 * x_auv + 2e3))  # fmt: skip
        assert_allclose(path[1:, 0], xs[: zs.size], rtol=1e-8, atol=1e-6)


def test_straight_ray_fix_is_the_at_sea_processors(paper_scenario) -> None:
    X = [500.0, 1000.0, 2000.0, 3000.0]
    pic = analysis.ray_picture(MUNK, array_depth=5.0, auv_depth=800.0, horizontal_distance=X)
    a = pic.summary()["auvs"]
    ref = beyond.refraction_bias(MUNK, depth=800.0, horizontal_distance=X, array_depth=5.0,
                                 array=paper_scenario.array())  # fmt: skip
    assert_allclose(a["straight_fix_horizontal_offset_m"], ref["horizontal_bias_m"], atol=1e-8)
    assert_allclose(a["straight_fix_vertical_offset_m"], ref["vertical_bias_m"], atol=1e-8)
    assert_allclose(a["straight_fix_offset_m"], ref["bias_3d_m"], atol=1e-8)
    # refraction bends the rays down (the speed falls with depth): flatter launch, longer time
    assert np.all(np.asarray(a["angle_error_deg"]) < 0)
    assert np.all(np.asarray(a["travel_time_error_ms"]) > 0)


def test_isovelocity_rays_are_the_straight_lines() -> None:
    water = SoundSpeedProfile.isovelocity(1500.0, max_depth=2000.0)
    pic = analysis.ray_picture(water, array_depth=2.0, auv_depth=700.0,
                               horizontal_distance=[0.0, 300.0, 1500.0])  # fmt: skip
    assert_allclose(pic.angle_error, 0.0, atol=1e-12)
    assert_allclose(pic.travel_time_error, 0.0, atol=1e-12)
    assert_allclose(pic.straight_fix, [[0.0, 700.0], [300.0, 700.0], [1500.0, 700.0]], atol=1e-9)
    x, z = pic.eigenray_path[2, :, 0], pic.eigenray_path[2, :, 1]
    assert_allclose(x, (z - 2.0) * 1500.0 / 698.0, atol=1e-9)
    assert not pic.fan_turned.any()


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"auv_depth": 3.0}, "auv_depth must be below the array"),
        ({"array_depth": 2000.0}, "array_depth must be in"),
        ({"horizontal_distance": [-1.0]}, "horizontal_distance must be in"),
        ({"launch_angles": [0.0]}, "launch_angles must be in"),
        ({"n_points": 3}, "n_points must be >= 10"),
    ],
)
def test_ray_picture_rejects_bad_input(kw: dict, match: str) -> None:
    args = {"array_depth": 5.0, "auv_depth": 800.0, "horizontal_distance": [1000.0]} | kw
    with pytest.raises(ValueError, match=match):
        analysis.ray_picture(MUNK, **args)


def test_ray_figure_is_print_ready_and_draws_every_auv() -> None:
    from usblkit.figures.rays import plot_rays

    pic = analysis.ray_picture(MUNK, array_depth=5.0, auv_depth=800.0,
                               horizontal_distance=[1000.0, 3000.0, 40000.0])  # fmt: skip
    fig = plot_rays(pic, title="t")
    assert print_problems(fig, name="rays") == []
    ax_c, ax_f, ax_t, ax_a = fig.axes
    assert ax_f.yaxis_inverted()
    assert ax_c.yaxis_inverted()
    assert len(pic.fan_path) + 2 * 2 <= len(ax_f.get_lines())  # fan + eigenray and line each
    assert any("shadow zone" in t.get_text() for t in ax_f.texts)  # 40 km: no direct ray


def test_rays_command_writes_its_files(run_cli, tmp_path: Path) -> None:
    out = tmp_path / "rays"
    args = ["rays", "--sound-speed-profile", "munk", "--array-depth-m", "5", "--out", out]
    result = run_cli([*args, "--format", "json"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [
        ".usblkit-manifest.json", "rays.json", "rays.png", "rays.svg",
    ]  # fmt: skip
    data = json.loads((out / "rays.json").read_text())
    assert data == json.loads(result.stdout)
    pic = analysis.ray_picture(
        SoundSpeedProfile.munk(), array_depth=5.0, auv_depth=800.0,
        horizontal_distance=[500.0, 1000.0, 2000.0, 3000.0],
    )  # fmt: skip
    assert_allclose(data["auvs"]["straight_fix_offset_m"],
                    pic.summary()["auvs"]["straight_fix_offset_m"], rtol=1e-12)  # fmt: skip
    assert data["provenance"]["command"] == "rays"
