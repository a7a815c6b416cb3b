"""The text users copy runs: every code block of README.md and docs/*.md (tests/_docblocks.py),
the shipped example files, and the lists and counts the text quotes.

Repros of what this catches: the README's ``my.toml`` and ``run.csv`` did not exist, its
``usbl.sea_jacobian(...)`` was a literal ``...``, docs/field.md's Python block raised NameError
(``route``), the README listed 3 presets where ``scenario list`` shows 4, docs/field.md quoted
296 GGA / 235 PSIMSSB where the reader reads 297 / 234, and the README's "cost of ignoring
refraction" command showed 1.129 m against 1.006 m (the paper scenario; ``paper-at-sea`` shows
91.9 m against 1.53 m).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from _docblocks import (
    CODE,
    NOT_CODE,
    ROOT,
    SHELL,
    Block,
    blocks,
    comment_values,
    documents,
    matches,
    run_python,
    run_shell_line,
    run_toml,
    shell_lines,
    workspace,
)
from usblkit.cli import app

DOCS = documents()


def _runnable(doc: Path, *, slow: bool) -> list[Block]:
    return [b for b in blocks(doc) if b.lang in CODE and b.mark != "no-run"
            and (slow or b.mark != "slow")]  # fmt: skip


def test_every_block_says_what_it_is() -> None:
    problems = []
    for doc in DOCS:
        for b in blocks(doc):
            if not (b.lang in CODE or b.lang in NOT_CODE or b.lang.startswith("{")):
                problems.append(f"{b.where}: language {b.lang!r}: give one of "
                                f"{sorted(CODE | NOT_CODE)} (text: diagrams, output)")  # fmt: skip
            if b.mark == "no-run" and not b.reason:
                problems.append(f"{b.where}: 'no-run' needs a reason")
            if b.mark and b.lang not in CODE:
                problems.append(f"{b.where}: a {b.mark!r} mark on a block that is not code")
    assert problems == []
    ran = {d.name for d in DOCS if _runnable(d, slow=True)}
    assert {"README.md", "field.md", "calibration.md", "sweeps.md"} <= ran


def _run(doc: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *, slow: bool) -> int:
    cwd = workspace(tmp_path)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    runner = CliRunner()
    n = 0
    for b in _runnable(doc, slow=slow):
        if b.lang in SHELL:
            for line_no, line in shell_lines(b):
                code, err = run_shell_line(line, cwd, runner, app)
                assert code == 0, f"{doc.name}:{line_no}: `{line}` exited {code}: {err[-3000:]}"
                n += 1
        elif b.lang == "python":
            monkeypatch.chdir(cwd)
            run_python(b, namespace)
            n += 1
        else:
            run_toml(b)
            n += 1
    return n


@pytest.mark.parametrize("doc", [d for d in DOCS if _runnable(d, slow=False)],
                         ids=lambda d: d.name)  # fmt: skip
def test_the_blocks_run(doc: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert _run(doc, tmp_path, monkeypatch, slow=False) > 0


@pytest.mark.slow
@pytest.mark.parametrize("doc", [d for d in DOCS if any(b.mark == "slow" for b in blocks(d))],
                         ids=lambda d: d.name)  # fmt: skip
def test_every_block_runs(doc: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _run(doc, tmp_path, monkeypatch, slow=True)


# --------------------------------------------------------------------------------------------
# The runner itself
# --------------------------------------------------------------------------------------------
def test_value_comments_are_read_and_compared() -> None:
    assert comment_values("4578.77 m (Lambert-W closed form, Eq. 9)") == [
        ("num", (4578.77, "4578.77"))
    ]
    assert [v for _, v in comment_values("'RSL', 19.61 m; p.sample(0.1) -> (N, 3)")] == [
        "RSL", (19.61, "19.61")]  # fmt: skip
    assert len(comment_values("[0.6517, 0.1881] rad, [0.8422, 2.0409] s")) == 4
    assert comment_values("32.689453 dB re 1 µPa²/Hz") == [("num", (32.689453, "32.689453"))]
    assert comment_values("EM [dB], Eq. 1; the closed forms") == []
    assert matches("19.61", 19.61, 19.6149)
    assert not matches("19.61", 19.61, 19.6151)
    assert matches("1.5e4", 1.5e4, 15499.0)
    assert not matches("1.5e4", 1.5e4, 15501.0)


def test_a_wrong_value_comment_fails(tmp_path: Path) -> None:
    wrong = Block(ROOT / "README.md", 1, "python", "x = 2.0\nx * 3  # 6.1 m\n", None)
    with pytest.raises(AssertionError, match=r"README.md:3: the comment says '6.1 m'"):
        run_python(wrong, {})
    right = Block(ROOT / "README.md", 1, "python", "x = 2.0\nx * 3  # 6.0 m\n", None)
    run_python(right, {})


def test_shell_lines_strip_prompts_and_output() -> None:
    text = "$ usblkit scenario list\npaper\n$ usblkit a \\\n  --b   # c\n"
    block = Block(ROOT / "x.md", 1, "console", text, None)
    lines = list(shell_lines(block))
    assert lines == [(2, "usblkit scenario list"), (4, "usblkit a    --b   # c")]


def test_a_failing_command_fails(tmp_path: Path) -> None:
    line = "usblkit link-budget --frequency-khz -1"
    code, err = run_shell_line(line, tmp_path, CliRunner(), app)
    assert code == 2
    assert "frequency" in err


# --------------------------------------------------------------------------------------------
# What the text quotes
# --------------------------------------------------------------------------------------------
def test_the_readme_lists_every_preset() -> None:
    from usblkit.scenario import list_presets

    text = (ROOT / "README.md").read_text()
    m = re.search(r"usblkit scenario list\s+# presets: ([\w, -]+)", text)
    assert m is not None
    assert [p.strip() for p in m.group(1).split(",")] == list_presets()


def test_docs_field_quotes_what_the_reader_reads() -> None:
    from usblkit.formats import fieldlog

    text = (ROOT / "docs" / "field.md").read_text()
    m = re.search(r"the summary reads \(`([^`]+)`", text.replace("\n", " "))
    assert m is not None
    log = fieldlog.read_log((ROOT / "examples" / "field_survey.nmea").read_text(), fmt="nmea")
    assert " ".join(m.group(1).split()) == log.summary()


def test_the_example_calibration_run_is_what_its_script_makes() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_run", ROOT / "examples" /
                                                  "make_calibration_run.py")  # fmt: skip
    assert spec is not None
    assert spec.loader is not None
    make = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make)
    shipped = (ROOT / "examples" / "calibration_run.csv").read_text()
    fresh = make.records_text()

    def numbers(text: str) -> np.ndarray:
        rows = [x for x in text.splitlines() if x and not x.startswith("#")][1:]
        return np.array([[float(v) for v in r.split(",")] for r in rows])

    assert [x for x in shipped.splitlines() if x.startswith("#")] == [
        x for x in fresh.splitlines() if x.startswith("#")]  # fmt: skip
    np.testing.assert_allclose(numbers(shipped), numbers(fresh), rtol=1e-9, atol=1e-12)
    # and calibrate finds the truth it was simulated with, within 4 sigma
    from usblkit.calibration import Unknowns, calibrate, read_records_csv

    res = calibrate(read_records_csv(ROOT / "examples" / "calibration_run.csv"),
                    Unknowns(depth=True, sound_speed=True))  # fmt: skip
    truth = {**dict(zip(("east", "north", "depth"), make.TRANSPONDER_M, strict=True)),
             **dict(zip(("roll", "pitch", "yaw"), np.radians(make.MISALIGNMENT_DEG),
                        strict=True)), "sound_speed_scale": 1.0}  # fmt: skip
    for name, est, sigma in zip(res.names, res.estimate, res.sigma, strict=True):
        assert abs(est - truth[name]) < 4 * sigma, name
