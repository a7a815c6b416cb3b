"""``usblkit simulate``: a whole mission in time (usblkit.mission): CSV, figure and GIF."""

from __future__ import annotations

import csv
import io
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from usblkit.cli import _common as c
from usblkit.cli import _field, _options
from usblkit.cli._progress import working
from usblkit.vocab import LOG_FORMATS, writable_log_formats

if TYPE_CHECKING:
    from usblkit import mission


def _csv(header: list[str], columns: list[list[str]]) -> str:
    """CSV text (``\\n`` line ends) of equal-length columns of fields, a row per entry."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(zip(*columns, strict=True))
    return buf.getvalue()


def _g(values: Any) -> list[str]:
    """The fields of ``values`` (flattened): ``{:.9g}``, empty where not finite."""
    import numpy as np

    v = np.asarray(values, dtype=float).ravel()
    out = list(map("{:.9g}".format, v.tolist()))
    for i in np.flatnonzero(~np.isfinite(v)).tolist():
        out[i] = ""
    return out


def _names(names: Any, index: Any) -> list[str]:
    """``names[index]`` for every entry of ``index`` (flattened)."""
    import numpy as np

    return [str(names[i]) for i in np.asarray(index, dtype=int).ravel().tolist()]


def _ints(values: Any) -> list[str]:
    import numpy as np

    return [str(v) for v in np.asarray(values, dtype=int).ravel().tolist()]


def tracks_csv(r: mission.MissionResult) -> str:
    """One row per step and AUV: truth, estimate, covariance, PCRLB, dead reckoning, status."""
    import numpy as np

    from usblkit import mission

    header = [
        "time_s", "auv", "name", "true_x_m", "true_y_m", "depth_m", "est_x_m", "est_y_m",
        "est_drift_x_m_s", "est_drift_y_m_s", "sigma_x_m", "sigma_y_m", "cov_xy_m2",
        "pcrlb_sigma_x_m", "pcrlb_sigma_y_m", "dr_x_m", "dr_y_m", "nees", "status",
    ]  # fmt: skip
    T, m = r.status.shape
    auv = np.broadcast_to(np.arange(m), (T, m))
    P, B = r.covariance, r.pcrlb
    with np.errstate(invalid="ignore"):  # a negative variance is written empty, as NaN
        columns = [
            _g(np.broadcast_to(r.times[:, None], (T, m))), _ints(auv), _names(r.names, auv),
            *(_g(r.true_position[..., i]) for i in range(r.true_position.shape[-1])),
            *(_g(r.estimate[..., i]) for i in range(r.estimate.shape[-1])),
            _g(np.sqrt(P[..., 0, 0])), _g(np.sqrt(P[..., 1, 1])), _g(P[..., 0, 1]),
            _g(np.sqrt(B[..., 0, 0])), _g(np.sqrt(B[..., 1, 1])),
            *(_g(r.dr_position[..., i]) for i in range(r.dr_position.shape[-1])),
            _g(r.nees()), _names(mission.STATUS_NAMES, r.status),
        ]  # fmt: skip
    return _csv(header, columns)


def slots_csv(r: mission.MissionResult) -> str:
    """One row per TDMA slot."""
    from usblkit import mission

    header = [
        "auv", "name", "step", "start_s", "reply_s", "end_s", "outcome", "slant_range_m",
        "echo_margin_db", "phase_sigma_rad",
    ]  # fmt: skip
    columns = [
        _ints(r.slot_auv), _names(r.names, r.slot_auv), _ints(r.slot_step), _g(r.slot_start),
        _g(r.slot_reply), _g(r.slot_end), _names(mission.STATUS_NAMES, r.slot_outcome),
        _g(r.slot_range), _g(r.slot_echo_margin), _g(r.slot_sigma),
    ]  # fmt: skip
    return _csv(header, columns)


def usv_csv(r: mission.MissionResult) -> str:
    """The USV's pose per step."""
    columns = [_g(r.times), *(_g(r.usv_pose[:, i]) for i in range(3))]
    return _csv(["time_s", "x_m", "y_m", "heading_rad"], columns)


SIM_FILES = (
    "mission_tracks.csv", "mission_slots.csv", "mission_usv.csv", "mission.png", "mission.gif",
    "mission.json",
)  # fmt: skip
GEO_FILES = ("mission.geojson", "mission.kml")  # with a geodetic origin


class SimulateFormat(StrEnum):
    """What ``simulate`` prints: a table, the JSON summary, or the mission as GeoJSON."""

    table = "table"
    json = "json"
    geojson = "geojson"


def _write(folder: Path, result: mission.MissionResult, *, frames: int, title: str) -> None:
    from usblkit.figures._common import save_figure
    from usblkit.figures.mission import animate_mission, plot_mission

    c.atomic_write_text(folder / "mission_tracks.csv", tracks_csv(result))
    c.atomic_write_text(folder / "mission_slots.csv", slots_csv(result))
    c.atomic_write_text(folder / "mission_usv.csv", usv_csv(result))
    fig = plot_mission(result, title=title)
    save_figure(fig, folder / "mission.png")
    animate_mission(result, folder / "mission.gif", frames=frames)


@c.guarded
def simulate(
    scenario: c.ScenarioOpt = "paper",
    duration_s: Annotated[float | None, _options.opt("--duration-s", "mission.duration_s")] = None,
    seed: c.SeedOpt = None,
    out: c.OutOpt = None,
    force: c.ForceOpt = False,
    fmt: Annotated[
        SimulateFormat, typer.Option("--format", "-f", help="Print a table, JSON or GeoJSON.")
    ] = SimulateFormat.table,
    frames: Annotated[
        int, typer.Option("--frames", min=2, max=2000, help="Frames of the GIF animation, 2..2000.")
    ] = 60,
    sound_speed_profile: _options.ProfileOpt = None,
    ekf_ray_model: _options.RayModelOpt = None,
    log_format: Annotated[
        _field.LogWriteChoice | None,
        typer.Option(
            "--log-format",
            help="Also write the mission as a field log (needs --out), with its truth table: "
            f"{LOG_FORMATS.describe(writable_log_formats())}.",
        ),
    ] = None,
    origin_latitude: _field.OriginLatOpt = None,
    origin_longitude: _field.OriginLonOpt = None,
    guidance: _options.GuidanceOpt = None,
    formation_policy: _options.FormationPolicyOpt = None,
) -> None:
    """Simulate a mission in time: moving formation, USV guidance, TDMA USBL fixes, EKF, PCRLB."""
    from usblkit import budget

    sc = c.scenario_with(scenario, _options.given(simulate, locals()))
    if not sc.auvs:
        raise ValueError(f"scenario {sc.name!r} has no [[auv]] entries; a mission needs them")
    m = sc.mission
    cost = budget.mission_cost(
        duration=m.duration, time_step=m.time_step, n_auvs=len(sc.auvs),
        knob="--duration-s (or [mission].time_step_s)",
    )  # fmt: skip
    budget.check(cost, force=force)
    origin = _field.resolve_origin(sc, origin_latitude, origin_longitude)
    if fmt is SimulateFormat.geojson:
        _field.require_origin(origin, "--format geojson")
    if log_format is not None:
        _field.require_origin(origin, "--log-format")
        if out is None:
            raise ValueError("--log-format writes a file: give --out")
    files = list(SIM_FILES)
    if origin is not None:
        files += GEO_FILES
    if log_format is not None:
        files += [_field.log_file_name(log_format.value), "mission_log_truth.csv"]
    run = c.Run.prepare("simulate", out, force=force, files=files)
    used_seed = sc.mission.seed if seed is None else seed

    from usblkit import mission

    with working("simulating the mission", unit="steps") as step:
        result = mission.simulate_scenario(sc, seed=used_seed, progress=step)
    summary = result.summary()
    data: dict[str, Any] = {
        "scenario": sc.name,
        "summary": summary,
        "provenance": run.provenance(sc, seed=used_seed),
    }
    geo_text = kml_text = None
    if origin is not None and (out is not None or fmt is SimulateFormat.geojson):
        from usblkit.formats import geojson, kml
        from usblkit.formats.missionlog import mission_features

        feats = mission_features(result, origin=origin, circle_radius=sc.mission.circle_radius)
        geo_text = geojson.dumps(feats, metadata=data["provenance"])
        if out is not None:
            kml_text = kml.dumps(feats, name=f"Mission: {sc.name}, seed {used_seed}")
    if out is not None:
        data["files"] = [str(out / f) for f in files]

    def write(tmp: Path) -> None:
        _write(tmp, result, frames=frames, title=f"Mission: {sc.name}, seed {used_seed}")
        if geo_text is not None and kml_text is not None:
            c.atomic_write_text(tmp / "mission.geojson", geo_text)
            c.atomic_write_text(tmp / "mission.kml", kml_text)
        if log_format is not None:
            _field.write_mission_log(
                tmp, result, sc, origin=origin, fmt=log_format.value, seed=used_seed
            )

    run.write(write, "mission.json", data, label="writing the outputs")

    def table() -> None:
        s = summary
        rows = [
            ("scenario", sc.name),
            ("guidance / formation", f"{sc.mission.guidance} / {sc.mission.formation_policy}"),
            ("duration", f"{s['duration_s']:g} s at {s['time_step_s']:g} s steps"),
            ("AUVs / interrogations / fixes", f"{s['auvs']} / {s['slots']} / {s['fixes']}"),
            ("fix rate", f"{100.0 * s['fix_rate']:.1f} %"),
            ("route plans", str(s["replans"])),
            ("RMS error (all AUVs)", f"{s['rms_error_m']:.3f} m"),
            ("95th percentile error", f"{s['p95_error_m']:.3f} m"),
            ("PCRLB RMS", f"{s['pcrlb_rms_m']:.3f} m"),
            ("dead reckoning RMS error", f"{s['dead_reckoning_rms_error_m']:.2f} m"),
            ("mean NEES (2 dof)", f"{s['mean_nees']:.3f}"),
            (
                "NEES 95 % interval (N_eff)",
                "{:.3f} … {:.3f} ({:.0f})".format(
                    *s["nees_chi2_95_interval_effective_samples"], s["nees_effective_samples"]
                ),
            ),
        ]
        if sc.at_sea:
            rows.insert(1, ("at sea", f"profile {sc.sound_speed_profile().name}, "
                                      f"EKF rays {sc.mission.ekf_ray_model}"))  # fmt: skip
        for a in s["per_auv"]:
            rows.append(
                (
                    f"{a['name']}: RMS error / p95 / PCRLB",
                    f"{a['rms_error_m']:.3f} / {a['p95_error_m']:.3f} / {a['pcrlb_rms_m']:.3f} m",
                )
            )
        if out is not None:
            rows.append(("outputs", str(out)))
        c.print_table("Mission simulation", rows)

    if fmt is SimulateFormat.geojson and geo_text is not None:
        typer.echo(geo_text, nl=False)
        return
    c.emit(data, c.OutputFormat(fmt.value), table)


__all__ = ["simulate", "slots_csv", "tracks_csv", "usv_csv"]
