"""The long commands under a real pseudo-terminal, and their progress lines in a pipe.

Each command runs as ``script -qec "usblkit ... > out.txt"`` would run it: stderr (and stdin)
on a pseudo-terminal, so the Rich bar really draws from its own thread, and stdout redirected
to a file. ``USBLKIT_PROGRESS_DELAY_S=0`` makes the bar appear at once instead of after 1 s,
so even short runs render it. Sizes are small (short missions, few samples, a 2-frame
animation): the point is the display under a terminal, not the numbers.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"

SWEEP_SPEC = """
scenario = "paper"
[axes]
m = [1, 3]
horizontal_distance_m = [0.0, 1500.0]
[run]
monte_carlo = true
samples = 500
seed = 11
cells_per_task = 1
"""

#: name -> (arguments, a label its progress display shows); ``{tmp}``: the test's folder.
COMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("reproduce --quick --out {tmp}/out", "Fig 7"),
    "simulate": ("simulate --duration-s 120 --frames 2 --out {tmp}/out", "simulating"),
    "montecarlo": ("montecarlo --samples 200 --out {tmp}/out", "Monte Carlo"),
    "simulate-station-adaptive": (
        "simulate --guidance station --formation-policy adaptive --duration-s 120 --frames 2 "
        "--out {tmp}/out",
        "simulating",
    ),
    "sweep": ("sweep {tmp}/spec.toml --scheduler synchronous --out {tmp}/out", "sweep"),
    "compare-guidance": (
        "compare-guidance --scenario paper --missions 1 --duration-s 60 --formation-policy fixed "
        "--scheduler synchronous --out {tmp}/out",
        "compare-guidance",
    ),
    "calibrate-plan": ("calibrate --plan box --radius-m 120 --depth-m 80 --out {tmp}/out", ""),
    "track": ("track {examples}/field_survey.nmea --out {tmp}/out", ""),
}


def _usblkit() -> list[str]:
    script = Path(sys.executable).with_name("usblkit")
    return [str(script)] if script.exists() else [sys.executable, "-m", "usblkit"]


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("FORCE_COLOR", "NO_COLOR", "TTY_COMPATIBLE", "TTY_INTERACTIVE",
                        "USBLKIT_DEBUG", "USBLKIT_PROGRESS_DELAY_S",
                        "USBLKIT_PROGRESS_INTERVAL_S", "COLUMNS", "LINES")}  # fmt: skip
    return {**env, "TERM": "xterm-256color", **extra}


def _strip(text: str) -> str:
    """The pseudo-terminal's text without escape sequences."""
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)


def run_on_pty(
    args: list[str], cwd: Path, timeout: float = 240.0, interrupt_on: str | None = None
) -> tuple[int, str, str]:
    """Run usblkit with stdin/stderr on a new pseudo-terminal, stdout to a file.

    With ``interrupt_on``, a SIGINT (Ctrl-C) is sent once that text appears on the terminal.
    Returns (exit status, what the terminal showed, stdout).
    """
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    out_path = cwd / "stdout.txt"
    env = _env(USBLKIT_PROGRESS_DELAY_S="0")
    with out_path.open("wb") as out:
        proc = subprocess.Popen([*_usblkit(), *args], cwd=cwd, stdin=slave, stdout=out,
                                stderr=slave, env=env, start_new_session=True)  # fmt: skip
    os.close(slave)
    shown = bytearray()
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.5)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # EIO: every holder of the terminal has closed it
                    break
                if not chunk:
                    break
                shown += chunk
                if interrupt_on is not None and interrupt_on in _strip(
                    shown.decode("utf-8", "replace")
                ):
                    proc.send_signal(signal.SIGINT)
                    interrupt_on = None
            elif proc.poll() is not None:
                break
        else:
            proc.kill()
            raise AssertionError(f"{args} did not finish in {timeout:g} s")
        code = proc.wait(timeout=30)
    finally:
        os.close(master)
    return code, shown.decode("utf-8", "replace"), out_path.read_text(encoding="utf-8")


#: ``reproduce --quick`` under a terminal takes ~17 s: the slow tier; a pipe's progress lines
#: and the other long commands keep the default tier's coverage of the terminal display.
_SLOW_UNDER_A_TERMINAL = {"reproduce"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.slow) if n in _SLOW_UNDER_A_TERMINAL else n
        for n in COMMANDS
    ],
)
def test_long_command_under_a_terminal(name: str, tmp_path: Path) -> None:
    (tmp_path / "spec.toml").write_text(textwrap.dedent(SWEEP_SPEC))
    template, label = COMMANDS[name]
    args = [a.format(tmp=tmp_path, examples=EXAMPLES) for a in template.split()]
    code, shown, stdout = run_on_pty(args, tmp_path)
    text = _strip(shown)
    assert code == 0, text
    assert "internal error" not in text
    assert "Traceback" not in text
    assert label in text  # the bar drew (and said what it was doing)
    assert stdout.strip(), "the command's output goes to stdout"
    assert "\x1b[" not in stdout  # no bar, cursor or colour codes in the redirected output
    assert (tmp_path / "out").is_dir()


def test_progress_lines_in_a_pipe(tmp_path: Path) -> None:
    # stderr not a terminal: one plain line per interval (lowered from 5 s to 0.05 s; the
    # Monte Carlo takes ~1 s on an idle 2-core machine), stdout pure JSON
    args = ["montecarlo", "--samples", "50000", "--format", "json", "--out", str(tmp_path / "o")]
    res = subprocess.run([*_usblkit(), *args], cwd=tmp_path, capture_output=True, text=True,
                         env=_env(USBLKIT_PROGRESS_INTERVAL_S="0.05"), timeout=240)  # fmt: skip
    assert res.returncode == 0, res.stderr
    json.loads(res.stdout)
    lines = res.stderr.splitlines()
    assert lines, "a run over the interval says how far it is"
    pattern = r"usblkit: Monte Carlo: (\d[\d,]*/\d[\d,]* samples, )?\d+ s"
    assert all(re.fullmatch(pattern, x) for x in lines), lines
    assert "\x1b[" not in res.stderr


def test_no_progress_line_for_short_work_in_a_pipe(tmp_path: Path) -> None:
    # a box within half the water depth (in shallower water the vendors' warning is printed)
    args = ["calibrate", "--plan", "box", "--radius-m", "120", "--depth-m", "400"]
    res = subprocess.run([*_usblkit(), *args], cwd=tmp_path, capture_output=True, text=True,
                         env=_env(), timeout=240)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""


def test_ctrl_c_while_the_bar_draws(tmp_path: Path) -> None:
    # SIGINT once the bar is on the terminal: one line, exit 130, no output, the bar erased
    args = ["montecarlo", "--samples", "1000000", "--force", "--out", str(tmp_path / "out")]
    code, shown, stdout = run_on_pty(args, tmp_path, interrupt_on="samples")
    text = _strip(shown)
    assert code == 130, text
    assert "Traceback" not in text
    assert "internal error" not in text
    assert text.strip().splitlines()[-1].startswith("usblkit: interrupted")
    assert stdout == ""
    assert not (tmp_path / "out").exists()
