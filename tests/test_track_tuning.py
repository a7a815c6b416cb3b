"""Self-tuned process noise, the cross-validation identity, far-origin tracks, example NEES."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pyproj
import pytest
from typer.testing import CliRunner

from test_tracking import simulate_cv
from usblkit import filtering, geodesy, smoothing, tracking
from usblkit.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def test_leave_one_out_identity_against_rerunning_the_smoother():
    """e_k = R C⁻¹ r_k equals z_k minus the smoother run without fix k (independent re-run)."""
    rng = np.random.default_rng(5)
    t, _, z = simulate_cv(rng, 30, 0.05, 1.5)
    sg = np.full(t.size, 1.5)
    _, f = tracking._batched_filter(t, z, sg, np.ones(t.size, bool), np.array([0.05]), 2.0)
    sm = smoothing.rts_smoother(f)
    r = z - sm.mean[0, :, :2]
    C = sg[:, None, None] ** 2 * np.eye(2) - sm.covariance[0, :, :2, :2]
    e = sg[:, None] ** 2 * np.linalg.solve(C, r[..., None])[..., 0]
    F, Q = smoothing.constant_velocity(np.diff(t), acceleration_psd=0.05)
    R = sg[:, None, None] ** 2 * np.eye(2)
    m0, P0 = tracking._prior(z, sg, 2.0)
    for k in (1, 7, 15, 29):
        ok = np.ones(t.size, bool)
        ok[0] = ok[k] = False
        fk = smoothing.kalman_filter(
            z,
            available=ok,
            model=smoothing.StateSpaceModel(F, Q, tracking._H, R),
            prior_mean=m0,
            prior_covariance=P0,
        )
        held_out = z[k] - smoothing.rts_smoother(fk).mean[k, :2]
        np.testing.assert_allclose(e[k], held_out, atol=1e-8)


@pytest.mark.parametrize("method", ["cv", "ml"])
@pytest.mark.parametrize("q_true", [1e-3, 1e-1])
def test_q_recovered_when_the_model_is_right(method, q_true):
    rng = np.random.default_rng(11)
    got = []
    for _ in range(4):
        t, _, z = simulate_cv(rng, 400, q_true, 1.0)
        got.append(tracking.estimate_acceleration_psd(t, z, np.ones(t.size), method=method))
    assert abs(np.log10(np.exp(np.mean(np.log(got)))) - np.log10(q_true)) < math.log10(1.6)


def test_nis_interval_is_the_chi2_of_the_sum():
    lo, hi = tracking.nis_interval(100)
    from scipy import stats

    assert (lo, hi) == pytest.approx(tuple(stats.chi2.ppf([0.025, 0.975], 200) / 100))


def _nees_of_track_csv(path: Path) -> tuple[float, int]:
    """Mean NEES of the smoothed track of `track` against the example's truth file (the truth
    in the scenario's frame at 43.1 N, 5.4 E, put through pyproj to latitude/longitude)."""
    truth = list(
        csv.DictReader(io.StringIO((ROOT / "examples" / "field_survey_truth.csv").read_text()))
    )
    o = geodesy.GeodeticOrigin.from_degrees(43.1, 5.4)
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    lat = np.radians([float(r["smoothed_latitude_deg"]) for r in rows])
    lon = np.radians([float(r["smoothed_longitude_deg"]) for r in rows])
    est = geodesy.local_from_geodetic(lat, lon, origin=o)
    tt = np.array([float(r["time_s"]) for r in rows])
    tg = np.array([r["target"] for r in rows])
    P = np.array(
        [
            [
                [float(r["smoothed_sigma_east_m"]) ** 2, float(r["smoothed_cov_en_m2"])],
                [float(r["smoothed_cov_en_m2"]), float(r["smoothed_sigma_north_m"]) ** 2],
            ]
            for r in rows
        ]
    )
    T = np.array([float(r["time_s"]) for r in truth])
    G = np.array([r["target"] for r in truth])
    X = np.array([[float(r["true_east_m"]), float(r["true_north_m"])] for r in truth])
    nees = []
    for name in np.unique(tg):
        m, n = tg == name, G == name
        true = np.column_stack([np.interp(tt[m], T[n], X[n, j]) for j in range(2)])
        nees.append(filtering.nees(est[m] - true, P[m]))
    v = np.concatenate(nees)
    return float(v.mean()), v.size


def test_shipped_example_is_nees_consistent_with_the_defaults(tmp_path):
    """The docs' command `usblkit track examples/field_survey.nmea --out track/`, defaults."""
    res = runner.invoke(
        app,
        [
            "track",
            str(ROOT / "examples" / "field_survey.nmea"),
            "--out",
            str(tmp_path / "track"),
            "--print",
            "json",
        ],
    )
    assert res.exit_code == 0, res.output
    mean, n = _nees_of_track_csv(tmp_path / "track" / "track.csv")
    lo, hi = tracking.nis_interval(n)
    assert lo <= mean <= hi, (mean, lo, hi)
    data = json.loads((tmp_path / "track" / "track.json").read_text())
    assert all(t["acceleration_psd_estimated"] for t in data["targets"])
    assert "cross-validation" in data["process_noise"]


@pytest.mark.parametrize("distance_km", [1.0, 10.0, 100.0, 300.0])
def test_far_origin_track_agrees_with_pyproj(tmp_path, distance_km):
    """A stationary target logged in latitude/longitude, the frame's origin ``distance_km``
    away: the smoothed latitude/longitude equal the fix's to 1 mm (pyproj.Geod distance)."""
    geod = pyproj.Geod(ellps="WGS84")
    lon0, lat0 = 5.4, 43.1
    lon, lat, _ = geod.fwd(lon0, lat0, 57.0, distance_km * 1e3)
    rows = ["time_s,target,latitude_deg,longitude_deg,depth_m,sigma_m"]
    rows += [f"{k * 4.0:.1f},T1,{lat:.12f},{lon:.12f},800,3" for k in range(20)]
    log = tmp_path / "far.csv"
    log.write_text("\n".join(rows) + "\n")
    res = runner.invoke(
        app,
        [
            "track",
            str(log),
            "--format",
            "csv",
            "--out",
            str(tmp_path / "o"),
            "--origin-latitude-deg",
            str(lat0),
            "--origin-longitude-deg",
            str(lon0),
            "--acceleration-psd",
            "0.01",
        ],
    )
    assert res.exit_code == 0, res.output
    out = list(csv.DictReader(io.StringIO((tmp_path / "o" / "track.csv").read_text())))
    la = np.array([float(r["smoothed_latitude_deg"]) for r in out])
    lo = np.array([float(r["smoothed_longitude_deg"]) for r in out])
    _, _, d = geod.inv(np.full(la.size, lon), np.full(la.size, lat), lo, la)
    assert np.max(np.abs(d)) <= 1e-3


def test_far_relative_fix_against_an_independent_pipeline():
    """A relative PSIMSSB offset at a ship 100 km from the origin: the fix is the point at that
    east-north offset in the ship's own frame (EPSG:4978 + a hand-written rotation)."""
    from functools import reduce

    from usblkit.formats import fieldlog

    def ck(b):
        return f"${b}*{reduce(lambda a, c: a ^ ord(c), b, 0):02X}"

    geod = pyproj.Geod(ellps="WGS84")
    lon_s, lat_s, _ = geod.fwd(5.4, 43.1, 30.0, 100e3)

    def dm(v, w):
        d = int(abs(v))
        return f"{d:0{w}d}{(abs(v) - d) * 60:09.6f}"

    lines = [
        ck(f"GPGGA,1200{s:02d}.00,{dm(lat_s, 2)},N,{dm(lon_s, 3)},E,4,12,0.8,0.0,M,,M,,")
        for s in range(3)
    ]
    lines.insert(2, ck("PSIMSSB,120001.00,B01,A,,C,N,M,300.00,400.00,800.00,1.00,N,,"))
    log = fieldlog.read_log(lines, fmt="nmea")
    o = geodesy.GeodeticOrigin.from_degrees(43.1, 5.4)
    (s,), *_ = fieldlog.usbl_fixes(log, origin=o)
    ll_ship = log.gnss_latlon[0]
    to_ecef = pyproj.Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    p, l = ll_ship
    rot = np.array(
        [
            [-math.sin(l), math.cos(l), 0.0],
            [-math.sin(p) * math.cos(l), -math.sin(p) * math.sin(l), math.cos(p)],
            [math.cos(p) * math.cos(l), math.cos(p) * math.sin(l), math.sin(p)],
        ]
    )
    x0 = np.array(to_ecef.transform(math.degrees(l), math.degrees(p), 0.0))
    xt = x0 + rot.T @ np.array([400.0, 300.0, 0.0])
    lon_t, lat_t, _ = to_ecef.transform(*xt, direction="INVERSE")
    want = geodesy.local_from_geodetic(math.radians(lat_t), math.radians(lon_t), origin=o)
    np.testing.assert_allclose(s.east_north[0], want, atol=1e-3)
