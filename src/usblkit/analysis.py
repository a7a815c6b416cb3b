"""The paper's derived datasets, computed once for the CLI and the report (Figs. 3, 5, 6, 8, 9).

Thin compositions of :mod:`usblkit.fisher` and :mod:`usblkit.formation`: the lg det J_m map of a
ring formation over horizontal distance and depth (Fig. 5 of [1]), lg det J_m over distance and
formation angle theta (Figs. 8, 9), the summary of an optimal formation (Fig. 3, §3.3) and the
scenario's planned route with its r_m policy (Fig. 6, §3.4). Beyond the paper, the rays of a
sound-speed profile as drawn by :func:`usblkit.figures.rays.plot_rays` (:func:`ray_picture`,
from :mod:`usblkit.ocean`'s tracer). NumPy only; no plotting.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from usblkit import acoustics, budget, fisher, formation, montecarlo, ocean, planning
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_positive, check_range
from usblkit.scenario import Scenario
from usblkit.usbl import MeasurementNoise, UsblArray

__all__ = [
    "FimMap",
    "FormationSummary",
    "RayPicture",
    "ThetaSweep",
    "azimuths_from_step",
    "fim_map",
    "formation_summary",
    "link_budget_summary",
    "plan_scenario",
    "ray_picture",
    "run_scenario_trials",
    "scenario_r_m",
    "theta_sweep",
]


def azimuths_from_step(m: int, step: float | None) -> FloatArray:
    """Bearings k·step, k = 0..m-1 [rad]; ``step=None`` gives :func:`formation.optimal_azimuths`."""
    if not isinstance(m, int | np.integer) or m < 1:
        raise ValueError(f"m must be an integer >= 1; got {m!r}")
    if step is None:
        return formation.optimal_azimuths(int(m))
    s = float(check_range("azimuth step", step, lo=0.0, hi=2 * math.pi, lo_open=True, unit="rad"))
    return s * np.arange(int(m), dtype=float)


@dataclass(frozen=True)
class FimMap:
    """lg det J_m of a ring formation on a (p, z) grid (Fig. 5 of [1]).

    ``lg_det[i, j]`` is at ``horizontal_distance[i]``, ``depth[j]``; the point p = z = 0 (the
    array itself, S = 0) is NaN.
    """

    azimuths: FloatArray
    horizontal_distance: FloatArray
    depth: FloatArray
    lg_det: FloatArray
    spread: float


def fim_map(
    azimuths: ArrayLike,
    *,
    max_distance: float,
    max_depth: float,
    n_points: int,
    array: UsblArray,
    phase_noise: float,
    progress: Callable[[int, int], None] | None = None,
) -> FimMap:
    """lg det J_m over p in [0, max_distance] x z in [0, max_depth], ``n_points`` each.

    Computed in blocks of rows of about :data:`FIM_MAP_BLOCK` points, so the temporaries stay
    bounded (~100 MB) whatever the grid; only the (n_points, n_points) result is kept.

    Parameters
    ----------
    azimuths : array_like, shape (m,)
        AUV bearings [rad].
    max_distance, max_depth : float
        Grid extent [m].
    n_points : int
        Grid points per axis, >= 2.
    array : UsblArray
        f [Hz], d [m], c [m/s].
    phase_noise : float
        sigma [rad].
    progress : callable, optional
        ``progress(rows_done, rows_total)`` after each block.
    """
    phi = as_float_array("azimuths", azimuths).reshape(-1)
    if phi.size == 0:
        raise ValueError("azimuths must hold at least one AUV bearing; got none")
    if int(n_points) < 2:
        raise ValueError(f"n_points must be >= 2; got {n_points}")
    n = int(n_points)
    p = np.linspace(0.0, float(check_positive("max_distance", max_distance, unit="m")), n)
    z = np.linspace(0.0, float(check_positive("max_depth", max_depth, unit="m")), n)
    lg = np.empty((n, n))
    rows = max(1, FIM_MAP_BLOCK // n)
    for i in range(0, n, rows):  # a loop over blocks of rows, each block vectorized
        P, Z = np.meshgrid(p[i : i + rows], z, indexing="ij")
        origin = (P == 0.0) & (Z == 0.0)
        block = fisher.log10_det_ring(
            np.where(origin, 1.0, P),
            Z,
            phi,
            array=array,
            phase_noise=phase_noise,
        )
        block[origin] = np.nan
        lg[i : i + rows] = block
        if progress is not None:
            progress(min(i + rows, n), n)
    return FimMap(phi, p, z, lg, float(formation.spread(phi)))


#: Grid points per block of :func:`fim_map` (temporaries of ~100 bytes per point).
FIM_MAP_BLOCK = 1 << 20


@dataclass(frozen=True)
class ThetaSweep:
    """lg det J_m over horizontal distance and formation angle theta (Figs. 8, 9 of [1]).

    ``lg_det[i, j]`` is at ``theta[i]``, ``horizontal_distance[j]``.
    """

    family: str
    theta: FloatArray
    horizontal_distance: FloatArray
    depth: float
    lg_det: FloatArray
    spread: FloatArray


def theta_sweep(
    family: Literal["m3", "m4"],
    *,
    theta: ArrayLike,
    horizontal_distance: ArrayLike,
    depth: float,
    array: UsblArray,
    phase_noise: float,
) -> ThetaSweep:
    """lg det J_m for the paper's theta families at one depth.

    ``"m3"``: alpha_12 = alpha_23 = theta (§4.3); ``"m4"``: alpha_12 = alpha_34 = 90 deg,
    alpha_13 = theta (§4.3). theta [rad], horizontal distance [m], depth [m] > 0.
    """
    th = as_float_array("theta", theta).reshape(-1)
    p = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m").reshape(-1)
    z = float(check_positive("depth", depth, unit="m"))
    if family == "m3":
        phis = formation.azimuths_m3(th)
    elif family == "m4":
        phis = formation.azimuths_m4(th)
    else:
        raise ValueError(f"family must be 'm3' or 'm4'; got {family!r}")
    lg = np.empty((th.size, p.size))
    for i in range(th.size):  # a short loop over formations; each row is vectorized over p
        lg[i] = fisher.log10_det_ring(
            p,
            z,
            phis[i],
            array=array,
            phase_noise=phase_noise,
        )
    return ThetaSweep(family, th, p, z, lg, np.asarray(formation.spread(phis), dtype=float))


@dataclass(frozen=True)
class FormationSummary:
    """An optimal ring formation at one distance and depth (§3.3 of [1]).

    azimuths [rad]; spread F (max m²/4); det J_m [1/m⁴]; eps_p = sqrt(trace J_m⁻¹) [m].
    """

    m: int
    azimuths: FloatArray
    spread: float
    spread_max: float
    horizontal_distance: float
    depth: float
    determinant: float
    lg_det: float
    point_error_bound: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict with degrees for people next to radians."""
        return {
            "m": self.m,
            "azimuths_rad": self.azimuths.tolist(),
            "azimuths_deg": np.degrees(self.azimuths).tolist(),
            "spread_F": self.spread,
            "spread_max": self.spread_max,
            "horizontal_distance_m": self.horizontal_distance,
            "depth_m": self.depth,
            "det_J": self.determinant,
            "lg_det_J": self.lg_det,
            "point_error_bound_m": self.point_error_bound,
        }


def formation_summary(
    m: int,
    *,
    horizontal_distance: float,
    depth: float,
    array: UsblArray,
    phase_noise: float,
    azimuths: ArrayLike | None = None,
) -> FormationSummary:
    """F, det J_m and eps_p of the optimal (or given) formation of m AUVs."""
    phi = (
        formation.optimal_azimuths(int(m))
        if azimuths is None
        else as_float_array("azimuths", azimuths).reshape(-1)
    )
    if phi.size != m:
        raise ValueError(f"azimuths must have m = {m} entries; got {phi.size}")
    auvs = formation.ring(azimuths=phi, horizontal_distance=horizontal_distance, depth=depth)
    J = fisher.fisher_information(
        np.zeros(2),
        auvs,
        array=array,
        phase_noise=phase_noise,
    )
    return FormationSummary(
        m=int(m),
        azimuths=phi,
        spread=float(formation.spread(phi)),
        spread_max=m * m / 4.0,
        horizontal_distance=float(horizontal_distance),
        depth=float(depth),
        determinant=float(fisher.determinant(J)),
        lg_det=float(fisher.log10_det(J)),
        point_error_bound=float(fisher.point_error_bound(J)),
    )


def scenario_r_m(sc: Scenario, policy: str | None = None) -> float:
    """r_m of the scenario's AUVs (optimal ring at their mean depth) under ``policy`` [m].

    ``policy`` defaults to the scenario's ``[planner].r_m_policy``; ``"argmax"`` is 0 exactly
    (SPEC §4), the others use ``[planner].det_fraction`` / ``crlb_limit_m``.
    """
    p = sc.planner
    policy = p.r_m_policy if policy is None else policy
    if not sc.auvs:
        raise ValueError("the scenario has no [[auv]] entries to compute r_m for")
    depth = float(np.mean([a.depth for a in sc.auvs]))
    if depth <= 0.0 and policy != "argmax":
        raise ValueError(
            f"r_m_policy = {policy!r} needs AUVs below the surface; their mean depth is 0"
        )
    return formation.r_m(
        azimuths=formation.optimal_azimuths(len(sc.auvs)),
        depth=max(depth, 1.0),  # argmax ignores it (r_m = 0 for every depth)
        array=sc.array(),
        phase_noise=sc.usbl.phase_noise,
        policy=policy,  # type: ignore[arg-type]
        fraction=p.det_fraction,
        error_limit=p.crlb_limit,
    )


def link_budget_summary(sc: Scenario) -> dict[str, Any]:
    """Headline numbers of the scenario's link budget, Eqs. (1)-(9) (SI units, levels in dB)."""
    link = sc.link_budget()
    rc = link.detection_range()
    nl = link.noise_level()
    comps = acoustics.noise_components(
        link.frequency, wind_speed=link.wind_speed, shipping=link.shipping
    )
    out: dict[str, Any] = {
        "scenario": sc.name,
        "source_level_db": link.source_level,
        "frequency_hz": link.frequency,
        "bandwidth_hz": link.bandwidth,
        "spreading": link.spreading,
        "detection_range_m": rc,
        "noise_level_db": nl,
        "noise_level_in_band_db": nl + 10.0 * math.log10(link.bandwidth),
        "noise_components_db": {k: float(v) for k, v in comps.items()},
        "absorption_db_per_km": float(acoustics.thorp_absorption(link.frequency)),
        "directivity_index_db": float(acoustics.directivity_index(link.n_transducers)),
        "max_transmission_loss_db": float(link.max_transmission_loss()),
        "transmission_loss_at_detection_range_db": float(link.transmission_loss(rc)),
        "echo_margin_at_detection_range_db": float(link.echo_margin(rc)),
    }
    return out


def plan_scenario(
    sc: Scenario, *, max_seconds: float | None = budget.DEFAULT_LIMIT_S
) -> tuple[planning.Route, float]:
    """Plan the scenario's route (start, goal, AUV circles, planner settings) -> (route, r_m).

    ``max_seconds``: the planner's limit (:class:`usblkit.planning.PlannerOptions`; None: a
    caller that checked the cost already, e.g. the CLI after ``--force``).
    """
    if sc.usv.start is None or sc.usv.goal is None:
        raise ValueError("the scenario needs [usv.start] and [usv.goal] poses to plan a route")
    if not sc.auvs:
        raise ValueError("the scenario has no [[auv]] entries to plan a route through")
    r_m = scenario_r_m(sc)
    route = planning.plan_route(
        sc.usv.start.as_array(),
        sc.usv.goal.as_array(),
        sc.circles(),
        turning_radius=sc.usv.turning_radius,
        mode=sc.planner.mode,  # type: ignore[arg-type]
        r_m=r_m,
        options=planning.PlannerOptions(
            angle_samples=sc.planner.angle_samples, max_seconds=max_seconds
        ),
    )
    return route, r_m


def run_scenario_trials(
    sc: Scenario,
    *,
    seed: int,
    n_jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    max_seconds: float | None = budget.DEFAULT_LIMIT_S,
) -> dict[int, montecarlo.TrialResult]:
    """One :func:`montecarlo.run_trials` per formation size of the scenario's [montecarlo]
    (``max_seconds``: :class:`montecarlo.TrialDesign`'s limit; None: checked by the caller)."""
    mc, array = sc.montecarlo, sc.array()
    return montecarlo.trials_by_formation_size(
        array=array,
        noise=MeasurementNoise(phase=sc.usbl.phase_noise),
        depth=mc.depth,
        horizontal_distance=mc.horizontal_distances,
        n_auv=mc.m_values,
        estimator=mc.estimator,
        design=montecarlo.TrialDesign(
            n_samples=mc.samples, seed=seed, n_jobs=n_jobs, max_seconds=max_seconds
        ),
        progress=progress,
    )


# ------------------------------------------------------------------------------------------
# Rays (beyond the paper)
# ------------------------------------------------------------------------------------------

#: Launch angles of the fan of :func:`ray_picture` [rad] (grazing, down): 2.5° to 85°.
FAN_LAUNCH_ANGLES = np.radians(np.concatenate([[2.5], np.arange(5.0, 86.0, 5.0)]))


@dataclass(frozen=True)
class RayPicture:
    """The rays of a profile from an array to AUVs at one depth, and what straight rays miss.

    Frame: x horizontal distance from the array along the azimuth of the AUV [m], z depth [m]
    (positive down), angles grazing [rad], positive downward (:mod:`usblkit.ocean`).

    Attributes
    ----------
    profile : SoundSpeedProfile
        The water.
    array_depth, array_speed : float
        z_a [m] and c(z_a) [m/s], the speed a straight-ray processor uses.
    max_depth, max_range : float
        The extent drawn [m].
    fan_launch_angle : ndarray, (n_fan,)
        Launch angles of the fan [rad].
    fan_path : ndarray, (n_fan, n_pts, 2)
        Each fan ray as (x, z) points [m] from the array, down to ``max_depth`` or to its
        turning depth and (the turned ray is symmetric about its turning point) back up to
        the array's depth; NaN where a ray has no point (drop them to draw).
    fan_turned : ndarray of bool, (n_fan,)
        Whether the ray turned above ``max_depth``.
    auv_depth : float
        z [m] of the AUVs.
    auv_horizontal_distance : ndarray, (k,)
        X [m] of each AUV.
    eigenray_path : ndarray, (k, n_z, 2)
        The direct eigenray to each AUV as (x, z) points [m]; NaN in a shadow zone.
    eigenray_launch_angle, eigenray_travel_time : ndarray, (k,)
        Its grazing angle at the array (where the phases measure it) [rad] and its one-way
        travel time [s].
    line_of_sight_angle : ndarray, (k,)
        The straight line's angle atan2(z - z_a, X) [rad] (the paper's ray).
    straight_fix : ndarray, (k, 2)
        Where a straight-ray processor puts the AUV: c(z_a) T along the measured launch
        angle, (x, z) [m].
    range_grid : ndarray, (n_x,)
        Horizontal distances of the error curves [m].
    travel_time_error : ndarray, (n_x,)
        T along the eigenray minus the straight line's length over c(z_a) [s] (NaN in a
        shadow zone).
    angle_error : ndarray, (n_x,)
        Eigenray launch angle minus the line-of-sight angle [rad].
    """

    profile: ocean.SoundSpeedProfile
    array_depth: float
    array_speed: float
    max_depth: float
    max_range: float
    fan_launch_angle: FloatArray
    fan_path: FloatArray
    fan_turned: np.ndarray
    auv_depth: float
    auv_horizontal_distance: FloatArray
    eigenray_path: FloatArray
    eigenray_launch_angle: FloatArray
    eigenray_travel_time: FloatArray
    line_of_sight_angle: FloatArray
    straight_fix: FloatArray
    range_grid: FloatArray
    travel_time_error: FloatArray
    angle_error: FloatArray

    def summary(self) -> dict[str, Any]:
        """JSON-ready numbers: the set-up and, per AUV, angles [deg], times [s], the errors of
        straight rays (travel time [ms], angle [deg]) and the straight-ray fix's offset [m]."""
        X, za, z = self.auv_horizontal_distance, self.array_depth, self.auv_depth
        S = np.hypot(X, z - za)
        off = self.straight_fix - np.stack([X, np.full_like(X, z)], axis=-1)
        return {
            "profile": self.profile.name,
            "array_depth_m": za,
            "array_speed_m_s": self.array_speed,
            "auv_depth_m": z,
            "surface_speed_m_s": float(self.profile.speed[0]),
            "min_speed_m_s": float(np.min(self.profile.speed)),
            "min_speed_depth_m": float(self.profile.depth[int(np.argmin(self.profile.speed))]),
            "fan_launch_angle_deg": np.degrees(self.fan_launch_angle).tolist(),
            "fan_turned": self.fan_turned.tolist(),
            "auvs": {
                "horizontal_distance_m": X.tolist(),
                "slant_range_m": S.tolist(),
                "eigenray_launch_angle_deg": np.degrees(self.eigenray_launch_angle).tolist(),
                "line_of_sight_angle_deg": np.degrees(self.line_of_sight_angle).tolist(),
                "angle_error_deg": np.degrees(
                    self.eigenray_launch_angle - self.line_of_sight_angle
                ).tolist(),
                "travel_time_s": self.eigenray_travel_time.tolist(),
                "straight_travel_time_s": (S / self.array_speed).tolist(),
                "travel_time_error_ms": (
                    1e3 * (self.eigenray_travel_time - S / self.array_speed)
                ).tolist(),
                "straight_fix_horizontal_offset_m": off[:, 0].tolist(),
                "straight_fix_vertical_offset_m": off[:, 1].tolist(),
                "straight_fix_offset_m": np.hypot(off[:, 0], off[:, 1]).tolist(),
            },
        }


def _fan(
    profile: ocean.SoundSpeedProfile, za: float, zmax: float, angles: FloatArray, n_z: int
) -> tuple[FloatArray, np.ndarray]:
    """(n_fan, 2 n_z + 1, 2) paths of the fan and whether each turned (:class:`RayPicture`)."""
    z = np.linspace(za, zmax, n_z + 1)[1:]
    ray = ocean.trace_ray(
        profile, source_depth=za, launch_angle=angles[:, None], receiver_depth=z[None, :]
    )
    ok = ray.status == ocean.RayStatus.OK
    x_down = np.where(ok, ray.horizontal_distance, np.nan)
    turned = ~ok.all(axis=1)
    first = np.argmax(~ok, axis=1)
    rows = np.arange(angles.size)
    x_t = np.where(turned, ray.horizontal_distance[rows, first], np.nan)
    z_t = np.where(turned, ray.turning_depth[rows, first], np.nan)
    zz = np.broadcast_to(z, x_down.shape)
    x_up = np.where(turned[:, None], 2.0 * x_t[:, None] - x_down[:, ::-1], np.nan)
    n = angles.size
    start = np.broadcast_to([0.0, za], (n, 1, 2))
    turn = np.stack([x_t, z_t], axis=-1)[:, None, :]
    end = np.stack([2.0 * x_t, np.full(n, za)], axis=-1)[:, None, :]
    path = np.concatenate(
        [
            start,
            np.stack([x_down, np.where(ok, zz, np.nan)], axis=-1),
            turn,
            np.stack([x_up, np.where(np.isfinite(x_up), zz[:, ::-1], np.nan)], axis=-1),
            end,
        ],
        axis=1,
    )
    return path, turned


def ray_picture(
    profile: ocean.SoundSpeedProfile,
    *,
    array_depth: float,
    auv_depth: float,
    horizontal_distance: ArrayLike,
    max_range: float | None = None,
    max_depth: float | None = None,
    launch_angles: ArrayLike | None = None,
    n_points: int = 200,
) -> RayPicture:
    """The rays of ``profile`` from an array to AUVs at one depth (:class:`RayPicture`).

    All from :mod:`usblkit.ocean`'s closed-form tracer: the fan by
    :func:`usblkit.ocean.trace_ray` to ``n_points`` depths (a turned ray mirrored about its
    turning point), the eigenray to each AUV by :func:`usblkit.ocean.eigenray` and traced to
    ``n_points`` depths, and the straight-ray errors of the eigenrays to ``n_points`` distances
    up to ``max_range`` (vectorized; no loop over points).

    Parameters
    ----------
    profile : SoundSpeedProfile
    array_depth : float
        z_a [m], inside the profile.
    auv_depth : float
        z [m] of the AUVs, inside the profile and below the array.
    horizontal_distance : array_like, (k,)
        X [m] of each AUV, >= 0.
    max_range : float, optional
        Largest horizontal distance drawn and of the error curves [m]; default 1.15 max(X).
    max_depth : float, optional
        Deepest point of the fan [m]; default the deeper of 1.3 z and the profile's bottom
        if that is shallower.
    launch_angles : array_like, optional
        The fan's grazing angles [rad], in (0, pi/2]; default :data:`FAN_LAUNCH_ANGLES`.
    n_points : int
        Points per path and of the error curves, >= 10.
    """
    za = float(profile.check_depth("array_depth", array_depth))
    z = float(profile.check_depth("auv_depth", auv_depth))
    if not z > za:
        raise ValueError(f"auv_depth must be below the array ({za:g} m); got {z:g} m")
    X = check_range("horizontal_distance", horizontal_distance, lo=0.0, unit="m").reshape(-1)
    top = float(profile.depth[-1])
    zmax = min(top, 1.3 * z) if max_depth is None else float(max_depth)
    check_range("max_depth", zmax, lo=z, hi=top, unit="m")
    xmax = 1.15 * float(np.max(X, initial=0.0)) if max_range is None else float(max_range)
    check_range("max_range", xmax, lo=0.0, lo_open=True, unit="m")
    n = int(n_points)
    if n < 10:
        raise ValueError(f"n_points must be >= 10; got {n}")
    th = (
        FAN_LAUNCH_ANGLES
        if launch_angles is None
        else as_float_array("launch_angles", launch_angles)
    )
    check_range("launch_angles", th, lo=0.0, hi=math.pi / 2, lo_open=True, unit="rad")
    fan, turned = _fan(profile, za, zmax, np.asarray(th, dtype=float).reshape(-1), n)
    c_a = float(profile.speed_at(za))
    eig = ocean.eigenray(profile, source_depth=za, receiver_depth=z, horizontal_distance=X)
    lit = eig.status == ocean.RayStatus.OK
    theta = np.where(lit, eig.launch_angle, math.pi / 4)
    zs = np.linspace(za, z, n)
    path_rays = ocean.trace_ray(
        profile, source_depth=za, launch_angle=theta[:, None], receiver_depth=zs[None, :]
    )
    path = np.stack(
        [path_rays.horizontal_distance, np.broadcast_to(zs, path_rays.horizontal_distance.shape)],
        axis=-1,
    )
    path = np.where(lit[:, None, None], path, np.nan)
    T = eig.travel_time
    fix = np.stack(
        [c_a * T * np.cos(eig.launch_angle), za + c_a * T * np.sin(eig.launch_angle)], -1
    )
    grid = np.linspace(xmax / n, xmax, n)
    curve = ocean.eigenray(profile, source_depth=za, receiver_depth=z, horizontal_distance=grid)
    return RayPicture(
        profile=profile, array_depth=za, array_speed=c_a, max_depth=zmax, max_range=xmax,
        fan_launch_angle=np.asarray(th, dtype=float).reshape(-1), fan_path=fan, fan_turned=turned,
        auv_depth=z, auv_horizontal_distance=X, eigenray_path=path,
        eigenray_launch_angle=eig.launch_angle, eigenray_travel_time=T,
        line_of_sight_angle=np.arctan2(z - za, X), straight_fix=fix, range_grid=grid,
        travel_time_error=curve.travel_time - np.hypot(grid, z - za) / c_a,
        angle_error=curve.launch_angle - np.arctan2(z - za, grid),
    )  # fmt: skip
