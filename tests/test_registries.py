"""The registries at the extension points: each new entry is seen everywhere, and the recipes
of docs/architecture.md name real files.

For every registry a dummy entry is added and looked for in the vocabulary, the CLI's choices
and help, and the dispatch (a dummy log format is read by the reader ``usblkit track`` uses, a
dummy export format is written by ``usblkit plan --export``, ...), then removed. The CLI builds
its choices when ``usblkit.cli`` is imported, so those checks run in a fresh interpreter that
registers the entry first, as a plug-in would.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from usblkit import vocab
from usblkit.registry import Ref, Registry

ROOT = Path(__file__).resolve().parents[1]
ORIGIN_ARGS = ["--origin-latitude-deg", "43.2", "--origin-longitude-deg", "5.35"]
runner = CliRunner()


def run_cli(setup: str, args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``usblkit ARGS`` in a fresh interpreter after ``setup`` (which registers entries)."""
    script = "\n".join(
        [
            "import sys",
            textwrap.dedent(setup),
            "from usblkit.cli._app import app, run_app",
            f"sys.exit(run_app(app, {args!r}))",
        ]
    )
    return subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=cwd, timeout=600
    )


# ------------------------------------------------------------------------- the registry itself
def test_registry_keeps_order_refuses_duplicates_and_names_the_choices() -> None:
    reg: Registry[int] = Registry("thing")
    reg.add("b", 2, description="the second letter")
    reg.add("a", 1, description="the first letter")
    assert reg.names() == ("b", "a")
    assert list(reg) == ["b", "a"]
    assert len(reg) == 2
    assert "a" in reg
    assert "c" not in reg
    assert reg.get("a") == 1
    assert reg.entry("b").description == "the second letter"
    assert reg.describe() == "b (the second letter) or a (the first letter)"
    assert reg.describe(["a"]) == "a (the first letter)"
    with pytest.raises(ValueError, match="thing 'a' is registered already"):
        reg.add("a", 3, description="again")
    with pytest.raises(ValueError, match="thing must be one of 'b', 'a'; got 'c'"):
        reg.get("c")
    for bad in ("", " a2", "a2 "):
        with pytest.raises(ValueError, match="non-empty word"):
            reg.add(bad, 0, description="x")
    for bad_text in ("", "two\nlines", "  "):
        with pytest.raises(ValueError, match="one non-empty line"):
            reg.add("c", 0, description=bad_text)
    with reg.added("c", 3, description="the third"):
        assert reg.names() == ("b", "a", "c")
    assert "c" not in reg
    reg.remove("b")
    assert reg.names() == ("a",)
    with pytest.raises(ValueError, match="got 'b'"):
        reg.remove("b")


def test_registry_decorator_and_lazy_references() -> None:
    reg: Registry[Any] = Registry("function")

    @reg.register("twice", description="double it")
    def twice(x: int) -> int:
        return 2 * x

    assert reg.get("twice") is twice
    reg.add("join", Ref("os.path:join"), description="join paths")
    import os.path

    assert reg.get("join") is os.path.join
    with pytest.raises(ValueError, match="package.module:attribute"):
        Ref("os.path.join")


def test_every_reference_of_the_built_in_registries_loads() -> None:
    from usblkit.cli import COMMANDS
    from usblkit.registry import load
    from usblkit.reproduce import REPORT_STAGES

    for name in vocab.PROFILE_SOURCES:
        assert callable(load(vocab.PROFILE_SOURCES.get(name).loader))
    for name in vocab.LOG_FORMATS:
        spec = vocab.LOG_FORMATS.get(name)
        assert spec.reader is not None or spec.writer is not None or spec.line is not None
        for fn in (spec.reader, spec.writer, spec.line):
            assert fn is None or callable(load(fn))
    for name in vocab.EXPORT_FORMATS:
        assert callable(load(vocab.EXPORT_FORMATS.get(name).writer))
    for name in vocab.CALIBRATION_PATTERNS:
        assert callable(vocab.CALIBRATION_PATTERNS.get(name))
    for name in REPORT_STAGES:
        assert callable(load(REPORT_STAGES.get(name).run))
    for name in COMMANDS:
        assert callable(COMMANDS.get(name))


# ------------------------------------------------------------------------ sound-speed profiles
PROFILE_SETUP = """
from usblkit.ocean import SoundSpeedProfile
from usblkit.vocab import PROFILE_SOURCES, ProfileSource

def warm(argument):
    return SoundSpeedProfile.isovelocity(1490.0 + float(argument))

PROFILE_SOURCES.add("warm", ProfileSource(warm, argument="offset m/s"),
                    description="a test source")
"""
PROFILE_FILE_SETUP = """
from usblkit.profiles import parse_profile_csv
from usblkit.vocab import PROFILE_FILES, ProfileFile

PROFILE_FILES.add("knots", ProfileFile(parse_profile_csv, marker="speed_kn"),
                  description="a test layout")
"""


def test_a_new_profile_source_is_seen_by_the_loader_and_the_scenario() -> None:
    from usblkit.ocean import SoundSpeedProfile
    from usblkit.profiles import load_profile
    from usblkit.scenario import load_scenario

    def warm(argument: str) -> SoundSpeedProfile:
        return SoundSpeedProfile.isovelocity(1490.0 + float(argument))

    source = vocab.ProfileSource(warm, argument="offset m/s")
    with vocab.PROFILE_SOURCES.added("warm", source, description="a test source"):
        assert "warm-<offset m/s>" in vocab.profile_spellings()
        assert float(load_profile("warm-5").speed[0]) == 1495.0
        sc = load_scenario("paper").with_overrides({"environment.sound_speed_profile": "warm-3"})
        assert float(sc.sound_speed_profile().speed[0]) == 1493.0
    with pytest.raises(ValueError, match=r"not a named profile \(munk, baltic-ctd, isovel"):
        load_profile("warm-5")


def test_a_new_profile_source_is_in_the_cli_help(tmp_path: Path) -> None:
    res = run_cli(PROFILE_SETUP + PROFILE_FILE_SETUP, ["simulate", "--help"], tmp_path)
    assert res.returncode == 0, res.stderr
    text = " ".join(res.stdout.split())
    assert "warm-<offset m/s>" in text
    assert "or a test layout)" in text


def test_a_new_profile_file_layout_reads_its_files(tmp_path: Path) -> None:
    from usblkit.ocean import SoundSpeedProfile
    from usblkit.profiles import load_profile

    def knots(text: str, *, source: str, name: str) -> SoundSpeedProfile:
        rows = [line.split(",") for line in text.splitlines()[1:]]
        depth = [float(r[0]) for r in rows]
        speed = [float(r[1]) * 1852.0 / 3600.0 for r in rows]
        return SoundSpeedProfile(depth=depth, speed=speed, name=name)

    path = tmp_path / "cast.csv"
    path.write_text("depth_m,speed_kn\n0,2916\n100,2910\n")
    layout = vocab.ProfileFile(knots, marker="speed_kn")
    with vocab.PROFILE_FILES.added("knots", layout, description="a test layout"):
        assert float(load_profile(str(path)).speed[0]) == pytest.approx(2916 * 1852 / 3600)
    with pytest.raises(ValueError, match="missing column 'speed_m_s'"):
        load_profile(str(path))  # read as a table again


# -------------------------------------------------------------------------------- log formats
LOG_SETUP = """
from usblkit.formats import fieldlog, logwriter
from usblkit.vocab import LOG_FORMATS, LogFormat

def read_dummy(lines, *, clock_offset=0.0):
    return fieldlog.read_nmea(lines, clock_offset=clock_offset)

def dummy_line(fix, context):
    return logwriter.nmea_fix_line(fix, context)

LOG_FORMATS.add(
    "dummy",
    LogFormat(reader=read_dummy, writer=dummy_line, file_name="mission.dummy",
              target="D{address:02d}"),
    description="a test format",
)
"""


def test_a_new_log_format_is_read_and_written_through_the_registry() -> None:
    from usblkit.formats import fieldlog, logwriter

    log = "$GNGGA,060000.00,4312.0000,N,00521.0000,E,1,12,0.8,0.0,M,0.0,M,,*"
    seen: list[str] = []

    def read_dummy(lines: Any, *, clock_offset: float = 0.0) -> fieldlog.FieldLog:
        seen.append("read")
        return fieldlog.read_nmea(lines, clock_offset=clock_offset)

    spec = vocab.LogFormat(reader=read_dummy, writer=logwriter.nmea_fix_line, target="D{address}")
    with vocab.LOG_FORMATS.added("dummy", spec, description="a test format"):
        assert "dummy" in vocab.readable_log_formats()
        assert "dummy" in vocab.writable_log_formats()
        fieldlog.read_log(log, fmt="dummy")
        assert seen == ["read"]
    assert "dummy" not in vocab.readable_log_formats()
    with pytest.raises(ValueError, match="log format must be one of nmea, evologics, csv"):
        fieldlog.read_log(log, fmt="dummy")


def straight_scenario(tmp_path: Path, duration: float) -> Path:
    text = (resources.files("usblkit") / "presets" / "paper.toml").read_text()
    text = text.replace("circle_radius_m = 5.0", "circle_radius_m = 0.0")
    text = text.replace("duration_s = 7200.0", f"duration_s = {duration}")
    path = tmp_path / "straight.toml"
    path.write_text(text)
    return path


def test_a_new_log_format_goes_through_simulate_and_track(tmp_path: Path) -> None:
    res = run_cli(LOG_SETUP, ["track", "--help"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert "<nmea|evologics|csv|recording|dummy>" in res.stdout
    assert "dummy (a test format)" in " ".join(res.stdout.split())
    sim = tmp_path / "sim"
    args = ["simulate", "-s", str(straight_scenario(tmp_path, 120.0)), "--seed", "3",
            "--log-format", "dummy", "--out", str(sim), "--frames", "2", "-f", "json",
            *ORIGIN_ARGS]  # fmt: skip
    res = run_cli(LOG_SETUP, args, tmp_path)
    assert res.returncode == 0, res.stderr
    log = (sim / "mission.dummy").read_text()
    assert ",D01," in log  # the format's own transponder names
    assert "D01" in (sim / "mission_log_truth.csv").read_text()
    args = ["track", str(sim / "mission.dummy"), "--format", "dummy", "--print", "json",
            *ORIGIN_ARGS]  # fmt: skip
    res = run_cli(LOG_SETUP, args, tmp_path)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["format"] == "dummy"
    assert {t["target"] for t in data["targets"]} == {"D01", "D02", "D03"}
    res = run_cli("", ["track", str(sim / "mission.dummy"), "--format", "dummy"], tmp_path)
    assert res.returncode == 2
    assert "dummy" in res.stderr


# ----------------------------------------------------------------------------- export formats
EXPORT_SETUP = """
from usblkit.vocab import EXPORT_FORMATS, ExportFormat

def points_text(export):
    return "".join(f"{lat:.9f} {lon:.9f}\\n" for lat, lon in export.latlon())

EXPORT_FORMATS.add("points", ExportFormat(points_text, (".pts",)), description="a test format")
"""


def test_a_new_export_format_is_chosen_by_its_suffix() -> None:
    from usblkit.formats.exports import route_format

    fmt = vocab.ExportFormat(lambda export: "", (".pts",))
    with vocab.EXPORT_FORMATS.added("points", fmt, description="a test format"):
        assert route_format("mission.PTS") == "points"
        assert vocab.export_suffixes()[".pts"] == "points"
    with pytest.raises(ValueError, match=r"one of \.plan, \.waypoints, \.txt, \.geojson, \.kml"):
        route_format("mission.pts")


def test_a_new_export_format_is_written_by_plan(tmp_path: Path) -> None:
    res = run_cli(EXPORT_SETUP, ["plan", "--help"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert ".pts (a test format)" in " ".join(res.stdout.split())
    out = tmp_path / "route.pts"
    res = run_cli(EXPORT_SETUP, ["plan", "--export", str(out), *ORIGIN_ARGS], tmp_path)
    assert res.returncode == 0, res.stderr
    rows = [line.split() for line in out.read_text().splitlines()]
    assert len(rows) > 3
    assert all(len(r) == 2 for r in rows)


# -------------------------------------------------------------------------------- estimators
ESTIMATOR_SETUP = """
import dataclasses
from usblkit.montecarlo.estimators import RANGE, paper_bound
from usblkit.vocab import ESTIMATOR_MODELS, MonteCarloModel

def range_bound(trial):
    return paper_bound(dataclasses.replace(trial, model="range"))

ESTIMATOR_MODELS.add("range-copy", MonteCarloModel(dataclasses.replace(RANGE, bound=range_bound)),
                     description="a test estimator")
"""


def test_a_new_estimator_is_in_the_vocabulary_and_runs() -> None:
    import dataclasses

    import numpy as np

    from usblkit import montecarlo as mc
    from usblkit.montecarlo.estimators import paper_bound
    from usblkit.scenario import load_scenario
    from usblkit.usbl import MeasurementNoise, UsblArray

    def range_bound(trial: Any) -> Any:
        return paper_bound(dataclasses.replace(trial, model="range"))

    model = dataclasses.replace(mc.estimator_model("range"), bound=range_bound)

    def run(name: str) -> mc.TrialResult:
        return mc.run_trials(
            mc.TrialGeometry.ring(np.array([0.0, 500.0, 2500.0]), 800.0, n_auv=2),
            array=UsblArray(10e3, 0.04, 1500.0),
            noise=MeasurementNoise(phase=0.01, timing=1e-4),
            estimator=name,
            design=mc.TrialDesign(n_samples=50, seed=3),
        )

    spec = vocab.MonteCarloModel(model)
    with vocab.ESTIMATOR_MODELS.added("range-copy", spec, description="a test estimator"):
        assert vocab.ESTIMATORS[-1] == vocab.TRIAL_MODELS[-1] == "range-copy"
        assert "range-copy" in mc.ESTIMATORS
        sc = load_scenario("paper").with_overrides({"montecarlo.estimator": "range-copy"})
        assert sc.montecarlo.estimator == "range-copy"
        copy, ref = run("range-copy"), run("range")
        assert copy.estimator == "range-copy"
        for f in dataclasses.fields(mc.TrialResult):
            if f.name != "estimator":
                a, b = getattr(copy, f.name), getattr(ref, f.name)
                assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, f.name
    assert "range-copy" not in vocab.ESTIMATORS
    assert "range-copy" not in vocab.TRIAL_MODELS
    with pytest.raises(ValueError, match="estimator must be one of 'known-depth', 'range'"):
        run("range-copy")


def test_a_new_estimator_is_a_choice_of_montecarlo(tmp_path: Path) -> None:
    res = run_cli(ESTIMATOR_SETUP, ["montecarlo", "--help"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert "<known-depth|range|shared-offset|range-copy>" in res.stdout
    assert "range-copy (a test estimator)" in " ".join(res.stdout.split())
    args = ["montecarlo", "--estimator", "range-copy", "--samples", "20", "--m", "1",
            "--horizontal-distance-m", "500", "-f", "json"]  # fmt: skip
    res = run_cli(ESTIMATOR_SETUP, args, tmp_path)
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["estimator"] == "range-copy"
    assert data["points"][0]["ratio"] > 0.0
    res = run_cli("", args, tmp_path)
    assert res.returncode == 2
    assert "range-copy" in res.stderr


# ------------------------------------------------------------------------------ report stages
@pytest.fixture
def only_cheap_stages() -> Iterator[Registry[Any]]:
    """The report-stage registry reduced to Fig. 3, restored afterwards."""
    from usblkit.reproduce import REPORT_STAGES

    saved = REPORT_STAGES.entries()
    for e in saved:
        REPORT_STAGES.remove(e.name)
    fig3 = next(e for e in saved if e.name == "fig3")
    REPORT_STAGES.add(fig3.name, fig3.value, description=fig3.description)
    try:
        yield REPORT_STAGES
    finally:
        for name in REPORT_STAGES.names():
            REPORT_STAGES.remove(name)
        for e in saved:
            REPORT_STAGES.add(e.name, e.value, description=e.description)


def test_a_new_report_stage_runs_and_lands_in_the_report(
    tmp_path: Path, only_cheap_stages: Registry[Any]
) -> None:
    from usblkit.report import FigureEntry
    from usblkit.reproduce import (
        Context,
        ReportStage,
        StageResult,
        all_stages,
        reproduce,
        save_stage_figure,
        stages,
    )
    from usblkit.scenario import load_scenario

    def stage_dummy(ctx: Context) -> StageResult:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(2, 2))
        fig.add_subplot().plot([0, 1], [0, 1])
        entry = FigureEntry(
            key="dummy",
            title="A dummy stage",
            files=save_stage_figure(ctx, fig, "dummy"),
            caption="No figure.",
            paper_claim="None.",
            finding="The dummy number is 42.",
            verdict="new",
            headline="the dummy number is 42",
            section="Beyond the paper",
        )
        return StageResult((entry,), {"dummy": {"number": 42}})

    only_cheap_stages.add("dummy", ReportStage(stage_dummy), description="beyond: dummy")
    assert [s[0] for s in all_stages()] == ["fig3", "dummy"]
    assert [s[0] for s in stages()] == ["fig3"]
    out = tmp_path / "report"
    out.mkdir()
    labels: list[str] = []
    results = reproduce(load_scenario("paper"), out, seed=1, quick=True, progress=labels.append)
    assert labels == ["Fig 3: optimal formations", "beyond: dummy"]
    assert results["dummy"] == {"number": 42}
    text = (out / "report.md").read_text()
    assert "A dummy stage" in text
    assert "The dummy number is 42." in text


# ------------------------------------------------------------------------------- CLI commands
def test_a_new_command_is_installed_listed_and_run() -> None:
    import typer

    from usblkit.cli import COMMANDS, app, install

    def hello(name: str = typer.Option("world", "--name", help="Who.")) -> None:
        """Say hello."""
        typer.echo(f"hello {name}")

    with COMMANDS.added("hello", hello, description="Say hello to a test"):
        install()
        listing = runner.invoke(app, ["--help"])
        assert "hello" in listing.stdout
        assert "Say hello to a test." in listing.stdout
        res = runner.invoke(app, ["hello", "--name", "sea"])
        assert res.exit_code == 0
        assert res.stdout == "hello sea\n"
    install()
    assert "hello" not in runner.invoke(app, ["--help"]).stdout
    assert runner.invoke(app, ["hello"]).exit_code == 2


def test_the_app_has_exactly_the_registered_commands() -> None:
    from typer.main import get_command

    from usblkit.cli import COMMANDS, app

    group: Any = get_command(app)
    names = []
    for name, cmd in group.commands.items():
        subs = getattr(cmd, "commands", None)
        names += [f"{name} {s}" for s in subs] if subs else [name]
    assert sorted(names) == sorted(COMMANDS.names())


# ----------------------------------------------------------------------------------- the docs
ARCH = (ROOT / "docs" / "architecture.md").read_text()
# ----------------------------------------------------------------------- calibration patterns
PATTERN_SETUP = """
import math
from usblkit import dubins
from usblkit.vocab import CALIBRATION_PATTERNS

def triangle(radius, turning_radius):
    poses = [(radius * math.cos(a), radius * math.sin(a), a + math.pi / 2)
             for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3, 0.0)]
    return [dubins.shortest_path(p, q, turning_radius=turning_radius)
            for p, q in zip(poses, poses[1:])]

CALIBRATION_PATTERNS.add("triangle", triangle, description="a test pattern")
"""


def _triangle(radius: float, turning_radius: float) -> list[Any]:
    from usblkit import dubins

    poses = [(radius * math.cos(a), radius * math.sin(a), a + math.pi / 2)
             for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3, 0.0)]  # fmt: skip
    return [dubins.shortest_path(p, q, turning_radius=turning_radius)
            for p, q in zip(poses, poses[1:], strict=False)]  # fmt: skip


def test_a_new_calibration_pattern_is_a_track_and_a_bound() -> None:
    from usblkit.calibration import PATTERNS, pattern_track

    with vocab.CALIBRATION_PATTERNS.added("triangle", _triangle, description="a test pattern"):
        assert "triangle" in PATTERNS
        tr = pattern_track("triangle", radius=100.0, turning_radius=20.0, center=(1.0, 2.0))
        assert len(tr.paths) == 3
        assert tr.length > 3 * math.sqrt(3) * 100.0
    assert "triangle" not in PATTERNS


def test_a_new_calibration_pattern_is_a_choice_of_calibrate_plan(tmp_path: Path) -> None:
    res = run_cli(PATTERN_SETUP, ["calibrate", "--help"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert "triangle (a test pattern)" in " ".join(res.stdout.split())
    args = ["calibrate", "--plan", "triangle", "--radius-m", "80", "--depth-m", "200",
            "--sound-speed-profile", "isovelocity-1500", "--format", "json"]  # fmt: skip
    res = run_cli(PATTERN_SETUP, args, tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["pattern"] == "triangle"


RECIPES = (
    "calibration pattern",
    "sound-speed profile source",
    "log format",
    "route export format",
    "report stage",
    "CLI command",
    "estimator",
    "guidance policy",
)


@pytest.mark.parametrize("what", RECIPES)
def test_every_registry_has_a_recipe(what: str) -> None:
    assert re.search(rf"^### How to add an? {re.escape(what)}\b", ARCH, re.M), what


def test_the_recipes_name_real_files_and_functions() -> None:
    section = ARCH[ARCH.index("## Registries at the extension points") :]
    section = section[: section.index("\n## ", 10)]
    paths = set(re.findall(r"`((?:src|tests|docs)/[\w/.<>-]+)`", section))
    assert len(paths) >= 10
    for p in paths:
        if "<" not in p:
            assert (ROOT / p).exists(), p
    import importlib

    from usblkit.cli import _app

    names = {
        "vocab.PROFILE_SOURCES": vocab.PROFILE_SOURCES,
        "vocab.LOG_FORMATS": vocab.LOG_FORMATS,
        "vocab.EXPORT_FORMATS": vocab.EXPORT_FORMATS,
        "vocab.ESTIMATOR_MODELS": vocab.ESTIMATOR_MODELS,
        "vocab.CALIBRATION_PATTERNS": vocab.CALIBRATION_PATTERNS,
        "reproduce.REPORT_STAGES": importlib.import_module("usblkit.reproduce").REPORT_STAGES,
        "cli.COMMANDS": _app.COMMANDS,
    }
    for name, reg in names.items():
        assert f"`{name}`" in section
        assert isinstance(reg, Registry)
    for dotted in re.findall(r"`((?:profiles|formats\.\w+|reproduce|cli)\.\w+)(?:\(\))?`", section):
        module, _, attr = dotted.rpartition(".")
        assert hasattr(importlib.import_module(f"usblkit.{module}"), attr), dotted
