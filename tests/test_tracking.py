"""Filter + RTS smoother on USBL fixes: consistency (NEES) on the model's own process, the
smoother's gain over the filter, and `usblkit track` through the CLI."""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from _format_checks import check_rfc7946, geojson_errors
from usblkit import filtering, geodesy, smoothing, tracking
from usblkit.cli import app
from usblkit.formats.logwriter import LoggedFix, LogSettings, UsvTrack, write_log

runner = CliRunner()


def simulate_cv(rng, n, q, sigma):
    """Truth from the constant-velocity model itself (exact discretisation) + fixes."""
    t = np.cumsum(rng.uniform(2.0, 6.0, n))
    F, Q = smoothing.constant_velocity(np.diff(t), acceleration_psd=q)
    x = np.zeros((n, 4))
    x[0] = [0.0, 0.0, *rng.normal(0.0, 1.0, 2)]
    L = np.linalg.cholesky(Q + 1e-15 * np.eye(4))
    for k in range(n - 1):
        x[k + 1] = F[k] @ x[k] + L[k] @ rng.normal(size=4)
    z = x[:, :2] + sigma * rng.normal(size=(n, 2))
    return t, x, z


def test_filter_and_smoother_are_consistent_and_the_smoother_wins():
    rng = np.random.default_rng(2024)
    q, sigma, runs, n = 1e-3, 1.5, 60, 120
    nf, ns, ef, es = [], [], [], []
    for _ in range(runs):
        t, x, z = simulate_cv(rng, n, q, sigma)
        # the prior (first fix, velocity sigma 1 m/s) is then exact
        f, s = tracking.track_fixes(t, z, np.full(n, sigma), acceleration_psd=q, speed_sigma=1.0)
        err_f = x[:, :2] - f.filtered_mean[:, :2]
        err_s = x[:, :2] - s.mean[:, :2]
        nf.append(filtering.nees(err_f, f.filtered_covariance[:, :2, :2]).mean())
        ns.append(filtering.nees(err_s, s.covariance[:, :2, :2]).mean())
        ef.append(np.mean(err_f**2))
        es.append(np.mean(err_s**2))
    for v in (np.array(nf), np.array(ns)):  # mean NEES of 2-dof errors: 2, within 4 SE
        assert abs(v.mean() - 2.0) < 4.0 * v.std(ddof=1) / math.sqrt(runs)
    assert np.mean(es) < 0.8 * np.mean(ef)


def _log(tmp_path: Path, fmt: str, rng) -> tuple[Path, np.ndarray, float]:
    origin = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)
    t = np.arange(0.0, 600.0, 1.0)
    usv = np.column_stack([50.0 * np.cos(t / 60.0), 50.0 * np.sin(t / 60.0)])
    ll = geodesy.geodetic_from_enu(np.column_stack([usv, np.zeros(t.size)]), origin=origin)
    heading = geodesy.heading_from_yaw(t / 60.0 + math.pi / 2)
    tf = np.arange(1.3, 599.0, 3.0)
    auv = np.column_stack([0.5 * tf, 0.2 * tf])  # a straight AUV track
    usv_f = np.column_stack([np.interp(tf, t, usv[:, 0]), np.interp(tf, t, usv[:, 1])])
    noisy = auv + 1.0 * rng.normal(size=auv.shape)
    fixes = [
        LoggedFix(float(ti), 5, *(p - u), 300.0, 1.0, 310.0)
        for ti, p, u in zip(tf, noisy, usv_f, strict=True)
    ]
    lines = write_log(
        settings=LogSettings(fmt, dt.datetime(2026, 6, 1, 8, tzinfo=dt.UTC)),
        usv=UsvTrack(t, ll[:, :2], heading, 0.83), fixes=fixes, rng=rng,
    )  # fmt: skip
    path = tmp_path / f"survey.{fmt}"
    path.write_text("\n".join(lines) + "\n")
    return path, auv, tf


@pytest.mark.parametrize("fmt", ["nmea", "evologics"])
def test_track_cli_outputs(tmp_path: Path, fmt: str) -> None:
    path, auv, tf = _log(tmp_path, fmt, np.random.default_rng(3))
    out = tmp_path / "out"
    res = runner.invoke(
        app,
        ["track", str(path), "--format", fmt, "--out", str(out), "--print", "json",
         "--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    (target,) = data["targets"]
    assert target["fixes"] > 0.9 * len(tf)
    assert target["rms_smoothed_sigma_m"] < target["rms_filtered_sigma_m"]
    fc = json.loads((out / "track.geojson").read_text())
    check_rfc7946(fc)
    geojson_errors((out / "track.geojson").read_text())
    names = {f["properties"]["name"] for f in fc["features"]}
    assert {
        "USV track (GNSS)",
        f"{target['target']} smoothed",
        f"{target['target']} fixes",
    } <= names
    rows = np.genfromtxt(out / "track.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    t0 = dt.datetime(2026, 6, 1, 8, tzinfo=dt.UTC).timestamp()
    truth = np.column_stack([np.interp(rows["time_s"] - t0, tf, auv[:, 0]),
                             np.interp(rows["time_s"] - t0, tf, auv[:, 1])])  # fmt: skip
    err_s = np.hypot(rows["smoothed_east_m"] - truth[:, 0], rows["smoothed_north_m"] - truth[:, 1])
    err_f = np.hypot(rows["filtered_east_m"] - truth[:, 0], rows["filtered_north_m"] - truth[:, 1])
    err_z = np.hypot(rows["fix_east_m"] - truth[:, 0], rows["fix_north_m"] - truth[:, 1])
    assert np.sqrt(np.mean(err_s**2)) < np.sqrt(np.mean(err_f**2)) < np.sqrt(np.mean(err_z**2))
    assert rows["time_utc"][0].startswith("2026-06-01T08:")
    # UTM columns: zone 31N at 5.35 E, the same points as the latitude/longitude columns
    import pyproj

    assert set(rows["utm_epsg"]) == {32631}
    e, n = pyproj.Transformer.from_crs(4326, 32631, always_xy=True).transform(
        rows["smoothed_longitude_deg"], rows["smoothed_latitude_deg"]
    )
    np.testing.assert_allclose(rows["smoothed_utm_easting_m"], e, atol=2e-3)
    np.testing.assert_allclose(rows["smoothed_utm_northing_m"], n, atol=2e-3)
    assert (out / "track.png").stat().st_size > 10_000


def test_track_without_fixes_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "empty.nmea"
    path.write_text("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\nnoise\n")
    res = runner.invoke(app, ["track", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "no usable USBL fix" in res.stderr
    assert "2 lines: used 1 GGA; skipped 1 malformed" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.log"], "cannot read log"),
        (["x", "--format", "nmea2"], "'nmea2' is not one of 'nmea', 'evologics', 'csv'"),
    ],
)
def test_track_bad_input(tmp_path: Path, args: list[str], message: str) -> None:
    (tmp_path / "x").write_text("")
    args = [str(tmp_path / args[0]), *args[1:]]
    res = runner.invoke(app, ["track", *args])
    assert res.exit_code == 2
    assert message in res.stderr


def test_relative_fixes_without_gnss_are_one_line(tmp_path: Path) -> None:
    body = "PSIMSSB,123519.00,B01,A,,C,N,M,1.0,2.0,3.0,,N,,"
    c = 0
    for ch in body:
        c ^= ord(ch)
    path = tmp_path / "nognss.nmea"
    path.write_text(f"${body}*{c:02X}\n")
    res = runner.invoke(app, ["track", str(path), *["--origin-latitude-deg", "43"],
                              *["--origin-longitude-deg", "5"]])  # fmt: skip
    assert res.exit_code == 2
    assert "relative to the USV but it has no GNSS fix" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
