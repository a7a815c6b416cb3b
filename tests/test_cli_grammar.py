"""One CLI grammar, honest help, fast start.

* every scenario flag's range and quoted default agree with the scenario rules and the paper
  preset (one source of truth, checked here);
* every numeric option's ``--help`` shows a range and a default, enumerations are choices;
* every option with a unit has it in its name, and the old spellings are refused;
* the README's table of options is the app's;
* ``usblkit --help`` does not import NumPy, SciPy, Matplotlib, Rich or Dask, and starts far
  inside any budget (the real figure is in docs/performance.md, benchmarks/bench_cli.py).
"""

from __future__ import annotations

import enum
import json
import re
import subprocess
import sys
import time
import typing
from pathlib import Path

import pytest
from typer.main import get_command
from typer.testing import CliRunner

from usblkit.cli import app
from usblkit.cli._options import KNOBS
from usblkit.scenario import field_rule, load_scenario

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def _commands() -> dict[str, object]:
    out = {}
    group = get_command(app)
    for name, cmd in group.commands.items():  # type: ignore[attr-defined]
        if hasattr(cmd, "commands"):
            for sub, c in cmd.commands.items():
                out[f"{name} {sub}"] = c
        else:
            out[name] = cmd
    return out


@pytest.mark.parametrize("knob", list(KNOBS.values()), ids=list(KNOBS))
def test_knob_range_is_the_scenario_rule(knob: object) -> None:
    section, _, key = knob.key.partition(".")  # type: ignore[attr-defined]
    rule = field_rule(section, key)
    if knob.range:  # type: ignore[attr-defined]
        assert f"in {knob.range}" in rule.describe()  # type: ignore[attr-defined]
    else:
        assert rule.kind == "str", "a knob without a range is a choice or a name"


@pytest.mark.parametrize("knob", list(KNOBS.values()), ids=list(KNOBS))
def test_knob_default_is_the_paper_preset(knob: object) -> None:
    section, _, key = knob.key.partition(".")  # type: ignore[attr-defined]
    import tomllib

    from usblkit.scenario import preset_text

    value = tomllib.loads(preset_text("paper"))[section].get(key)
    paper = knob.paper  # type: ignore[attr-defined]
    if value is None:
        value = field_rule(section, key).default
    if value is None:
        assert paper == "optimal bearings"
    elif value == "":
        assert paper.startswith("isovelocity")
    elif isinstance(value, list):
        assert paper.split()[0].rstrip(",") == f"{value[0]:g}"
    elif isinstance(value, str):
        assert paper == value
    else:
        assert float(paper) == float(value)


def _path_or_choice(param: object) -> bool:
    """True for an option whose value is a file name or one of an enumeration's values."""
    ann = param.type_descriptor.annotation  # type: ignore[attr-defined]
    if typing.get_origin(ann) is typing.Literal:
        return True
    return isinstance(ann, type) and issubclass(ann, Path | enum.Enum)


def test_every_numeric_option_shows_range_and_default() -> None:
    for name, cmd in _commands().items():
        for p in cmd.params:  # type: ignore[attr-defined]
            if p.param_type_name != "option" or p.is_flag or p.name in ("scenario", "fmt"):
                continue
            text = p.help or ""
            if p.name in ("out", "plot", "scheduler"):
                continue
            if p.type_descriptor.annotation not in (int, float):
                continue  # a choice, a path or a name: not a numeric option
            if "Default: the scenario's" in text:
                choice = p.name in (
                    "estimator",
                    "mode",
                    "r_m_policy",
                    "ekf_ray_model",
                    "profile",
                    "sound_speed_profile",
                )  # choices or names: no range
                assert re.search(r"in [\[(]", text) or choice, (name, p.name, text)
                continue
            if _path_or_choice(p):
                continue  # a file name or a choice (enumeration) is not numeric: no range
            assert re.search(r"\d\.\.\d", text), (name, p.name, text)
            assert p.show_default or "default" in text, (name, p.name, text)


def test_enumerations_are_choices() -> None:
    for cmd, flag in (("montecarlo", "--estimator"), ("plan", "--mode"),
                      ("plan", "--r-m-policy")):  # fmt: skip
        res = runner.invoke(app, [cmd, flag, "nope"])
        assert res.exit_code == 2
        assert "is not one of" in res.stderr


#: Spellings that earlier versions accepted; each is refused now, and the error names the flag.
REMOVED = [
    ("montecarlo", "--depth", "--depth-m"),
    ("montecarlo", "--horizontal-distance", "--horizontal-distance-m"),
    ("simulate", "--duration", "--duration-s"),
    ("link-budget", "--source-level", "--source-level-db"),
    ("link-budget", "--wind-speed", "--wind-speed-m-s"),
    ("error-budget", "--profile", "--sound-speed-profile"),
    ("error-budget", "--sound-speed-error-m-s", "--sound-speed-uncertainty-m-s"),
    ("calibrate", "--radius", "--radius-m"),
    ("calibrate", "--depth", "--depth-m"),
    ("calibrate", "--profile", "--sound-speed-profile"),
]


@pytest.mark.parametrize(
    ("command", "old", "new"), REMOVED, ids=[f"{c} {o}" for c, o, _ in REMOVED]
)
def test_old_spellings_are_refused(command: str, old: str, new: str) -> None:
    res = runner.invoke(app, [command, old, "1"])
    assert res.exit_code == 2
    assert f"No such option: {old}" in res.stderr
    assert new in res.stderr  # the error suggests the current flag
    assert new in runner.invoke(app, [command, "--help"]).stdout


#: Flag suffix of each unit shown in a help text (``[m]`` -> ``--...-m``).
UNIT_SUFFIX = {"m": "-m", "s": "-s", "m/s": "-m-s", "deg": "-deg", "rad": "-rad", "Hz": "-hz",
               "kHz": "-khz"}  # fmt: skip


def test_every_option_with_a_unit_names_it() -> None:
    checked = 0
    for name, cmd in _commands().items():
        for p in cmd.params:  # type: ignore[attr-defined]
            if p.param_type_name != "option" or p.is_flag:
                continue
            unit = re.search(r"\[([^\]]+)\]", p.help or "")
            if unit is None or unit.group(1) not in UNIT_SUFFIX:
                continue
            checked += 1
            flag = max(p.opts, key=len)
            assert flag.endswith(UNIT_SUFFIX[unit.group(1)]), (name, flag, unit.group(1))
    assert checked >= 40, checked


def test_link_budget_does_not_depend_on_the_array_spacing() -> None:
    res = runner.invoke(app, ["link-budget", "--frequency-khz", "20", "-f", "json"])
    assert res.exit_code == 0, res.stderr
    ref = runner.invoke(
        app, ["link-budget", "--frequency-khz", "20", "--spacing-m", "0.01", "-f", "json"]
    )
    r_c = json.loads(res.stdout)["detection_range_m"]
    assert r_c == json.loads(ref.stdout)["detection_range_m"]
    sc = load_scenario("paper")
    scaled = json.loads(res.stdout)["provenance"]["scenario"]["usbl"]["spacing_m"]
    assert scaled == pytest.approx(sc.usbl.spacing / 2, rel=1e-12)  # d/λ kept


def test_readme_lists_exactly_the_options_of_each_command() -> None:
    readme = (ROOT / "README.md").read_text()
    rows = dict(re.findall(r"^\| `([a-z -]+)` \| (.+) \|$", readme, re.MULTILINE))
    for name, cmd in _commands().items():
        shown = []
        for p in cmd.params:  # type: ignore[attr-defined]
            if p.hidden or p.name == "help":
                continue
            shown.append(p.name.upper() if p.param_type_name == "argument" else p.opts[0])
        assert name in rows, f"README has no row for {name}"
        assert re.findall(r"`([^`]+)`", rows[name]) == shown, name


def test_help_imports_nothing_heavy() -> None:
    code = (
        "import sys; import usblkit.cli; "
        "print(sorted(m for m in ('numpy', 'scipy', 'matplotlib', 'rich', 'dask', 'xarray') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_start_up_is_far_inside_the_budget() -> None:
    # the budget is 0.5 s (docs/performance.md); this fails only far beyond it (a loaded machine)
    script = Path(sys.executable).with_name("usblkit")
    cmd = [str(script)] if script.exists() else [sys.executable, "-m", "usblkit"]
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([*cmd, "--help"], check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    assert best < 3.0, f"usblkit --help took {best:.2f} s"


_STATED = re.compile(r"(-?[\d.e+]+)\.\.(-?[\d.e+]+)(?![\d^])(, (-?[\d.e+]+) excluded)?")


def _stated_ranges() -> list[tuple[str, str, float, float, bool]]:
    """(command, flag, lo, hi, lo excluded) of every command's own numeric option, read off
    its ``--help`` text (``lo..hi``, ``lo excluded``)."""
    out = []
    for name, cmd in _commands().items():
        for p in cmd.params:  # type: ignore[attr-defined]
            if p.param_type_name != "option" or p.is_flag or p.multiple:
                continue
            if p.type_descriptor.annotation not in (int, float):
                continue
            m = _STATED.search(p.help or "")
            if m is None or "Default: the scenario's" in (p.help or ""):
                continue
            flag = max(p.opts, key=len)
            out.append((name, flag, float(m.group(1)), float(m.group(2)), bool(m.group(3))))
    return out


STATED = _stated_ranges()


def test_the_stated_ranges_were_found() -> None:
    flags = {(c, f) for c, f, *_ in STATED}
    for expected in [("calibrate", "--speed-m-s"), ("error-budget", "--mc-samples"),
                     ("rays", "--max-range-m"), ("track", "--speed-sigma-m-s")]:  # fmt: skip
        assert expected in flags, sorted(flags)


@pytest.mark.parametrize(("command", "flag", "lo", "hi", "lo_open"), STATED,
                         ids=[f"{c}{f}" for c, f, *_ in STATED])  # fmt: skip
def test_a_value_outside_the_stated_range_is_refused(
    command: str, flag: str, lo: float, hi: float, lo_open: bool
) -> None:
    """The range the help states is the range the option checks (one source): just above
    ``hi`` and at or below ``lo`` give exit 2 and a message naming the flag."""
    below = lo if lo_open else lo - max(1.0, abs(lo))
    for value in (hi + max(1.0, abs(hi)), below):
        res = runner.invoke(app, [*command.split(), flag, f"{value:g}"])
        assert res.exit_code == 2, (command, flag, value, res.output)
        assert flag in res.output, (command, flag, value, res.output)
