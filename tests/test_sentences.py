"""Line readers against the vendors' documented formats, and one bad line never sinks a log.

Test vectors are the lines printed in the vendors' documents and public drivers (cited per
test), or lines written here from a field table (the checksum computed by hand with the NMEA
rule), never lines from usblkit's own writers.
"""

from __future__ import annotations

import calendar
import math
import warnings
from functools import reduce

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import geodesy, tracking
from usblkit.formats import fieldlog
from usblkit.formats import sentences as sn


def ck(body: str) -> str:
    """``$body*hh`` with the NMEA 0183 checksum (XOR of the characters between $ and *)."""
    return f"${body}*{reduce(lambda a, c: a ^ ord(c), body, 0):02X}"


def rec(line: str):
    return sn.parse_line(line)[1]


# --------------------------------------------------------------------- documented vectors


def test_gga_vtg_from_any_talker():
    # the classic NMEA 0183 GGA and VTG examples (NMEA 0183 v2.30 reference texts)
    gga = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
    r = rec(gga)
    assert isinstance(r, sn.Position)
    assert r.clock == "day"
    assert r.time == 12 * 3600 + 35 * 60 + 19
    assert r.latitude == pytest.approx(math.radians(48 + 7.038 / 60), abs=1e-12)
    assert r.longitude == pytest.approx(math.radians(11 + 31.0 / 60), abs=1e-12)
    for talker in ("GN", "IN", "II", "GL"):
        assert isinstance(rec(ck(f"{talker}" + gga[3:].split("*")[0])), sn.Position)
    v = rec("$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48")
    assert isinstance(v, sn.Course)
    assert v.course == pytest.approx(math.radians(54.7))
    assert v.speed == pytest.approx(5.5 * 1852 / 3600)


def test_rmc_date_hdt_ths():
    r = rec("$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A")
    assert r.clock == "utc"
    assert r.time == calendar.timegm((1994, 3, 23, 12, 35, 19))
    assert rec(ck("HEHDT,359.99,T")).heading == pytest.approx(math.radians(359.99))
    assert rec(ck("INTHS,123.45,A")).heading == pytest.approx(math.radians(123.45))
    assert rec(ck("INTHS,123.45,V")).reason == "invalid"


SSB = "PSIMSSB,123519.00,B01,A,,{cs},{o},{f},{x},{y},100.0,0.5,N,,"


def test_psimssb_checksum_rule():
    """Kongsberg 850-160045: the checksum field is "Empty or checksum"."""
    body = SSB.format(cs="C", o="N", f="M", x="10.0", y="20.0")
    for line in (ck(body), "$" + body, "$" + body + "*"):  # checksum, none, empty
        r = rec(line)
        assert isinstance(r, sn.Fix)
        assert (r.a, r.b, r.frame) == (10.0, 20.0, "NE")
    bad = ck(body)[:-2] + ("00" if not ck(body).endswith("00") else "11")
    assert rec(bad).reason == "checksum"  # present and wrong: rejected
    # the sentences whose standard requires it still need one
    assert (
        rec("$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,").reason == "checksum"
    )


@pytest.mark.parametrize(
    ("cs", "o", "frame", "a", "b"),
    [
        ("C", "N", "NE", 10.0, 20.0),
        ("C", "E", "EN", 10.0, 20.0),
        ("C", "H", "SF", 10.0, 20.0),
        ("U", "E", "UTM_EN", 500010.0, 4770020.0),
        ("U", "N", "UTM_NE", 4770020.0, 500010.0),
        ("P", "N", "POLAR_N", math.radians(45.0), 20.0),
        ("P", "H", "POLAR_H", math.radians(45.0), 20.0),
    ],
)
def test_psimssb_coordinate_systems_and_axis_orders(cs, o, frame, a, b):
    x, y = {"U": ((a, b) if o == "E" else (a, b)), "P": (45.0, 20.0)}.get(cs, (a, b))
    r = rec(ck(SSB.format(cs=cs, o=o, f="M", x=f"{x:.2f}", y=f"{y:.2f}")))
    assert isinstance(r, sn.Fix), r
    assert r.frame == frame
    assert (r.a, r.b) == pytest.approx((a, b))


def test_psimssb_filter_flags():
    m = rec(ck(SSB.format(cs="C", o="N", f="M", x="1", y="2")))
    f = rec(ck(SSB.format(cs="C", o="N", f="F", x="1", y="2")))
    p = rec(ck(SSB.format(cs="C", o="N", f="P", x="1", y="2")))
    assert m.measured
    assert not f.measured
    assert p.reason == "not measured"
    assert rec(ck(SSB.format(cs="R", o="G", f="M", x="1", y="2"))).reason == "unsupported"


def _ssb_log(*fixes: str) -> list[str]:
    return [
        "$GPGGA,123518,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*48",
        "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A",
        ck("HEHDT,90.0,T"),
        *fixes,
        "$GPGGA,123521,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*43",
    ]


def test_filtered_fixes_used_only_without_measured_ones():
    log = fieldlog.read_log(
        _ssb_log(
            ck(SSB.format(cs="C", o="N", f="F", x="1", y="2")),
            ck(SSB.format(cs="C", o="N", f="M", x="1.5", y="2")).replace("B01", "B01"),
            ck(SSB.format(cs="C", o="N", f="F", x="3", y="4").replace("B01", "B02")),
        ),
        fmt="nmea",
    )
    assert log.counts["skipped:filtered (measured present)"] == 1
    assert sorted((f.target, f.measured) for f in log.fixes) == [("B01", True), ("B02", False)]


def test_polar_and_utm_fixes_placed():
    o = geodesy.GeodeticOrigin.from_degrees(48 + 7.038 / 60, 11 + 31.0 / 60)
    import pyproj

    # the UTM coordinates of the point 30 m due east of the ship, by pyproj directly
    lon, lat, _ = pyproj.Geod(ellps="WGS84").fwd(11 + 31.0 / 60, 48 + 7.038 / 60, 90.0, 30.0)
    utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True).transform(lon, lat)
    lines = _ssb_log(
        ck(SSB.format(cs="P", o="N", f="M", x="90.00", y="30.00")),  # 30 m due east
        ck(
            SSB.format(cs="P", o="H", f="M", x="0.00", y="30.00").replace("B01", "B02")
        ),  # bow: east
        ck(
            SSB.format(cs="U", o="N", f="M", x=f"{utm[1]:.2f}", y=f"{utm[0]:.2f}").replace(
                "B01", "B03"
            )
        ),
    )
    series, *_ = fieldlog.usbl_fixes(fieldlog.read_log(lines, fmt="nmea"), origin=o)
    for s in series:
        assert_allclose(s.east_north[0], [30.0, 0.0], atol=0.01)  # the UTM fix: 5 mm rounding


def test_sonardyne_psonlld():
    # lines printed in a public Ranger 2 driver (jrenken, ranger2gapsprocessor.cpp) and in the
    # PosiView protocol description; their checksums are the vendor's
    a = rec("$PSONLLD,133707.52,2401,A,51.3315406,-0.83563975,999.916,5.33,5.33,0.00,0.62,,,,*2A")
    assert isinstance(a, sn.Fix)
    assert a.target == "2401"
    assert a.frame == "LATLON"
    assert (a.a, a.b) == pytest.approx((math.radians(51.3315406), math.radians(-0.83563975)))
    assert a.depth == 999.916
    assert a.accuracy == pytest.approx(5.33)
    assert a.time == pytest.approx(13 * 3600 + 37 * 60 + 7.52)
    b = rec("$PSONLLD,153005.253,24,A,50.02495,8.873323,425.3,,,,,,,,*3e")
    assert b.target == "24"
    assert math.isnan(b.accuracy)
    assert b.depth == 425.3
    assert rec(ck("PSONLLD,153005.253,24,V,50.02495,8.873323,425.3,,,,,,,,")).reason == "invalid"


def test_ixblue_ptsag():
    # the line printed in a public GAPS driver (ranger2gapsprocessor.cpp): transponder 0, the
    # GAPS antenna itself, i.e. the ship (MU-GAPS-AN-005-H: "0: GAPS antenna")
    s = rec(
        "$PTSAG,#2374110,055648.831,05,04,2018,0,2718.19917,N,01747.61373,W,F,0005.8,1,9999.0*39"
    )
    assert isinstance(s, sn.Position)
    assert s.clock == "utc"
    assert s.time == pytest.approx(calendar.timegm((2018, 4, 5, 5, 56, 48)) + 0.831)
    assert s.latitude == pytest.approx(math.radians(27 + 18.19917 / 60))
    assert s.longitude == pytest.approx(-math.radians(17 + 47.61373 / 60))
    # a transponder, written from the field table (depth validity 1: calculated)
    t = rec(ck("PTSAG,#16069,124544.449,18,12,2017,3,4306.00000,N,00524.00000,E,F,1013.1,1,9999.0"))
    assert isinstance(t, sn.Fix)
    assert t.target == "3"
    assert t.depth == 1013.1
    assert rec(
        ck("PTSAG,#1,124544.449,18,12,2017,-3,4306.0,N,00524.0,E,F,1.0,1,9999.0")
    ).reason == ("invalid")


@pytest.mark.parametrize(
    ("prefix", "when"),
    [
        ("0000863 ", None),
        ("2026-01-01T06:00:00.25Z ", calendar.timegm((2026, 1, 1, 6, 0, 0)) + 0.25),
        ("2026-01-01 06:00:00,", calendar.timegm((2026, 1, 1, 6, 0, 0))),
        ("[2026-01-01T08:00:00+02:00] ", calendar.timegm((2026, 1, 1, 6, 0, 0))),
        ("1767247200.25\t", 1767247200.25),
    ],
)
def test_prefixes_detected(prefix, when):
    t, r = sn.parse_line(
        prefix + "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47"
    )
    assert isinstance(r, sn.Position)
    assert t == (pytest.approx(when) if when is not None else None)


def test_prefix_time_gives_the_date_and_the_time_of_untimed_sentences():
    lines = [
        "2026-01-01T23:59:59.9Z $GPGGA,235959.80,4807.038,N,01131.000,E,1,08,0.9,0,M,,M,,",
        "2026-01-02T00:00:00.1Z " + ck("HEHDT,45.0,T"),
        "2026-01-02T00:00:00.2Z " + ck("GPGGA,000000.10,4807.038,N,01131.000,E,1,08,0.9,0,M,,M,,"),
    ]
    lines[0] = lines[0].split(" ")[0] + " " + ck(lines[0].split(" $")[1])
    log = fieldlog.read_log(lines, fmt="nmea")
    assert log.date_known
    day2 = calendar.timegm((2026, 1, 2, 0, 0, 0))
    assert_allclose(log.gnss_time, [day2 - 0.2, day2 + 0.1])
    assert_allclose(log.heading_time, [day2 + 0.1])


# ------------------------------------------------------------ one bad line never sinks a log


def _clean_log(n: int = 120) -> list[str]:
    """A USV drifting north-east at 1 Hz and one transponder 100 m north of it."""
    out = []
    for k in range(n):
        hh, mm, ss = 6, k // 60, k % 60
        lat = f"4306.{k * 10:06d}"
        out.append(
            ck(f"GPGGA,{hh:02d}{mm:02d}{ss:02d}.00,{lat},N,00524.000000,E,4,12,0.8,0.0,M,,M,,")
        )
        if k == 0:
            out.append(ck(f"GPRMC,060000.00,A,{lat},N,00524.000000,E,0.1,0.0,010126,,,D"))
        if k % 4 == 1:
            out.append(
                ck(
                    f"PSIMSSB,{hh:02d}{mm:02d}{ss:02d}.50,B01,A,,C,N,M,"
                    f"{100 + 0.3 * math.sin(k):.2f},{0.2 * math.cos(3 * k):.2f},800.00,1.00,N,,"
                )
            )
    return out


def _track(lines):
    log = fieldlog.read_log(lines, fmt="nmea")
    series, *_ = fieldlog.usbl_fixes(log)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tracks = tracking.track_series(series, acceleration_psd=1e-3)
    return log, tracks


def _insert(lines, at, *new):
    return [*lines[:at], *new, *lines[at:]]


@pytest.mark.parametrize(
    ("bad", "reason", "unit"),
    [
        (
            ck("GPGGA,060010.50,9100.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,"),
            "out of range",
            "°",
        ),
        (
            ck("GPGGA,060010.50,4375.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,"),
            "out of range",
            "minutes",
        ),
        (
            ck("GPGGA,066110.50,4306.000100,N,00524.000000,E,4,12,0.8,0.0,M,,M,,"),
            "out of range",
            "mm < 60",
        ),
        (ck("PSIMSSB,060010.70,B01,A,,C,N,M,100.00,0.00,800.00,1e300,N,,"), "out of range", " m"),
        (ck("PSIMSSB,060010.70,B01,A,,C,N,M,100.00,0.00,800.00,nan,N,,"), "non-finite", ""),
        (ck("PSIMSSB,060010.70,B01,A,,C,N,M,inf,0.00,800.00,1.0,N,,"), "non-finite", ""),
        (ck("PSIMSSB,060010.70,B01,A,,C,N,M,9000000.00,0.00,800.00,1.0,N,,"), "out of range", " m"),
        ("$GPGGA,060010.50,4306.0\x00\x01", "checksum", ""),
        (ck("GPGGA,0600,4306.000100,N"), "malformed", ""),
    ],
)
def test_one_bad_line_is_skipped_with_its_reason_in_input_units(bad, reason, unit):
    clean = _clean_log()
    _, ref = _track(clean)
    log, tracks = _track(_insert(clean, 40, bad))
    assert log.counts[f"skipped:{reason}"] == 1
    assert unit in log.examples[reason]
    assert "rad" not in log.examples[reason]
    assert_allclose(tracks[0].smoothed, ref[0].smoothed, atol=1e-9)  # it never reached the filter


def test_a_fix_thousands_of_km_off_is_a_jump():
    clean = _clean_log()
    _, ref = _track(clean)
    far = ck("PSONLLD,060010.70,B01,A,-43.1,-174.6,800.0,1.0,1.0,0.0,0.1,,,,")  # the antipode
    log, tracks = _track(_insert(clean, 40, far))
    assert log.counts["skipped:jump"] == 1
    assert_allclose(tracks[0].smoothed, ref[0].smoothed, atol=1e-9)


def test_a_gnss_jump_is_skipped():
    clean = _clean_log()
    jump = ck("GPGGA,060010.50,4316.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,")  # 18 km north
    log, _ = _track(_insert(clean, 40, jump))
    assert log.counts["skipped:jump"] == 1


def test_duplicated_lines_are_dropped_and_counted():
    clean = _clean_log()
    _, ref = _track(clean)
    doubled = [x for line in clean for x in (line, line)]
    log, tracks = _track(doubled)
    assert log.counts["skipped:duplicate"] == len(clean)
    assert_allclose(tracks[0].smoothed_covariance, ref[0].smoothed_covariance, atol=1e-12)


def test_read_log_takes_bytes_and_says_what_it_wants():
    clean = _clean_log()
    a = fieldlog.read_log("\n".join(clean).encode(), fmt="nmea")
    b = fieldlog.read_log([(x + "\r\n").encode() for x in clean], fmt="nmea")
    c = fieldlog.read_log("\n".join(clean), fmt="nmea")
    assert a.counts == b.counts == c.counts
    with pytest.raises(TypeError, match="text .*bytes.*lines"):
        fieldlog.read_log(42, fmt="nmea")  # type: ignore[arg-type]


def test_an_outlier_inside_the_limits_is_gated_and_reported():
    clean = _clean_log(240)
    # 25 m off: inside the reader's limits and below the jump test (10 m/s + 4 sigma over 4 s),
    # far outside the filter's prediction (sigma 1 m)
    out = ck("PSIMSSB,060101.50,B01,A,,C,N,M,125.00,0.00,800.00,1.00,N,,")
    i = next(k for k, x in enumerate(clean) if x.startswith("$PSIMSSB,060101"))
    log, tracks = _track([*clean[:i], out, *clean[i + 1 :]])
    assert int(np.sum(tracks[0].rejected)) == 1
    assert tracks[0].nis[np.flatnonzero(tracks[0].rejected)[0]] > tracking.GATE


# ------------------------------------------------------------ EvoLogics clock pairing


def _evo_log(offset: float, n: int = 40, jitter: bool = True) -> list[str]:
    """GNSS at 1 Hz (UTC) and USBLLONG lines on a device clock = UTC - offset, each logged
    right after the notification (its position among the GNSS lines is its UTC)."""
    rng = np.random.default_rng(3)
    out = [ck("GPRMC,060000.00,A,4306.000000,N,00524.000000,E,0.1,0.0,010126,,,D")]
    calendar.timegm((2026, 1, 1, 6, 0, 0))
    evo = []
    for k in range(n):
        t_meas = 2.0 + 3.7 * k + (rng.uniform(0, 1) if jitter else 0.3)
        cur = t_meas + 0.35
        p = (
            f"USBLLONG,{cur - offset:.6f},{t_meas - offset:.6f},1,"
            "0.0,0.0,-800.0,10.0,20.0,-800.0,0.0,0.0,0.0,540000,-40,300,1.5"
        )
        evo.append((cur, f"+++AT:{len(p)}:{p}"))
    for s in range(int(3.7 * n) + 5):
        gga = (
            f"GPGGA,06{s // 60:02d}{s % 60:02d}.00,4306.000000,N,00524.000000,E,4,12,0.8,0.0,M,,M,,"
        )
        evo.append((float(s), ck(gga)))
    evo.sort(key=lambda x: x[0])
    return out + [line for _, line in evo]


def test_boot_clock_paired_to_gnss_time():
    # a device clock counting from power-on, 40 s before 06:00:00 UTC
    true_offset = calendar.timegm((2026, 1, 1, 6, 0, 0)) - 40.0
    log = fieldlog.read_log(_evo_log(-40.0), fmt="evologics")
    assert log.clock is not None
    assert log.clock.method == "bracket"
    assert abs(log.clock.offset - true_offset) <= log.clock.spread + 1e-6
    assert log.clock.spread < 0.1
    assert "± " in log.clock.describe()


def test_ambiguous_clock_is_refused_with_a_clear_line():
    lines = _evo_log(0.0)
    # the device clock jumps by 30 s halfway (a reset): no single offset fits
    half = len(lines) // 2
    bad = [
        x if i < half or "USBLLONG" not in x else x.replace("USBLLONG,", "USBLLONG,")
        for i, x in enumerate(lines)
    ]
    shifted = []
    for i, x in enumerate(bad):
        if i >= half and "USBLLONG" in x:
            p = x.split(":", 2)[2].split(",")
            p[1], p[2] = f"{float(p[1]) + 30:.6f}", f"{float(p[2]) + 30:.6f}"
            q = ",".join(p)
            x = f"+++AT:{len(q)}:{q}"
        shifted.append(x)
    with pytest.raises(ValueError, match="ambiguous.*--clock-offset-s"):
        fieldlog.read_log(shifted, fmt="evologics")
    log = fieldlog.read_log(shifted, fmt="evologics", clock_offset=0.0)
    assert log.clock.method == "given"
