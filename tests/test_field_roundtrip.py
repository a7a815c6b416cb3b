"""Round trip: `usblkit simulate --log-format` writes a field log, `usblkit track` recovers the
tracks; the smoother beats the filter and both are consistent with their covariances.

The AUVs of these runs do not circle (``circle_radius_m = 0``): each follows the formation at
constant velocity, which is the tracker's constant-velocity model with q = 0, so consistency is
a property the chain must have. (With circling AUVs the model is wrong; docs/field.md.)
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from _format_checks import kml_schema_errors
from usblkit import filtering, geodesy, mission, tracking
from usblkit.cli import app
from usblkit.cli._field import LOG_START, log_rng
from usblkit.formats import fieldlog, missionlog
from usblkit.formats.logwriter import LogSettings
from usblkit.scenario import load_scenario

runner = CliRunner()
ORIGIN_ARGS = ["--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"]
ORIGIN = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)
TRANSIENT = 5  # innovations after the prior (velocity sigma 2 m/s against 0.5 m/s) left out


def straight_scenario(tmp_path: Path, duration: float) -> Path:
    text = (resources.files("usblkit") / "presets" / "paper.toml").read_text()
    text = text.replace("circle_radius_m = 5.0", "circle_radius_m = 0.0")
    text = text.replace("duration_s = 7200.0", f"duration_s = {duration}")
    assert "circle_radius_m = 0.0" in text
    path = tmp_path / "straight.toml"
    path.write_text(text)
    return path


def join_truth(track_csv: Path, truth_csv: Path) -> dict[str, dict[str, np.ndarray]]:
    rows = np.genfromtxt(track_csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    truth = np.genfromtxt(truth_csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    out = {}
    for target in np.unique(rows["target"]):
        r = rows[rows["target"] == target]
        t = truth[truth["target"] == target]
        i = np.clip(np.searchsorted(t["time_s"], r["time_s"] - 0.006), 0, len(t) - 1)
        assert np.all(np.abs(t["time_s"][i] - r["time_s"]) < 0.006)  # hhmmss.ss in PSIMSSB
        true = np.column_stack([t["true_east_m"][i], t["true_north_m"][i]])
        est = {}
        for kind in ("fix", "filtered", "smoothed"):
            est[kind] = np.column_stack([r[f"{kind}_east_m"], r[f"{kind}_north_m"]]) - true
        for kind in ("filtered", "smoothed"):
            se, sn, c = (r[f"{kind}_{k}"] for k in ("sigma_east_m", "sigma_north_m", "cov_en_m2"))
            est[f"{kind}_P"] = np.stack([np.stack([se**2, c], -1), np.stack([c, sn**2], -1)], -2)
        out[str(target)] = est
    return out


@pytest.mark.parametrize(
    ("fmt", "log_name"),
    [
        ("nmea", "mission.nmea"),
        # the same chain through EvoLogics frames; that reader and writer have fast tests of
        # their own (test_fieldlog, test_tracking), so the whole CLI run is in the slow tier
        pytest.param("evologics", "mission_evologics.log", marks=pytest.mark.slow),
    ],
)
def test_simulate_log_then_track(tmp_path: Path, fmt: str, log_name: str) -> None:
    sc = straight_scenario(tmp_path, 300.0)
    out = tmp_path / "sim"
    res = runner.invoke(
        app,
        ["simulate", "-s", str(sc), "--seed", "3", "--log-format", fmt, "--out", str(out),
         "--frames", "2", "-f", "json", *ORIGIN_ARGS],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    log = (out / log_name).read_text()
    assert kml_schema_errors((out / "mission.kml").read_text()) == ""
    kml_root = ET.fromstring((out / "mission.kml").read_bytes())
    marks = kml_root.findall("{http://www.opengis.net/kml/2.2}Document/"
                             "{http://www.opengis.net/kml/2.2}Placemark")  # fmt: skip
    assert len(marks) > 10
    talkers = {line[:6] for line in log.splitlines() if line.startswith("$")}
    assert {"$GNGGA", "$GNRMC", "$HEHDT", "$HETHS"} <= talkers
    assert ("$PSIMS" in talkers) == (fmt == "nmea")
    trk = tmp_path / "trk"
    res = runner.invoke(
        app,
        ["track", str(out / log_name), "--format", fmt, "--out", str(trk), "--print", "json",
         "--acceleration-psd", "0", *ORIGIN_ARGS],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    data = res.stdout
    assert "skipped" in data  # the simulated faults were met and counted
    errors = join_truth(trk / "track.csv", out / "mission_log_truth.csv")
    assert len(errors) == 3
    for est in errors.values():
        rms = {
            k: math.sqrt(np.mean(np.sum(est[k] ** 2, -1))) for k in ("fix", "filtered", "smoothed")
        }
        assert rms["smoothed"] < rms["filtered"] < rms["fix"]


def consistency(seeds: range, duration: float) -> dict[str, np.ndarray]:
    """Run mission -> log -> reader -> tracker per seed; NEES (per track, time-averaged) and the
    pooled normalised innovations."""
    sc = load_scenario("paper").with_overrides(
        {"mission.circle_radius_m": 0.0, "mission.duration_s": duration}
    )
    arr = sc.array()
    nf, ns, nis, ef, es = [], [], [], [], []
    for seed in seeds:
        res = mission.simulate_scenario(sc, seed=seed)
        rng = log_rng(seed)
        fx = missionlog.mission_fixes(res, array=arr, range_noise=None, rng=rng)
        log = LogSettings("nmea", LOG_START, corrupt_fraction=missionlog.CORRUPT_FRACTION)
        lines = missionlog.mission_log(
            res, fx, settings=log, origin=ORIGIN, usv_speed=sc.usv.speed, rng=rng
        )
        series, *_ = fieldlog.usbl_fixes(fieldlog.read_log(lines, fmt="nmea"), origin=ORIGIN)
        for k, s in enumerate(series):
            f, sm = tracking.track_fixes(s.time, s.east_north, s.sigma, acceleration_psd=0.0)
            m = fx.auv == k
            tt = s.time - LOG_START.timestamp()
            truth = np.column_stack([np.interp(tt, fx.time[m], fx.true_xy[m, j]) for j in (0, 1)])
            e_f, e_s = f.filtered_mean[:, :2] - truth, sm.mean[:, :2] - truth
            nf.append(filtering.nees(e_f, f.filtered_covariance[:, :2, :2]).mean())
            ns.append(filtering.nees(e_s, sm.covariance[:, :2, :2]).mean())
            nu = s.east_north[1:] - f.predicted_mean[1:, :2]
            S = f.predicted_covariance[1:, :2, :2] + s.sigma[1:, None, None] ** 2 * np.eye(2)
            nis.append(filtering.nees(nu, S)[TRANSIENT:])
            ef.append(np.mean(np.sum(e_f**2, -1)))
            es.append(np.mean(np.sum(e_s**2, -1)))
    return {
        "nees_filtered": np.array(nf),
        "nees_smoothed": np.array(ns),
        "nis": np.concatenate(nis),
        "mse_filtered": np.array(ef),
        "mse_smoothed": np.array(es),
    }


def check_consistency(c: dict[str, np.ndarray]) -> None:
    # time-averaged NEES of independent tracks: mean 2 (2 dof), within 4 standard errors
    for key in ("nees_filtered", "nees_smoothed"):
        v = c[key]
        assert abs(v.mean() - 2.0) < 4.0 * v.std(ddof=1) / math.sqrt(v.size), key
    # innovations of a consistent filter are white chi2(2): mean 2, SE 2 / sqrt(n)
    nis = c["nis"]
    assert abs(nis.mean() - 2.0) < 4.0 * 2.0 / math.sqrt(nis.size)
    assert np.all(c["mse_smoothed"] < c["mse_filtered"])


def test_round_trip_is_consistent() -> None:
    check_consistency(consistency(range(4), 400.0))


@pytest.mark.slow
def test_round_trip_is_consistent_many_seeds() -> None:
    check_consistency(consistency(range(16), 900.0))
