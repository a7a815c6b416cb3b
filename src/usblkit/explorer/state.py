"""The explorer's logic: scenario state -> the package's model calls -> data for the plots.

Plain Python (NumPy and the package's models only; no Bokeh), so every number the browser app
shows is computed here and tested without a browser (``tests/test_explorer_state.py``). The
Bokeh layout in :mod:`usblkit.explorer.app` only turns widget events into the edits below and
the frozen views returned here into data sources.

The state is a :class:`usblkit.scenario.Scenario`: every edit rebuilds it through the scenario
loader (:func:`usblkit.scenario.build` / :meth:`Scenario.with_overrides`), so a bad value raises
the same :class:`~usblkit.scenario.ScenarioError` as the CLI, and :func:`error_line` words it as
the CLI prints it. The saved TOML is that validated content (edge units), read back by the same
loader.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from usblkit import acoustics, analysis, fisher, montecarlo
from usblkit._types import FloatArray
from usblkit.scenario import Scenario, build, load_scenario, loads
from usblkit.usbl import MeasurementNoise

__all__ = [
    "Cancelled",
    "FormationView",
    "LinkView",
    "MonteCarloView",
    "PlanView",
    "UsvMap",
    "edit",
    "error_line",
    "formation_view",
    "link_view",
    "load_state",
    "monte_carlo",
    "move_vehicles",
    "plan_in_process",
    "plan_view",
    "save_state",
    "scenario_toml",
    "set_formation",
    "set_pose_heading",
    "usv_map",
]


def error_line(exc: BaseException) -> str:
    """The one line the CLI prints for a model or scenario error (``usblkit: error: ...``)."""
    return "usblkit: error: " + " ".join(str(exc).split())


def _elapsed_ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _phase_noise(sc: Scenario) -> float | fisher.SnrPhaseNoise:
    """sigma of the scenario: the constant [usbl].phase_noise_rad or the link-budget model."""
    if sc.usbl.sigma_model != "snr":
        return sc.usbl.phase_noise
    return fisher.SnrPhaseNoise(link=sc.link_budget(), n_samples=sc.usbl.snr_samples)


# -- edits: each returns a new, re-validated scenario --------------------------------------------
def edit(sc: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``{"section.key": value}`` in edge units (``sonar.frequency_khz``), re-validated."""
    return sc.with_overrides(overrides)


def move_vehicles(
    sc: Scenario,
    *,
    auv_xy: FloatArray | None = None,
    start_xy: tuple[float, float] | None = None,
    goal_xy: tuple[float, float] | None = None,
) -> Scenario:
    """The scenario with AUV surface positions (k, 2) [m] and/or USV start/goal (x, y) [m]."""
    data = sc.to_dict()
    if auv_xy is not None:
        xy = np.asarray(auv_xy, dtype=float).reshape(-1, 2)
        if xy.shape[0] != len(data["auv"]):
            raise ValueError(f"expected {len(data['auv'])} AUV positions; got {xy.shape[0]}")
        for table, (x, y) in zip(data["auv"], xy, strict=True):
            table["x_m"], table["y_m"] = float(x), float(y)
    for name, xy0 in (("start", start_xy), ("goal", goal_xy)):
        if xy0 is not None:
            pose = data["usv"].setdefault(name, {"heading_deg": 0.0})
            pose["x_m"], pose["y_m"] = float(xy0[0]), float(xy0[1])
    return build(data, source=sc.source)


def set_pose_heading(sc: Scenario, name: str, heading_deg: float) -> Scenario:
    """The scenario with the USV ``"start"`` or ``"goal"`` heading [deg, CCW from +x]."""
    data = sc.to_dict()
    pose = data["usv"].get(name)
    if pose is None:
        raise ValueError(f"the scenario has no [usv.{name}] pose")
    pose.pop("course_deg", None)
    pose["heading_deg"] = float(heading_deg)
    return build(data, source=sc.source)


def set_formation(
    sc: Scenario,
    *,
    m: int,
    azimuth_step_deg: float | None,
    depth_m: float,
    horizontal_distance_m: float,
) -> Scenario:
    """The [formation] panel: m, bearing step (None: optimal) [deg], depth [m], distance [m]."""
    data = sc.to_dict()
    f = data["formation"]
    f.update(m=m, depth_m=depth_m, horizontal_distance_m=horizontal_distance_m)
    f.pop("azimuth_step_deg", None)
    if azimuth_step_deg is not None:
        f["azimuth_step_deg"] = azimuth_step_deg
    return build(data, source=sc.source)


# -- views: frozen data for the plots -------------------------------------------------------------
@dataclass(frozen=True)
class PlanView:
    """The planned route (§3.4): polyline [m], length [m], circles r_k [m], r_c [m], timing [ms]."""

    route_x: FloatArray
    route_y: FloatArray
    length: float
    order: tuple[int, ...]
    centres: FloatArray  #: (k, 2) [m]
    radii: FloatArray  #: r_k = max(r̂_k, r_m, r_s) [m]
    r_m: float
    start: FloatArray  #: (x, y, heading) [m, m, rad]
    goal: FloatArray
    detection_range: float  #: r_c [m], Eq. (9)
    elapsed_ms: float


def plan_view(sc: Scenario) -> PlanView:
    """Plan the scenario's route (:func:`usblkit.analysis.plan_scenario`) and sample it."""
    t0 = time.perf_counter()
    route, r_m = analysis.plan_scenario(sc)
    poses = route.sample(sc.planner.sample_step)
    rc = sc.link_budget().detection_range()
    return PlanView(
        route_x=poses[:, 0],
        route_y=poses[:, 1],
        length=float(route.length),
        order=tuple(route.order),
        centres=np.asarray(route.centres, dtype=float),
        radii=np.asarray(route.radii, dtype=float),
        r_m=float(r_m),
        start=np.asarray(route.start, dtype=float),
        goal=np.asarray(route.goal, dtype=float),
        detection_range=rc,
        elapsed_ms=_elapsed_ms(t0),
    )


def _plan_child(sc: Scenario, conn: Any) -> None:
    try:
        conn.send((True, plan_view(sc)))
    except ValueError as exc:
        conn.send((False, str(exc)))
    finally:
        conn.close()


def plan_in_process(sc: Scenario, cancel: threading.Event, *, poll: float = 0.02) -> PlanView:
    """:func:`plan_view` in a child process, terminated as soon as ``cancel`` is set.

    For the heavy plans (m >= 6): the planner has no progress callback, so a thread could only
    be abandoned; a process can be stopped. The child comes from a ``forkserver`` (a clean
    process without the server's threads). Raises :class:`Cancelled`, or ``ValueError`` with
    the planner's message.
    """
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["usblkit.explorer.state"])  # children start with it imported
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_plan_child, args=(sc, send), daemon=True)
    proc.start()
    send.close()
    try:
        while not recv.poll(poll):
            if cancel.is_set():
                proc.terminate()
                raise Cancelled("planning cancelled")
            if not proc.is_alive() and not recv.poll(0):
                raise RuntimeError(f"the planning process died (exit code {proc.exitcode})")
        try:
            ok, value = recv.recv()
        except EOFError:
            raise RuntimeError(f"the planning process died (exit code {proc.exitcode})") from None
    finally:
        proc.join(timeout=5.0)
        recv.close()
    if not ok:
        raise ValueError(value)
    result: PlanView = value
    return result


@dataclass(frozen=True)
class UsvMap:
    """lg det J_m [lg(1/m⁴)] and ε_p [m] over USV positions x, y [m] for the scenario's AUVs.

    ``lg_det[i, j]`` and ``point_error[i, j]`` are at ``y[i]``, ``x[j]`` (image rows).
    """

    x: FloatArray
    y: FloatArray
    lg_det: FloatArray
    point_error: FloatArray
    usv_xy: FloatArray  #: the USV (start pose) [m]
    usv_lg_det: float
    usv_point_error: float
    elapsed_ms: float


def usv_map(sc: Scenario, *, n_points: int = 121, half_width: float | None = None) -> UsvMap:
    """J_m (Eqs. 21-27) of the scenario's AUVs (x, y, depth) for a grid of USV positions.

    The grid is centred on the AUVs' mean position, ``half_width`` [m] either side (default
    ``[formation].map_max_distance_m``); one vectorized :func:`usblkit.fisher.
    fisher_information` call over all grid points.
    """
    t0 = time.perf_counter()
    if not sc.auvs:
        raise ValueError("the scenario has no [[auv]] entries to map the bound of")
    auv = np.array([[a.x, a.y, a.depth] for a in sc.auvs], dtype=float)
    if np.any(auv[:, 2] <= 0.0):
        raise ValueError("the map needs every AUV below the surface (depth_m > 0)")
    w = sc.formation.map_max_distance if half_width is None else float(half_width)
    cx, cy = auv[:, :2].mean(axis=0)
    x = cx + np.linspace(-w, w, int(n_points))
    y = cy + np.linspace(-w, w, int(n_points))
    X, Y = np.meshgrid(x, y)
    sigma = _phase_noise(sc)
    array = sc.array()

    def info(usv_xy: FloatArray) -> FloatArray:
        return fisher.fisher_information(
            usv_xy,
            auv,
            array=array,
            phase_noise=sigma,
        )

    J = info(np.stack([X, Y], axis=-1))
    usv = np.array([sc.usv.start.x, sc.usv.start.y]) if sc.usv.start else np.array([cx, cy])
    J0 = info(usv)
    return UsvMap(
        x=x,
        y=y,
        lg_det=fisher.log10_det(J),
        point_error=fisher.point_error_bound(J),
        usv_xy=usv,
        usv_lg_det=float(fisher.log10_det(J0)),
        usv_point_error=float(fisher.point_error_bound(J0)),
        elapsed_ms=_elapsed_ms(t0),
    )


@dataclass(frozen=True)
class FormationView:
    """The [formation] ring (§3.3) and the optimum of the same m, p, z."""

    current: analysis.FormationSummary
    optimum: analysis.FormationSummary


def formation_view(sc: Scenario) -> FormationView:
    """F, det J_m and ε_p of the [formation] ring and of the optimal ring (SPEC §4)."""
    f = sc.formation
    phi = analysis.azimuths_from_step(f.m, f.azimuth_step)

    def summary(azimuths: FloatArray | None) -> analysis.FormationSummary:
        return analysis.formation_summary(
            f.m, horizontal_distance=f.horizontal_distance, depth=f.depth, array=sc.array(),
            phase_noise=sc.usbl.phase_noise, azimuths=azimuths,
        )  # fmt: skip

    return FormationView(current=summary(phi), optimum=summary(None))


@dataclass(frozen=True)
class LinkView:
    """Link budget (Eqs. 1-9) and sigma_phi from the SNR at the [formation] slant range."""

    summary: Mapping[str, Any]  #: :func:`usblkit.analysis.link_budget_summary`
    slant_range: float  #: S = sqrt(p² + z²) of the [formation] panel [m]
    snr_db: float  #: echo SNR at S (DT = 0) [dB]
    phase_noise: float | None  #: sigma_phi from the SNR [rad]; None when out of the model's range
    phase_noise_message: str  #: why sigma_phi is None ("" otherwise)


def link_view(sc: Scenario) -> LinkView:
    """r_c, NL and sigma_phi = sqrt(2 / (N 10^(SNR/10))) at the formation's slant range."""
    S = math.hypot(sc.formation.horizontal_distance, sc.formation.depth)
    snr = float(sc.link_budget().signal_to_noise_ratio(max(S, 1e-9)))
    try:
        sigma: float | None = float(
            acoustics.phase_noise_from_snr(snr, n_samples=sc.usbl.snr_samples)
        )
        msg = ""
    except ValueError as exc:
        sigma, msg = None, " ".join(str(exc).split())
    return LinkView(analysis.link_budget_summary(sc), S, snr, sigma, msg)


class Cancelled(Exception):
    """A Monte Carlo run stopped by its cancel event."""


@dataclass(frozen=True)
class MonteCarloView:
    """ε̂_p [m] with its standard error next to the bound sqrt(tr J⁻¹) [m] over p [m]."""

    horizontal_distance: FloatArray
    point_error: FloatArray
    point_error_std_error: FloatArray
    bound: FloatArray
    n_failed: int
    m: int
    depth: float
    estimator: str
    samples: int
    elapsed_ms: float


def monte_carlo(
    sc: Scenario,
    *,
    progress: Callable[[int, int], None] | None = None,
    cancel: threading.Event | None = None,
    chunk_size: int = 65_536,
) -> MonteCarloView:
    """:func:`usblkit.montecarlo.run_trials` for the [formation] ring (m, bearings, depth).

    Over [montecarlo].horizontal_distances_m with its samples, estimator and seed. ``progress``
    gets (done, total) samples after each chunk; setting ``cancel`` stops the run at the next
    chunk with :class:`Cancelled` (``chunk_size`` does not change the result).
    """
    t0 = time.perf_counter()
    f, mc = sc.formation, sc.montecarlo

    def relay(done: int, total: int) -> None:
        if cancel is not None and cancel.is_set():
            raise Cancelled("Monte Carlo cancelled")
        if progress is not None:
            progress(done, total)

    res = montecarlo.run_trials(
        montecarlo.TrialGeometry.ring(
            np.asarray(mc.horizontal_distances, dtype=float),
            f.depth,
            azimuths=analysis.azimuths_from_step(f.m, f.azimuth_step),
        ),
        array=sc.array(),
        noise=MeasurementNoise(phase=sc.usbl.phase_noise),
        estimator=mc.estimator,
        design=montecarlo.TrialDesign(n_samples=mc.samples, seed=mc.seed, chunk_size=chunk_size),
        progress=relay,
    )
    return MonteCarloView(
        horizontal_distance=np.asarray(res.horizontal_distance, dtype=float),
        point_error=np.asarray(res.point_error, dtype=float),
        point_error_std_error=np.asarray(res.point_error_std_error, dtype=float),
        bound=np.asarray(res.bound_point_error, dtype=float),
        n_failed=int(np.sum(res.n_failed)),
        m=f.m,
        depth=f.depth,
        estimator=mc.estimator,
        samples=mc.samples,
        elapsed_ms=_elapsed_ms(t0),
    )


# -- save and load ------------------------------------------------------------------------------
def scenario_toml(sc: Scenario) -> str:
    """The validated scenario content (edge units) as TOML text (tomli-w)."""
    import tomli_w  # the [explore] extra

    head = "# Saved by `usblkit explore`; check with `usblkit scenario validate FILE`.\n"
    return head + tomli_w.dumps(sc.to_dict())


def save_state(sc: Scenario, path: str | Path) -> Path:
    """Write :func:`scenario_toml` to ``path`` atomically (temporary file, then rename)."""
    path = Path(path).expanduser()
    if path.suffix != ".toml":
        raise ValueError(f"save path {str(path)!r}: the file must end in .toml")
    text = scenario_toml(sc)
    loads(text, source=str(path))  # never write what the loader would refuse
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_state(name_or_path: str | Path | None = None, *, text: str | None = None) -> Scenario:
    """A preset name or TOML file (:func:`usblkit.scenario.load_scenario`), or TOML ``text``."""
    if text is not None:
        return loads(text, source="<uploaded>")
    return load_scenario("paper" if name_or_path is None else name_or_path)
