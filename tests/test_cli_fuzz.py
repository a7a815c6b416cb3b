"""Table-driven fuzz suite of the CLI: bad input never costs the user anything.

Every case is a command line that must be refused. Each one asserts: exit status 2, exactly one
line on stderr (``usblkit: error: ...``), no traceback, nothing on stdout, and an unchanged work
folder: the SHA-256 of every file under it (a user's notes, a previous usblkit output, a plain
file) is the same before and after, and no file or folder appeared.

The cases are generated from the scenario rules (every numeric flag of every command gets NaN,
±inf, a non-number, and a value just outside each finite end of its range), plus the hand-made
cases of the issue (``--out .``, ``--out FILE``, ``--out FILE/sub``, a user's folder, cost limits,
dead schedulers, bad choices), plus hypothesis-generated scenario TOML files with one bad field.
Everything runs in-process through Typer's CliRunner (fast); only the Ctrl-C tests of
tests/test_cli_safety.py need a subprocess.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from usblkit.cli import app
from usblkit.cli._options import KNOBS
from usblkit.scenario import field_rule, load_scenario

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ORIGIN = ["--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"]

# flag -> the commands that take it (a knob may exist under several scenario keys)
COMMANDS_OF_KEY: dict[str, tuple[str, ...]] = {
    "formation.m": ("fim-map", "formation"),
    "formation.azimuth_step_deg": ("fim-map",),
    "formation.map_max_distance_m": ("fim-map",),
    "formation.map_max_depth_m": ("fim-map",),
    "formation.map_points": ("fim-map",),
    "formation.depth_m": ("formation",),
    "formation.horizontal_distance_m": ("formation",),
    "usbl.phase_noise_rad": ("fim-map", "formation", "error-budget"),
    "usbl.timing_noise_s": ("error-budget",),
    "usbl.heading_noise_deg": ("error-budget",),
    "usv.roll_pitch_noise_deg": ("error-budget",),
    "usbl.misalignment_residual_deg": ("error-budget",),
    "environment.sound_speed_uncertainty_m_s": ("error-budget",),
    "usbl.spacing_m": ("link-budget",),
    "montecarlo.m_values": ("montecarlo",),
    "montecarlo.depth_m": ("montecarlo",),
    "montecarlo.horizontal_distances_m": ("montecarlo",),
    "montecarlo.samples": ("montecarlo",),
    "planner.angle_samples": ("plan",),
    "mission.duration_s": ("simulate",),
    "sonar.source_level_db": ("link-budget",),
    "sonar.frequency_khz": ("link-budget",),
    "sonar.bandwidth_hz": ("link-budget",),
    "sonar.spreading": ("link-budget",),
    "environment.wind_speed_m_s": ("link-budget",),
    "environment.shipping": ("link-budget",),
}


def _outside(key: str) -> list[str]:
    """Values just outside each finite end of the scenario rule of ``key``."""
    section, _, name = key.partition(".")
    rule = field_rule(section, name)
    integer = rule.kind in ("int", "int_list")
    vals: list[str] = []
    if math.isfinite(rule.lo):
        lo = rule.lo if rule.lo_open else rule.lo - (1 if integer else max(1e-6, abs(rule.lo)))
        vals.append(str(int(lo)) if integer else repr(float(lo)))
    if math.isfinite(rule.hi):
        hi = rule.hi if rule.hi_open else rule.hi + (1 if integer else max(1.0, abs(rule.hi)))
        vals.append(str(int(hi)) if integer else repr(float(hi)))
    if not integer:
        vals += ["nan", "inf", "-inf"]
    vals += ["abc", ""]
    return vals


def _knob_cases() -> list[tuple[str, list[str]]]:
    cases = []
    for knob in KNOBS.values():
        if not knob.range:
            continue
        for cmd in COMMANDS_OF_KEY[knob.key]:
            for v in _outside(knob.key):
                cases.append((f"{cmd} {knob.flag} {v!r}", [cmd, knob.flag, v, "--out", "{new}"]))
    return cases


LIVE_LOG = EXAMPLES / "field_survey.nmea"

WRITERS: dict[str, list[str]] = {
    "reproduce": ["reproduce", "--quick"],
    "simulate": ["simulate", "--duration-s", "10"],
    "plan": ["plan"],
    "montecarlo": ["montecarlo", "--samples", "10", "--m", "1", "--horizontal-distance-m", "100"],
    "fim-map": ["fim-map", "--points", "5"],
    "formation": ["formation"],
    "link-budget": ["link-budget"],
    "sweep": ["sweep", "{spec}"],
    "error-budget": ["error-budget"],
    "rays": ["rays", "--sound-speed-profile", "munk", "--array-depth-m", "5"],
    "track": ["track", str(EXAMPLES / "field_survey.nmea")],
    "compare-guidance": [
        "compare-guidance",
        "-s",
        "paper",
        "--missions",
        "1",
        "--duration-s",
        "20",
        "--formation-policy",
        "fixed",
        "--scheduler",
        "synchronous",
    ],  # fmt: skip
    "calibrate": ["calibrate", "--plan", "circle", "--radius-m", "100", "--depth-m", "90"],
}


def _out_cases() -> list[tuple[str, list[str]]]:
    cases = []
    for name, base in WRITERS.items():
        cases += [
            (f"{name} --out .", [*base, "--out", "."]),
            (f"{name} --out FILE", [*base, "--out", "{file}"]),
            (f"{name} --out FILE/sub", [*base, "--out", "{file}/sub"]),
            (f"{name} --out user folder", [*base, "--out", "{user}"]),
            (f"{name} --out user folder/..", [*base, "--out", "{user}/.."]),
            (f"{name} --seed -1", [*base, "--seed", "-1", "--out", "{new}"]),
            (f"{name} --seed 2^64", [*base, "--seed", str(2**64), "--out", "{new}"]),
            (f"{name} --format xml", [*base, "--format", "xml", "--out", "{new}"]),
            (f"{name} unknown option", [*base, "--frobnicate", "--out", "{new}"]),
            # repro: echo mine > DIR/.usblkit-manifest.json; usblkit <cmd> --out DIR [--force]
            # replaced the user's file
            (f"{name} --out a user's manifest", [*base, "--out", "{manifest_only}"]),
            (
                f"{name} --out a user's manifest --force",
                [*base, "--out", "{manifest_user}", "--force"],
            ),
        ]
        if name not in ("sweep", "track"):  # these two take no scenario
            cases += [
                (f"{name} unknown scenario", [*base, "--scenario", "nope", "--out", "{new}"]),
                (f"{name} bad TOML", [*base, "--scenario", "{bad_toml}", "--out", "{new}"]),
                (f"{name} no such TOML", [*base, "--scenario", "{new}.toml", "--out", "{new}"]),
            ]
    return cases


ISSUE_CASES: list[tuple[str, list[str]]] = [
    ("montecarlo --samples 1e10", ["montecarlo", "--samples", "10000000000", "--out", "{new}"]),
    ("montecarlo --n-jobs 0", ["montecarlo", "--n-jobs", "0"]),
    ("montecarlo --estimator magic", ["montecarlo", "--estimator", "magic"]),
    ("montecarlo --m 65", ["montecarlo", "--m", "65"]),
    ("montecarlo removed spelling --depth", ["montecarlo", "--depth", "-5"]),
    ("sweep samples = [1e10]", ["sweep", "{spec_huge}", "--out", "{new}"]),
    ("simulate --duration-s 1e7", ["simulate", "--duration-s", "1e7", "--out", "{new}"]),
    ("simulate 0.001 s steps", ["simulate", "--scenario", "{fine_steps}", "--out", "{new}"]),
    ("simulate --frames 1", ["simulate", "--frames", "1"]),
    ("plan --angle-samples 7200", ["plan", "--angle-samples", "7200", "--out", "{new}"]),
    ("plan 20 AUVs at 720 angles", ["plan", "--scenario", "{many_auvs}", "--angle-samples",
                                    "720"]),
    ("plan --mode fly", ["plan", "--mode", "fly"]),
    ("plan --r-m-policy best", ["plan", "--r-m-policy", "best"]),
    ("fim-map --points 10001 --m 64", ["fim-map", "--points", "10001", "--m", "64", "--out",
                                       "{new}"]),
    ("link-budget --plot then bad --out", ["link-budget", "--plot", "{new}.png", "--out",
                                           "{file}/sub"]),
    ("link-budget --plot user file", ["link-budget", "--plot", "{user_png}"]),
    ("link-budget --plot .txt", ["link-budget", "--plot", "{new}.txt"]),
    ("link-budget --plot into FILE", ["link-budget", "--plot", "{file}/x.png"]),
    ("link-budget --plot a folder", ["link-budget", "--plot", "{user}"]),
    ("sweep --scheduler gpu", ["sweep", "{spec}", "--scheduler", "gpu"]),
    ("sweep --scheduler tcp dead", ["sweep", "{spec}", "--scheduler", "tcp://127.0.0.1:1"]),
    ("sweep --scheduler tcp no port", ["sweep", "{spec}", "--scheduler", "tcp://localhost"]),
    ("sweep --out /proc/foo", ["sweep", "{spec}", "--out", "/proc/foo"]),
    ("sweep --resume without --out", ["sweep", "{spec}", "--resume"]),
    ("sweep missing spec", ["sweep", "{new}.toml"]),
    ("sweep --workers 0", ["sweep", "{spec}", "--workers", "0"]),
    ("reproduce no [[auv]]", ["reproduce", "--scenario", "{no_auv}", "--out", "{new}"]),
    ("plan x_m = 1e15", ["plan", "--scenario", "{far15}", "--out", "{new}"]),
    ("plan x_m = 1e308", ["plan", "--scenario", "{far308}", "--out", "{new}"]),
    ("simulate x_m = 1e15", ["simulate", "--scenario", "{far15}", "--out", "{new}"]),
    ("reproduce x_m = 1e15", ["reproduce", "--scenario", "{far15}", "--out", "{new}"]),
    ("plan start x_m = -2e6", ["plan", "--scenario", "{far_start}"]),
    ("plan AUV beyond r_c", ["plan", "--scenario", "{deep}", "--out", "{new}"]),
    ("simulate AUV beyond r_c", ["simulate", "--scenario", "{deep}", "--out", "{new}"]),
    ("scenario validate AUV beyond r_c", ["scenario", "validate", "{deep}"]),
    ("plan route.csv of 2e7 rows", ["plan", "--scenario", "{far6}", "--out", "{new}"]),
    ("link-budget --frequency-khz 1e-9", ["link-budget", "--frequency-khz", "1e-9"]),
    ("link-budget --frequency-khz 20 --spacing-m 0.05",
     ["link-budget", "--frequency-khz", "20", "--spacing-m", "0.05"]),
    ("plan no [[auv]]", ["plan", "--scenario", "{no_auv}", "--out", "{new}"]),
    ("simulate no [[auv]]", ["simulate", "--scenario", "{no_auv}", "--out", "{new}"]),
    ("scenario show nope", ["scenario", "show", "nope"]),
    ("scenario validate bad", ["scenario", "validate", "{bad_toml}"]),
    ("scenario validate missing", ["scenario", "validate", "{new}.toml"]),
    ("scenario list --format xml", ["scenario", "list", "--format", "xml"]),
    ("unknown command", ["fly"]),
    ("error-budget --elevation-deg 0", ["error-budget", "--elevation-deg", "0"]),
    ("error-budget --elevation-deg 91", ["error-budget", "--elevation-deg", "91"]),
    ("error-budget --max-slant-range-m 5", ["error-budget", "--max-slant-range-m", "5"]),
    ("error-budget --max-slant-range-m inf", ["error-budget", "--max-slant-range-m", "inf"]),
    ("error-budget --slant-range-m beyond max", ["error-budget", "--slant-range-m", "5000"]),
    ("error-budget --slant-range-m nan", ["error-budget", "--slant-range-m", "nan"]),
    ("error-budget --array-depth-m -1", ["error-budget", "--array-depth-m", "-1"]),
    ("error-budget --array-depth-m 1e9", ["error-budget", "--array-depth-m", "1e9"]),
    ("error-budget --sound-speed-profile nope", ["error-budget", "--sound-speed-profile", "nope"]),
    ("error-budget removed spelling --profile", ["error-budget", "--profile", "nope"]),
    ("error-budget --plot user file", ["error-budget", "--plot", "{user_png}"]),
    ("error-budget --plot .txt", ["error-budget", "--plot", "{new}.txt"]),
    ("rays --array-depth-m 1e9", ["rays", "--array-depth-m", "1e9", "--out", "{new}"]),
    ("rays --array-depth-m nan", ["rays", "--array-depth-m", "nan"]),
    ("rays AUV above the array", ["rays", "--sound-speed-profile", "munk", "--array-depth-m",
                                  "50", "--depth-m", "10", "--out", "{new}"]),
    ("rays AUV below the profile", ["rays", "--sound-speed-profile", "baltic-ctd", "--depth-m",
                                    "200", "--out", "{new}"]),
    ("rays --horizontal-distance-m -1", ["rays", "--horizontal-distance-m", "-1"]),
    ("rays --max-range-m 0", ["rays", "--max-range-m", "0", "--out", "{new}"]),
    ("rays --sound-speed-profile nope", ["rays", "--sound-speed-profile", "nope"]),
    ("error-budget --mc-samples 0", ["error-budget", "--mc-samples", "0"]),
    ("error-budget --mc-samples 1e9", ["error-budget", "--mc-samples", "1000000000"]),
    ("error-budget --mc-samples 1.5", ["error-budget", "--mc-samples", "1.5"]),
    ("error-budget --linearity-tolerance nan", ["error-budget", "--linearity-tolerance", "nan"]),
    ("calibrate --lever-arm-m nan,0,0", ["calibrate", "--plan", "circle", "--radius-m", "100",
                                         "--depth-m", "90", "--lever-arm-m", "nan,0,0"]),
    ("calibrate --lever-arm-m words", ["calibrate", "--plan", "circle", "--radius-m", "100",
                                       "--depth-m", "90", "--lever-arm-m", "a,b,c"]),
    ("calibrate --gnss-vertical-noise-m inf", ["calibrate", "--plan", "box", "--radius-m", "100",
                                               "--depth-m", "90", "--gnss-vertical-noise-m",
                                               "inf"]),
    ("calibrate --yaw-rate-deg-s 100", ["calibrate", "--plan", "spin", "--radius-m", "100",
                                        "--depth-m", "90", "--yaw-rate-deg-s", "100"]),
    ("simulate --sound-speed-profile nope", ["simulate", "--sound-speed-profile", "nope"]),
    ("simulate --ekf-ray-model bent", ["simulate", "--ekf-ray-model", "bent"]),
    # the field commands
    ("plan --export .shp", ["plan", "--export", "{new}.shp", *ORIGIN]),
    ("plan --export without origin", ["plan", "--export", "{new}.plan"]),
    ("plan --export user file", ["plan", "--export", "{user_plan}", *ORIGIN]),
    ("plan --export into FILE", ["plan", "--export", "{file}/x.plan", *ORIGIN]),
    ("plan --export then bad --out", ["plan", "--export", "{new}.plan", "--out", "{file}/sub",
                                      *ORIGIN]),
    ("plan --chord-tolerance-m 0", ["plan", "--export", "{new}.plan", "--chord-tolerance-m", "0",
                                    *ORIGIN]),
    ("plan --chord-tolerance-m 1e9", ["plan", "-f", "geojson", "--chord-tolerance-m", "1e9",
                                      *ORIGIN]),
    ("plan -f geojson without origin", ["plan", "-f", "geojson"]),
    ("plan --origin-latitude-deg 91", ["plan", "-f", "geojson", "--origin-latitude-deg", "91",
                                       "--origin-longitude-deg", "0"]),
    ("plan latitude without longitude", ["plan", "-f", "geojson", "--origin-latitude-deg", "10"]),
    ("simulate --log-format without --out", ["simulate", "--log-format", "nmea", *ORIGIN]),
    ("simulate --log-format without origin", ["simulate", "--log-format", "nmea", "--out",
                                              "{new}"]),
    ("simulate --log-format csv", ["simulate", "--log-format", "csv", "--out", "{new}"]),
    ("simulate -f geojson without origin", ["simulate", "-f", "geojson"]),
    ("simulate --origin-longitude-deg 181", ["simulate", "--origin-latitude-deg", "0",
                                             "--origin-longitude-deg", "181"]),
    ("track missing log", ["track", "{new}.nmea", "--out", "{new}"]),
    ("track a log without fixes", ["track", "{file}", "--out", "{new}"]),
    ("track a folder as log", ["track", "{user}", "--out", "{new}"]),
    ("track --format kml", ["track", "{file}", "--format", "kml"]),
    ("track --acceleration-psd -1", ["track", str(EXAMPLES / "field_survey.nmea"),
                                     "--acceleration-psd", "-1"]),
    ("track --default-sigma-m 0", ["track", str(EXAMPLES / "field_survey.nmea"),
                                   "--default-sigma-m", "0"]),
    ("track latitude without longitude", ["track", str(EXAMPLES / "field_survey.nmea"),
                                          "--origin-latitude-deg", "43"]),
    # every long command is bounded (repro: these just started; the default study is ~80 s)
    ("compare-guidance --missions 100000", ["compare-guidance", "--missions", "100000",
                                            "--out", "{new}"]),
    ("compare-guidance --duration-s 1e7", ["compare-guidance", "--duration-s", "1e7",
                                           "--out", "{new}"]),
    ("compare-guidance 1e4 missions synchronous", ["compare-guidance", "-s", "paper",
                                                   "--missions", "10000", "--scheduler",
                                                   "synchronous"]),
    ("sweep 10^6 one-cell tasks", ["sweep", "{spec_tasks}", "--out", "{new}"]),
    # every name clash is refused before any work (repro: after 52 s; a raw [Errno 17])
    ("reproduce --force a user's fig3_formations.png", ["reproduce", "--out", "{clash_fig3}",
                                                        "--force"]),
    ("sweep --force a user's file 'figures'", ["sweep", "{spec}", "--out", "{clash_figures}",
                                               "--force"]),
    ("sweep --force a user's file 'tasks'", ["sweep", "{spec}", "--out", "{clash_tasks}",
                                             "--force"]),
    ("plan --export a manifest's name", ["plan", "--export", "{manifest_only}/"
                                         ".usblkit-manifest.json", *ORIGIN]),
    # live and replay
    ("live without --input", ["live"]),
    ("live --input ftp://", ["live", "-i", "ftp://127.0.0.1:21"]),
    ("live --input udp without port", ["live", "-i", "udp://127.0.0.1"]),
    ("live --input udp port 70000", ["live", "-i", "udp://127.0.0.1:70000"]),
    ("live --input no such file", ["live", "-i", "file://{new}.nmea"]),
    ("live --input rate -1", ["live", "-i", f"file://{LIVE_LOG}?rate=-1"]),
    ("live --input unknown parameter", ["live", "-i", f"file://{LIVE_LOG}?speed=2"]),
    ("live --input #format=csv", ["live", "-i", "udp://127.0.0.1:10110#format=csv"]),
    ("live --input #fmt=nmea", ["live", "-i", "udp://127.0.0.1:10110#fmt=nmea"]),
    ("live --input serial baud 9", ["live", "-i", "serial:///dev/ttyUSB0?baud=9"]),
    ("live --record user folder", ["live", "-i", f"file://{LIVE_LOG}", "--record", "{user}"]),
    ("live --record FILE", ["live", "-i", f"file://{LIVE_LOG}", "--record", "{file}"]),
    ("live --geojson user file", ["live", "-i", f"file://{LIVE_LOG}", "--geojson",
                                  "{user_plan}"]),
    ("live --guidance without autopilot", ["live", "-i", f"file://{LIVE_LOG}", "--guidance",
                                           "info"]),
    ("live --dry-run without --guidance", ["live", "-i", f"file://{LIVE_LOG}", "--dry-run"]),
    ("live --guidance nope", ["live", "-i", f"file://{LIVE_LOG}", "--guidance", "nope"]),
    ("live --mavlink ftp", ["live", "-i", f"file://{LIVE_LOG}", "--guidance", "station",
                            "--mavlink", "ftp://127.0.0.1:1"]),
    ("live --sentences gga", ["live", "-i", f"file://{LIVE_LOG}", "--sentences", "gga"]),
    ("live --nmea-out tcp", ["live", "-i", f"file://{LIVE_LOG}", "--nmea-out",
                             "tcp://127.0.0.1:10111"]),
    ("live --lag-s -1", ["live", "-i", f"file://{LIVE_LOG}", "--lag-s", "-1"]),
    ("live --format csv", ["live", "-i", f"file://{LIVE_LOG}", "--format", "csv"]),
    ("replay missing log", ["replay", "{new}.nmea", "--to", "udp://127.0.0.1:10110"]),
    ("replay --to file", ["replay", str(LIVE_LOG), "--to", "file://{new}"]),
    ("replay --to udp without port", ["replay", str(LIVE_LOG), "--to", "udp://127.0.0.1"]),
    ("replay --rate -1", ["replay", str(LIVE_LOG), "--to", "udp://127.0.0.1:10110", "--rate",
                          "-1"]),
]  # fmt: skip

CASES = _knob_cases() + _out_cases() + ISSUE_CASES


def test_the_suite_is_big_enough() -> None:
    assert len(CASES) >= 150, len(CASES)
    assert len({c[0] for c in CASES}) == len(CASES), "case names must be unique"


def _snapshot(root: Path) -> dict[str, str]:
    snap: dict[str, str] = {}
    for dirpath, _dirnames, filenames in os.walk(root):
        rel = os.path.relpath(dirpath, root)
        snap[rel + "/"] = ""
        for name in filenames:
            p = Path(dirpath) / name
            snap[os.path.join(rel, name)] = hashlib.sha256(p.read_bytes()).hexdigest()
    return snap


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(type(value))


def dump_toml(data: dict[str, Any]) -> str:
    """A TOML writer for scenario dicts (scalars, lists, tables, arrays of tables)."""
    lines = [f"{k} = {_toml(v)}" for k, v in data.items() if not isinstance(v, dict | list)
             or (isinstance(v, list) and not (v and isinstance(v[0], dict)))]  # fmt: skip

    def table(prefix: str, tab: dict[str, Any]) -> None:
        lines.append(f"[{prefix}]")
        subs = []
        for k, v in tab.items():
            if isinstance(v, dict):
                subs.append((k, v))
            else:
                lines.append(f"{k} = {_toml(v)}")
        for k, v in subs:
            table(f"{prefix}.{k}", v)

    for k, v in data.items():
        if isinstance(v, dict):
            table(k, v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {_toml(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def paper_dict() -> dict[str, Any]:
    import tomllib

    from usblkit.scenario import preset_text

    return tomllib.loads(preset_text("paper"))


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder as a user has it: notes, a plain file, a previous usblkit output, specs."""
    root = tmp_path_factory.mktemp("work")
    (root / "notes.txt").write_text("my notes\n")
    (root / "afile").write_text("a plain file\n")
    user = root / "mine"
    user.mkdir()
    (user / "data.csv").write_text("1,2,3\n")
    (user / "plot.png").write_bytes(b"\x89PNG not really")
    (user / "route.plan").write_text('{"fileType": "Plan"}\n')  # the user's own mission
    (root / "bad.toml").write_text("this is = = not toml [\n")
    (root / "spec.toml").write_text("[axes]\nm = [1, 2]\nphase_noise_rad = [0.01]\n")
    (root / "spec_huge.toml").write_text(
        "[axes]\nm = [4]\nhorizontal_distance_m = [100.0, 200.0]\n"
        "[run]\nmonte_carlo = true\nsamples = 10000000000\n"
    )
    base = paper_dict()
    no_auv = {k: v for k, v in base.items() if k != "auv"}
    (root / "no_auv.toml").write_text(dump_toml(no_auv))
    fine = dict(base, mission={**base["mission"], "duration_s": 1e5, "time_step_s": 0.001})
    (root / "fine_steps.toml").write_text(dump_toml(fine))
    auvs = [dict(name=f"A{i}", x_m=30.0 * (i % 5), y_m=30.0 * (i // 5) + 60.0, depth_m=800.0,
                 min_spacing_m=3.0) for i in range(20)]  # fmt: skip
    (root / "many_auvs.toml").write_text(dump_toml(dict(base, auv=auvs)))
    for name, x in (("far15", 1e15), ("far308", 1e308), ("far6", 1e6)):
        far = paper_dict()
        far["auv"][1]["x_m"] = x
        (root / f"{name}.toml").write_text(dump_toml(far))
    far = paper_dict()
    far["usv"]["start"]["x_m"] = -2e6
    (root / "far_start.toml").write_text(dump_toml(far))
    deep = paper_dict()
    deep["sonar"]["source_level_db"] = 190.0  # r_c = 4.6 km
    deep["auv"][0]["depth_m"] = 9000.0
    (root / "deep.toml").write_text(dump_toml(deep))
    (root / "spec_tasks.toml").write_text(
        "[axes]\nm = [1, 2, 3, 4]\nhorizontal_distance_m = { start = 0.0, stop = 3000.0, "
        "num = 250000 }\n[run]\ncells_per_task = 1\n"
    )
    (root / "manifest_only").mkdir()
    (root / "manifest_only" / ".usblkit-manifest.json").write_text("mine\n")
    (root / "manifest_user").mkdir()
    (root / "manifest_user" / ".usblkit-manifest.json").write_text('{"tool": "usblkit"}\n')
    (root / "manifest_user" / "data.csv").write_text("1,2,3\n")
    for name, clash in (("clash_fig3", "fig3_formations.png"), ("clash_figures", "figures"),
                        ("clash_tasks", "tasks")):  # fmt: skip
        (root / name).mkdir()
        (root / name / "data.csv").write_text("1,2,3\n")
        (root / name / clash).write_text("the user's own file\n")
    _bad_records(root)
    out = runner.invoke(app, ["formation", "--out", str(root / "previous"), "-f", "json"])
    assert out.exit_code == 0, out.stderr
    return root


def _bad_records(root: Path) -> None:
    """The shipped calibration run with its attitude in degrees and a roll of 100 deg in data
    row 6, and with the antenna 20 m above the water in every row."""
    lines = (EXAMPLES / "calibration_run.csv").read_text().splitlines()
    at = next(i for i, x in enumerate(lines) if x.startswith("time_s"))
    head = lines[at].replace("roll_rad", "roll_deg").replace("pitch_rad", "pitch_deg")
    rows = [x.split(",") for x in lines[at + 1 :]]
    deg = [r[:4] + [repr(math.degrees(float(v))) for v in r[4:6]] + r[6:] for r in rows]
    deg[5][4] = "100.0"
    (root / "roll_deg_run.csv").write_text(
        "\n".join([*lines[:at], head, *(",".join(r) for r in deg)]) + "\n"
    )
    high = [r[:3] + ["-20.0"] + r[4:] for r in rows]
    (root / "high_run.csv").write_text(
        "\n".join([*lines[: at + 1], *(",".join(r) for r in high)]) + "\n"
    )


def _fill(arg: str, root: Path) -> str:
    return arg.format(
        new=str(root / "never"),
        file=str(root / "afile"),
        user=str(root / "mine"),
        user_png=str(root / "mine" / "plot.png"),
        user_plan=str(root / "mine" / "route.plan"),
        spec=str(root / "spec.toml"),
        spec_huge=str(root / "spec_huge.toml"),
        bad_toml=str(root / "bad.toml"),
        no_auv=str(root / "no_auv.toml"),
        fine_steps=str(root / "fine_steps.toml"),
        many_auvs=str(root / "many_auvs.toml"),
        far15=str(root / "far15.toml"),
        far308=str(root / "far308.toml"),
        far6=str(root / "far6.toml"),
        far_start=str(root / "far_start.toml"),
        deep=str(root / "deep.toml"),
        spec_tasks=str(root / "spec_tasks.toml"),
        manifest_only=str(root / "manifest_only"),
        manifest_user=str(root / "manifest_user"),
        clash_fig3=str(root / "clash_fig3"),
        clash_figures=str(root / "clash_figures"),
        clash_tasks=str(root / "clash_tasks"),
        roll_deg_run=str(root / "roll_deg_run.csv"),
        high_run=str(root / "high_run.csv"),
    )


def assert_refused(args: list[str], root: Path) -> None:
    """Exit 2, one stderr line, no traceback, empty stdout, the work folder unchanged."""
    before = _snapshot(root)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        res = runner.invoke(app, args)
    finally:
        os.chdir(cwd)
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, (args, res.exit_code, res.stdout, res.stderr, res.exception)
    assert len(lines) == 1, (args, res.stderr)
    assert lines[0].startswith("usblkit: error: "), lines[0]
    assert "Traceback" not in res.stderr, res.stderr
    assert "internal error" not in res.stderr, res.stderr
    assert res.stdout == "", (args, res.stdout)
    assert _snapshot(root) == before, f"{args} changed the work folder"


@pytest.mark.parametrize("args", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_refused_and_harmless(work: Path, args: list[str]) -> None:
    assert_refused([_fill(a, work) for a in args], work)


# --------------------------------------------------------------------------------------------
# Messages in the user's terms: the flag or column, the value in its units, no internal names
# --------------------------------------------------------------------------------------------
PLAN = ["calibrate", "--plan", "circle"]
#: name -> (arguments, texts the line must hold, texts it must not hold); each repro the
#: message it replaced
MESSAGE_CASES: dict[str, tuple[list[str], tuple[str, ...], tuple[str, ...]]] = {
    # was: receiver_depth must be in [0, 5000] m; got 6000
    "calibrate --depth-m below the profile": (
        [*PLAN, "--radius-m", "100", "--depth-m", "6000"],
        ("the transponder at 6000 m depth", "'munk'", "0-5000 m"), ("receiver_depth", "AUV")),
    # was: an AUV is in a shadow zone of the array ...
    "calibrate --radius-m in a shadow zone": (
        [*PLAN, "--radius-m", "3000", "--depth-m", "90"],
        ("the transponder is in a shadow zone",), ("AUV",)),
    # was: auv_xyz depth must be below the array (z_auv > z_array)
    "calibrate --depth-m above the array": (
        [*PLAN, "--radius-m", "100", "--depth-m", "1"],
        ("the transponder at 1 m depth is not below the array",), ("auv_xyz", "AUV")),
    # was: turning_radius must be in (0, radius = 0.5] m; got 20
    "calibrate --turning-radius-m beyond --radius-m": (
        [*PLAN, "--radius-m", "0.5", "--depth-m", "90"],
        ("--turning-radius-m 20 m is larger than --radius-m 0.5 m",), ("turning_radius must",)),
    # was: array_depth must be in [0, 12000] m; got -1
    "error-budget --array-depth-m -1 names the flag": (
        ["error-budget", "--array-depth-m", "-1"], ("--array-depth-m", "[0, 12000] m"),
        ("array_depth must",)),
    # was: depth must be in [0, 100.031] m; got -1.48424 (a roll of 100 deg in the records)
    "calibrate records with a roll of 100 deg": (
        ["calibrate", "{roll_deg_run}"],
        ("'roll_deg', data row 6: 100.0 is outside [-45, 45] deg",), ("depth must be", "rad")),
    "calibrate records with the antenna 20 m up": (
        ["calibrate", "{high_run}"],
        ("data row 1: the array (antenna_depth_m -20 m", "'baltic-ctd' (0-100.031 m)"),
        ("depth must be",)),
    # was: receiver_depth must be in [0, 100.031] m; got 800
    "simulate with AUVs below the profile": (
        ["simulate", "--sound-speed-profile", "baltic-ctd", "--duration-s", "20"],
        ("an AUV at 800 m depth is outside the sound-speed profile 'baltic-ctd'",),
        ("receiver_depth",)),
}  # fmt: skip


@pytest.mark.parametrize("name", list(MESSAGE_CASES))
def test_messages_speak_the_users_terms(work: Path, name: str) -> None:
    args, must, must_not = MESSAGE_CASES[name]
    filled = [_fill(a, work) for a in args]
    assert_refused(filled, work)
    cwd = os.getcwd()
    os.chdir(work)
    try:
        line = runner.invoke(app, filled).stderr
    finally:
        os.chdir(cwd)
    for text in must:
        assert text in line, (text, line)
    for text in must_not:
        assert text not in line, (text, line)


# --------------------------------------------------------------------------------------------
# Hypothesis: scenario files with one bad field
# --------------------------------------------------------------------------------------------
NUMERIC_FIELDS = [
    ("environment", "sound_speed_m_s"), ("environment", "wind_speed_m_s"),
    ("environment", "shipping"), ("sonar", "source_level_db"), ("sonar", "frequency_khz"),
    ("sonar", "n_transducers"), ("sonar", "bandwidth_hz"), ("sonar", "spreading"),
    ("usbl", "spacing_m"), ("usbl", "phase_noise_rad"), ("usv", "turning_radius_m"),
    ("usv", "speed_m_s"), ("formation", "m"), ("formation", "depth_m"),
    ("formation", "map_points"), ("planner", "angle_samples"), ("montecarlo", "samples"),
    ("montecarlo", "depth_m"), ("mission", "duration_s"), ("mission", "time_step_s"),
]  # fmt: skip


def _bad_value(section: str, key: str) -> st.SearchStrategy[Any]:
    rule = field_rule(section, key)
    bad: list[st.SearchStrategy[Any]] = [
        st.sampled_from([math.nan, math.inf, -math.inf]),
        st.text(max_size=5),
        st.booleans(),
        st.lists(st.floats(0, 1), max_size=2),
    ]
    if math.isfinite(rule.hi):
        bad.append(st.floats(min_value=rule.hi, exclude_min=not rule.hi_open, max_value=1e300))
    if math.isfinite(rule.lo):
        bad.append(st.floats(max_value=rule.lo, exclude_max=not rule.lo_open, min_value=-1e300))
    if rule.kind == "int":
        bad.append(st.floats(0.5, 0.9))  # a non-integer
    return st.one_of(bad)


@st.composite
def bad_scenarios(draw: st.DrawFn) -> tuple[str, str, Any]:
    section, key = draw(st.sampled_from(NUMERIC_FIELDS))
    return section, key, draw(_bad_value(section, key))


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    case=bad_scenarios(), command=st.sampled_from(["scenario validate", "link-budget", "formation"])
)
def test_generated_bad_scenario_files(work: Path, case: tuple[str, str, Any], command: str) -> None:
    section, key, value = case
    data = paper_dict()
    data[section] = {**data[section], key: value}
    path = work / "generated.toml"
    path.write_text(dump_toml(data))
    try:
        args = [*command.split(), str(path)] if command.startswith("scenario") else [
            command, "--scenario", str(path), "--out", str(work / "never")]  # fmt: skip
        assert_refused(args, work)
    finally:
        path.unlink()


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    key=st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12),
    section=st.sampled_from(["sonar", "usbl", "formation", "planner", "montecarlo", "mission"]),
)
def test_generated_unknown_keys(work: Path, key: str, section: str) -> None:
    data = paper_dict()
    if key in data[section]:
        return
    data[section] = {**data[section], key: 1.0}
    path = work / "generated.toml"
    path.write_text(dump_toml(data))
    try:
        assert_refused(["scenario", "validate", str(path)], work)
    finally:
        path.unlink()


def test_paper_round_trips_through_the_toml_writer(tmp_path: Path) -> None:
    # the writer used above is itself checked: the paper preset survives it unchanged
    path = tmp_path / "p.toml"
    path.write_text(dump_toml(paper_dict()))
    assert load_scenario(path).to_dict() == load_scenario("paper").to_dict()
