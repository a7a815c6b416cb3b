"""The paper's derived datasets, computed once for the CLI and the report (Figs. 3, 5, 6, 8, 9).

Thin compositions of :mod:`usblkit.fisher` and :mod:`usblkit.formation`: the lg det J_m map of a
ring formation over horizontal distance and depth (Fig. 5 of [1]), lg det J_m over distance and
formation angle theta (Figs. 8, 9), the summary of an optimal formation (Fig. 3, §3.3) and the
scenario's planned route with its r_m policy (Fig. 6, §3.4). NumPy only; no plotting.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from usblkit import acoustics, budget, fisher, formation, montecarlo, planning
from usblkit._types import ArrayLike, FloatArray
from usblkit._validation import as_float_array, check_positive, check_range
from usblkit.scenario import Scenario
from usblkit.usbl import MeasurementNoise, UsblArray

__all__ = [
    "FimMap",
    "FormationSummary",
    "ThetaSweep",
    "azimuths_from_step",
    "fim_map",
    "formation_summary",
    "link_budget_summary",
    "plan_scenario",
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
