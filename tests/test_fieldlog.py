"""Field-log input: NMEA 0183 (pynmea2 + custom THS/PSIMSSB types), EvoLogics S2C, CSV; the
sentences of the formats' public documentation; faults counted and skipped."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import geodesy
from usblkit.formats import evologics, fieldlog, nmea
from usblkit.formats.logwriter import LoggedFix, LogSettings, UsvTrack, write_log

# The classic examples of the NMEA 0183 GGA and RMC sentences (NMEA reference manuals, gpsd's
# "NMEA 0183 revealed"): 12:35:19 UTC, 48°07.038' N 11°31.000' E, 23 March 1994.
GGA = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
RMC = "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A"
# Kongsberg HiPAP SSB position as printed in the NavDP 4000 manual ("Simrad SSBL" example); its
# printed checksum *20 is wrong (the XOR of the characters is 0x0C): the reader must reject it.
SSB_PRINTED = "$PSIMSSB,085405.61,B42,A,,C,H,M,134.5,114.5,120.0,,,,*20"
SSB_FIXED = "$PSIMSSB,085405.61,B42,A,,C,H,M,134.5,114.5,120.0,,,,*0C"
# An S2C USBLLONG notification in data mode, as a modem prints it (a public ROS driver quotes it).
USBLLONG = (
    "+++AT:124:USBLLONG,10446.991981,10446.534643,3,-0.0604,-1.0888,-0.5851,-0.4233,-1.0020,"
    "-0.5901,0.0063,0.0269,-0.3295,825,-36,77,1.2375"
)
USBLANGLES = (
    "USBLANGLES,10447.112233,10446.534643,3,0.1000,-0.5000,0.2000,-0.4500,0.0063,0.0269,"
    "-0.3295,-36,77,1.2375"
)


def checksum(body: str) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"${body}*{c:02X}"


def test_documented_gga_and_rmc():
    g = nmea.parse(GGA)
    assert g.latitude == pytest.approx(48 + 7.038 / 60)
    assert g.longitude == pytest.approx(11 + 31.0 / 60)
    assert nmea.seconds_of_day(g.timestamp) == 12 * 3600 + 35 * 60 + 19
    r = nmea.parse(RMC)
    assert r.datestamp == dt.date(1994, 3, 23)


def test_documented_psimssb_and_its_wrong_checksum():
    with pytest.raises(nmea.SentenceError) as exc:
        nmea.parse(SSB_PRINTED)
    assert exc.value.reason == "checksum"
    s = nmea.parse(SSB_FIXED)
    assert type(s).__name__ == "SIMSSB"
    assert (s.tp_code, s.status, s.coordinate_system, s.orientation, s.sw_filter) == (
        "B42", "A", "C", "H", "M"
    )  # fmt: skip
    assert (s.x, s.y, s.depth) == (134.5, 114.5, 120.0)
    assert nmea.seconds_of_day(s.timestamp) == pytest.approx(8 * 3600 + 54 * 60 + 5.61)


def test_ths_custom_sentence():
    s = nmea.parse(checksum("INTHS,123.45,A"))
    assert type(s).__name__ == "THS"
    assert s.heading == pytest.approx(123.45)
    assert s.mode == "A"
    assert nmea.ths("HE", math.radians(90.0)) == checksum("HETHS,90.00,A")


def test_documented_usbllong_and_angles():
    n = evologics.parse(USBLLONG)
    assert isinstance(n, evologics.UsblLong)
    assert n.remote_address == 3
    assert n.enu == (-0.4233, -1.0020, -0.5901)
    assert n.propagation_time == pytest.approx(825e-6)
    assert (n.rssi, n.integrity, n.accuracy) == (-36, 77, 1.2375)
    assert n.measurement_time == pytest.approx(10446.534643)
    a = evologics.parse(USBLANGLES)
    assert isinstance(a, evologics.UsblAngles)
    assert a.bearing == pytest.approx(0.2)
    with pytest.raises(nmea.SentenceError) as exc:
        evologics.parse(USBLLONG.replace(":124:", ":125:"))
    assert exc.value.reason == "length"
    with pytest.raises(nmea.SentenceError) as exc:
        evologics.parse("USBLLONG,1,2,3")
    assert exc.value.reason == "malformed"


def test_writers_make_valid_sentences():
    line = nmea.psimssb(3600.5, "B07", north=12.34, east=-5.6, depth=800.0, accuracy=1.5)
    assert line == checksum("PSIMSSB,010000.50,B07,A,,C,N,M,12.34,-5.60,800.00,1.50,N,,")
    g = nmea.parse(nmea.gga("GN", 86399.99, math.radians(-33.9), math.radians(-18.4)))
    assert g.latitude == pytest.approx(-33.9, abs=1e-9)
    assert g.longitude == pytest.approx(-18.4, abs=1e-9)
    u = evologics.usbllong(
        current_time=1.7e9 + 0.3, measurement_time=1.7e9, remote_address=2, enu=(3.0, 4.0, -800.0),
        heading=0.3, propagation_time=0.54, rssi=-50, integrity=200, accuracy=1.1,
    )  # fmt: skip
    n = evologics.parse(u)
    assert n.enu == (3.0, 4.0, -800.0)
    x, y, z = n.xyz  # forward/port of a level transceiver at heading 0.3 rad
    assert_allclose(
        [x, y],
        [3 * math.sin(0.3) + 4 * math.cos(0.3), -3 * math.cos(0.3) + 4 * math.sin(0.3)],
        atol=1e-4,
    )


def test_head_up_fix_rotated_by_the_heading():
    """USV at the GGA position heading 090° true: starboard = south, forward = east."""
    lines = [
        GGA,
        RMC,
        "$HEHDT,90.0,T*" + checksum("HEHDT,90.0,T")[-2:],
        checksum("PSIMSSB,123519.00,B01,A,,C,H,M,10.0,20.0,100.0,0.5,N,,"),
        checksum("PSIMSSB,123519.00,B02,A,,C,N,M,10.0,20.0,100.0,,N,,"),
    ]
    log = fieldlog.read_log(lines, fmt="nmea")
    assert log.counts["used:PSIMSSB"] == 2
    assert log.date_known
    series, origin, _, usv = fieldlog.usbl_fixes(log, default_sigma=3.0)
    b01, b02 = series
    assert_allclose(usv[0], 0.0, atol=1e-9)  # the origin is the first GNSS fix
    assert_allclose(b01.east_north[0], [20.0, -10.0], atol=1e-9)  # forward 20 east, stbd 10 south
    assert_allclose(b02.east_north[0], [20.0, 10.0], atol=1e-9)  # north-up: x north, y east
    assert b01.sigma[0] == 0.5
    assert b02.sigma[0] == 3.0
    assert b01.depth[0] == 100.0
    t = dt.datetime(1994, 3, 23, 12, 35, 19, tzinfo=dt.UTC).timestamp()
    assert b01.time[0] == pytest.approx(t)


def test_bad_lines_are_counted_not_raised():
    lines = [
        GGA,
        GGA[:-2] + "00",  # wrong checksum
        GGA[:-3],  # no checksum
        "$GPGGA,123519,4807.038,N*"
        + checksum("GPGGA,123519,4807.038,N")[-2:],  # truncated: no fix quality
        checksum("GPXYZ,1,2,3"),  # unknown type
        "garbage \x00\x01",
        checksum("PSIMSSB,123520.00,B01,V,,C,N,M,1.0,2.0,3.0,,N,,"),  # status V
        checksum("PSIMSSB,123520.00,B01,A,,C,N,P,1.0,2.0,3.0,,N,,"),  # predicted output
        checksum("PSIMSSB,123520.00,B01,A,,R,G,M,1.0,2.0,3.0,,N,,"),  # radians: unsupported
        "",
    ]
    log = fieldlog.read_log(lines, fmt="nmea")
    c = log.counts
    assert c["lines"] == 9
    assert c["used:GGA"] == 1
    assert c["skipped:checksum"] == 2
    assert c["skipped:unused"] == 1  # a well-formed sentence of a type not read
    assert c["skipped:malformed"] == 2  # the truncated GGA and the garbage
    assert c["skipped:invalid"] == 1
    assert c["skipped:not measured"] == 1
    assert c["skipped:unsupported"] == 1
    assert not log.fixes
    assert "skipped 2 checksum" in log.summary()
    assert log.examples["checksum"].startswith("line 2: GPGGA: checksum")


def test_midnight_rollover():
    lines = [
        checksum("GPGGA,235959.00,4807.038,N,01131.000,E,1,08,0.9,0,M,,M,,"),
        checksum("PSIMSSB,235959.50,B01,A,,C,N,M,1.0,2.0,3.0,,N,,"),
        checksum("GPGGA,000000.00,4807.038,N,01131.000,E,1,08,0.9,0,M,,M,,"),
        checksum("PSIMSSB,000000.50,B01,A,,C,N,M,1.0,2.0,3.0,,N,,"),
    ]
    log = fieldlog.read_log(lines, fmt="nmea")
    series, *_ = fieldlog.usbl_fixes(log)
    assert_allclose(np.diff(series[0].time), 1.0)


@pytest.mark.parametrize("fmt", ["nmea", "evologics"])
def test_written_log_reads_back(fmt):
    rng = np.random.default_rng(1)
    origin = geodesy.GeodeticOrigin.from_degrees(43.2, 5.35)
    t = np.arange(0.0, 60.0, 1.0)
    usv_en = np.column_stack([2.0 * t, 0.5 * t])
    ll = geodesy.geodetic_from_enu(np.column_stack([usv_en, np.zeros(t.size)]), origin=origin)
    heading = np.full(t.size, math.atan2(2.0, 0.5))
    fixes = [
        LoggedFix(float(ti) + 0.4, 1 + (i % 2), 10.0 + i, -5.0 + 0.5 * i, 800.0, 1.2, 806.0)
        for i, ti in enumerate(t[:-1])
    ]
    start = dt.datetime(2026, 5, 4, 23, 59, 30, tzinfo=dt.UTC)
    lines = write_log(
        settings=LogSettings(fmt, start, drop_fraction=0.0, corrupt_fraction=0.0),
        usv=UsvTrack(t, ll[:, :2], heading, 2.06), fixes=fixes, rng=rng,
    )  # fmt: skip
    log = fieldlog.read_log(lines, fmt=fmt)
    assert log.date_known
    assert sum(v for k, v in log.counts.items() if k.startswith("skipped")) == 0
    series, o, *_ = fieldlog.usbl_fixes(log, origin=origin)
    assert [s.target for s in series] == (["B01", "B02"] if fmt == "nmea" else ["1", "2"])
    got = np.concatenate([s.east_north for s in series])
    gt = np.concatenate([s.time for s in series])
    want = {round(f.time + start.timestamp(), 3): (f, i) for i, f in enumerate(fixes)}
    for (e, n), tt in zip(got, gt, strict=True):
        f, i = want[round(tt, 3)]
        usv = np.interp(f.time, t, usv_en[:, 0]), np.interp(f.time, t, usv_en[:, 1])
        # GGA carries 1e-6 minute (2 mm); PSIMSSB 1 cm; USBLLONG 0.1 mm
        assert_allclose([e, n], [usv[0] + f.east, usv[1] + f.north], atol=0.02)
    assert all(np.all(s.depth == 800.0) for s in series)
    assert all(np.all(s.sigma == 1.2) for s in series)


def test_faults_are_drawn_from_the_generator():
    t = np.arange(0.0, 200.0, 1.0)
    ll = np.column_stack([np.full(t.size, 0.75), np.full(t.size, 0.09)])
    fixes = [LoggedFix(float(ti) + 0.2, 1, 1.0, 1.0, 50.0, 1.0, 50.0) for ti in t]
    start = dt.datetime(2026, 1, 1, tzinfo=dt.UTC)
    usv = UsvTrack(t, ll, np.zeros(t.size), 1.0)
    for fmt in ("nmea", "evologics"):
        log = LogSettings(fmt, start, drop_fraction=0.05, corrupt_fraction=0.05)
        a = write_log(settings=log, usv=usv, fixes=fixes, rng=np.random.default_rng(9))
        b = write_log(settings=log, usv=usv, fixes=fixes, rng=np.random.default_rng(9))
        assert a == b
        n_total = 4 * t.size
        assert 0.9 * n_total < len(a) < n_total
        log = fieldlog.read_log(a, fmt=fmt)
        bad = sum(v for k, v in log.counts.items() if k.startswith("skipped"))
        # every corrupted line is caught (a replaced character breaks the XOR checksum; a lost
        # one, the frame length): the bad count is the corruption draw, ~5 % of the lines
        assert 0.02 * n_total < bad < 0.09 * n_total


def test_csv_log():
    text = (
        "time_s,target,latitude_deg,longitude_deg,depth_m,sigma_m\n"
        "0,A,43.2,5.35,10,1\n1,A,43.20001,5.35,10,1\nx,A,1,2,3,4\n"
    )
    log = fieldlog.read_log(text, fmt="csv")
    assert log.counts["used:csv"] == 2
    assert log.counts["skipped:malformed"] == 1
    series, origin, *_ = fieldlog.usbl_fixes(log)
    assert series[0].east_north[1, 1] == pytest.approx(1.111, rel=1e-2)
    with pytest.raises(ValueError, match="CSV log header must be"):
        fieldlog.read_log("a,b\n", fmt="csv")


def test_shipped_nmea_log_checksums_by_hand():
    """Every sentence of examples/field_survey.nmea whose XOR checksum, computed here by hand,
    matches is read; every one that does not is skipped (the simulated corruption)."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "field_survey.nmea"
    lines = [ln for ln in path.read_text().splitlines() if ln]
    good = 0
    for ln in lines:
        body, star, cs = ln[1:].rpartition("*")
        ok = ln.startswith("$") and star == "*" and len(cs) == 2
        ok = ok and checksum(body)[-2:] == cs
        good += ok
    log = fieldlog.read_log(lines, fmt="nmea")
    used = sum(v for k, v in log.counts.items() if k.startswith("used:"))
    skipped = sum(v for k, v in log.counts.items() if k.startswith("skipped:"))
    assert used == good
    assert skipped == len(lines) - good > 0
