"""Ctrl-C at random times to every long command: exit 130, one line, the previous output kept.

Every long command is interrupted at random moments (tests/_interrupts.py: a fresh process
over a copy of that command's previous output, the SIGINT uniform over about its run time,
alternately with stderr on a pseudo-terminal and on a pipe): 3 tries each in the default tier,
20 in the slow tier (``make test-slow``). Every try must exit 130 with one line, leave the
previous output byte for byte (or the complete new one, when the signal came after the
renames), never hang, and no thread but the main one may import a module (repro:
``fim-map --points 21`` hung after a SIGINT at 2.5 s, two threads on the import lock, both
importing Rich).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from _interrupts import LongCommand, previous_output, run_tries
from usblkit.cli import app

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SEED = int(os.environ.get("USBLKIT_TEST_SIGINT_SEED", "20261224"))

SWEEP_SPEC = """scenario = "paper"
[axes]
m = [1, 3]
horizontal_distance_m = [0.0, 1500.0, 3000.0]
[run]
monte_carlo = true
samples = 4000
cells_per_task = 1
"""

#: The long commands with cheap settings (a few seconds each) and the window of the delay.
LONG: dict[str, LongCommand] = {
    "reproduce": LongCommand(("reproduce", "--quick"), 12.0),
    "simulate": LongCommand(("simulate", "--duration-s", "300", "--frames", "2"), 3.0),
    "montecarlo": LongCommand(("montecarlo", "--samples", "50000"), 3.0),
    "fim-map": LongCommand(("fim-map", "--points", "21"), 2.5),
    "fim-map-large": LongCommand(("fim-map", "--points", "1001"), 4.0),
    "plan": LongCommand(("plan", "--angle-samples", "144"), 2.5),
    "sweep": LongCommand(("sweep", "{spec}"), 4.0),
    "compare-guidance": LongCommand(("compare-guidance", "-s", "paper", "--missions", "2",
                                     "--duration-s", "60", "--formation-policy", "fixed"), 5.0),
    "calibrate": LongCommand(("calibrate", "--plan", "circle", "--radius-m", "100",
                              "--depth-m", "90"), 1.5),
    "error-budget": LongCommand(("error-budget",), 2.5),
    "track": LongCommand(("track", "{examples}/field_survey.nmea"), 3.0),
}  # fmt: skip


@pytest.fixture(scope="module")
def previous(tmp_path_factory: pytest.TempPathFactory, reproduce_quick: Path) -> dict[str, Path]:
    """Each command's previous output, made once in-process (the tries copy it); reproduce's
    is the session's (conftest.py)."""
    root = tmp_path_factory.mktemp("previous")
    spec = root / "spec.toml"
    spec.write_text(SWEEP_SPEC)
    runner = CliRunner()
    made = {"reproduce": reproduce_quick}
    for name, command in LONG.items():
        if name in made:
            continue
        args = [a.format(spec=spec, examples=EXAMPLES) for a in command.args]
        if name == "compare-guidance":
            args += ["--scheduler", "synchronous"]  # the same files, made faster
        made[name] = previous_output(runner, app, args, root / name)
    return made


def _tries(
    name: str, previous: dict[str, Path], tmp_path: Path, tries: int, window: float | None = None
) -> None:
    spec = tmp_path / "spec.toml"
    spec.write_text(SWEEP_SPEC)
    command = LONG[name]
    if window is not None:
        command = LongCommand(command.args, min(command.window, window))
    run_tries(name, command, previous[name], tmp_path, tries=tries, seed=SEED,
              fill={"spec": str(spec), "examples": str(EXAMPLES)})  # fmt: skip
    shutil.rmtree(tmp_path, ignore_errors=True)


DEFAULT_TIER = [n for n in LONG if n != "fim-map-large"]


@pytest.mark.parametrize("name", DEFAULT_TIER)
def test_ctrl_c_at_random_times(name: str, previous: dict[str, Path], tmp_path: Path) -> None:
    # the default tier: 3 tries, in the first 4 s of the long ones (reproduce's early stages)
    _tries(name, previous, tmp_path, tries=3, window=4.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LONG))
def test_ctrl_c_at_random_times_many(name: str, previous: dict[str, Path], tmp_path: Path) -> None:
    _tries(name, previous, tmp_path, tries=20)


# --------------------------------------------------------------------------------------------
# Worker processes never see a Ctrl-C (repro: compare-guidance, SIGINT at 3.7 s while its pool
# spawned: "EOFError: Ran out of input" from a child under the one line)
# --------------------------------------------------------------------------------------------
def _child_state() -> tuple[bool, object]:
    """(SIGINT blocked, SIGINT handler) as a process sees them."""
    import signal

    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()), signal.getsignal(
        signal.SIGINT
    )


def _report(queue: object) -> None:
    queue.put(_child_state())  # type: ignore[attr-defined]


def test_worker_processes_start_with_sigint_blocked_then_ignore_it() -> None:
    import multiprocessing
    import signal

    from usblkit.sweep.run import sigint_held_while_spawning, spawn_pool

    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    with sigint_held_while_spawning():  # a bare spawned process: the mask it is born with
        child = ctx.Process(target=_report, args=(queue,))
        child.start()
    assert queue.get(timeout=60)[0] is True  # blocked from the first instruction
    child.join(timeout=60)
    pool = spawn_pool(1)
    try:
        blocked, handler = pool.apply(_child_state)
    finally:
        pool.terminate()
        pool.join()
    assert blocked is False
    assert handler == signal.SIG_IGN
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, set())  # restored


def test_a_ctrl_c_while_spawning_is_raised_when_the_spawn_is_done() -> None:
    import signal

    from usblkit.sweep.run import sigint_held_while_spawning

    reached = []

    def spawn() -> None:
        with sigint_held_while_spawning():
            signal.raise_signal(signal.SIGINT)
            reached.append("the spawn went on")

    with pytest.raises(KeyboardInterrupt):
        spawn()
    assert reached == ["the spawn went on"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --------------------------------------------------------------------------------------------
# A Ctrl-C after the command has returned (repro: fim-map exited -2, killed by the signal with
# no line, when it came while Python was exiting: its finalization resets the handler)
# --------------------------------------------------------------------------------------------
LATE = """
import atexit, os, signal, time
import usblkit.cli._app as _app
real = _app.run_app
def run_app(app, args=None):
    code = real(app, args)
    if os.environ["WHEN"] == "early":  # runs before usblkit's own last exit function
        atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))
    return code
_app.run_app = run_app
if os.environ["WHEN"] == "last":  # runs after it: Python is finalizing
    atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))
from usblkit._entry import main
main()
"""


@pytest.mark.parametrize("when", ["early", "last"])
def test_a_ctrl_c_while_python_exits(when: str, tmp_path: Path) -> None:
    import subprocess
    import sys

    from _interrupts import manifest_describes

    out = tmp_path / "out"
    env = dict(os.environ, WHEN=when)
    res = subprocess.run([sys.executable, "-c", LATE, "formation", "--out", str(out)],
                         capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert manifest_describes(out)  # the command had finished: its output is in place
    assert "Traceback" not in res.stderr
    assert "Exception ignored" not in res.stderr
    if when == "early":
        assert res.returncode == 130
        assert res.stderr == "usblkit: interrupted after the output was complete and in place\n"
    else:  # from the last exit function on, a Ctrl-C is ignored: the run is over
        assert res.returncode == 0, res.stderr
        assert res.stderr == ""


LOST = """
import os, signal
import usblkit.cli._app as _app
from usblkit.cli import _output
real = _app.run_app
def run_app(app, args=None):
    code = real(app, args)
    class Garbage:
        def __del__(self):
            _output.raise_interrupt(signal.SIGINT, None)  # the handler, as the signal runs it
    Garbage()  # freed at once: the KeyboardInterrupt is raised in __del__ and ignored
    return code
_app.run_app = run_app
from usblkit._entry import main
main()
"""


def test_a_ctrl_c_lost_in_a_finalizer_after_the_output_is_still_a_ctrl_c(tmp_path: Path) -> None:
    # repro: montecarlo, SIGINT at 1.7 s just as it finished: exit 0 and no line (the
    # KeyboardInterrupt was raised in a finalizer after the commit and printed nowhere)
    import subprocess
    import sys

    from _interrupts import manifest_describes

    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-c", LOST, "formation", "--out", str(out)],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert manifest_describes(out)
    assert res.returncode == 130, res.stderr
    assert res.stderr == "usblkit: interrupted after the output was complete and in place\n"
