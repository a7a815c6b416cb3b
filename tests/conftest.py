"""Shared fixtures: the paper's array constants, the paper scenario, and a CLI runner.

``make test`` runs the suite on two worker processes (pytest-xdist, ``--dist loadfile``): a
session fixture (``reproduce_quick``) is made once per worker that needs it, and every test
writes only under its own temporary folders, the session's state folder (one per worker) and
ports the system chose.

The constants are SPEC §2 / §4.1 of the paper: f = 10 kHz, d = 0.04 m, c = 1500 m/s and a
phase-difference sigma of 0.01 rad. They are session-scoped (hypothesis tests may use them)
and frozen (a UsblArray, a read-only mapping), so no test can change another's.
"""

from __future__ import annotations

import os
import signal
import tempfile
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

import pytest
from click.testing import Result
from typer.testing import CliRunner

from usblkit.scenario import Scenario, load_scenario
from usblkit.usbl import UsblArray

# Tests count the lines on stderr (one per error or Ctrl-C); the plain progress lines a long run
# prints there when stderr is not a terminal have their own tests, which set their interval.
os.environ.setdefault("USBLKIT_PROGRESS_INTERVAL_S", "3600")
# A job a shell started in the background (`make test &`) inherits SIGINT ignored: the Ctrl-C
# tests (and the CLI runs they start) need Python's own handler, as in a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
# usblkit's record of the single files it wrote (--plot, --export; usblkit.cli._output): the
# session's own, never the user's (subprocesses inherit it).
if not os.environ.get("USBLKIT_STATE_DIR"):
    _STATE = tempfile.TemporaryDirectory(prefix="usblkit-test-state-")
    os.environ["USBLKIT_STATE_DIR"] = _STATE.name

#: The test files that take a worker longest (seconds summed over their tests with
#: ``--durations=0``, 2026-12-24: 61, 51, 46, 27, 26, 23, 20, 18, 16, 13, 12, 10 s), longest first.
#: ``make test`` hands whole files to its two workers in collection order as each frees up
#: (``--dist loadfile --no-loadscope-reorder``); collected first, the long files no longer
#: start last while the other worker has finished (longest-first: the workers end within a
#: file of each other). The rest keep their order. A stale entry only orders, never skips.
LONGEST_FIRST = (
    "tests/test_cli_interrupts.py",
    "tests/test_explorer_browser.py",
    "tests/test_live.py",
    "tests/test_cli_safety.py",
    "tests/test_docs.py",
    "tests/test_reproduce.py",
    "tests/cli/test_cli_pty.py",
    "tests/test_figures_print.py",
    "tests/test_cli_fuzz.py",
    "tests/test_docs_run.py",
    "tests/test_cluster_loopback.py",
    "tests/test_guidance.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files of :data:`LONGEST_FIRST` first, in that order (a stable sort)."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))


_ARRAY = UsblArray(frequency=10e3, spacing=0.04, sound_speed=1500.0)
_PHASE_NOISE = 0.01


@pytest.fixture(scope="session")
def paper_array() -> UsblArray:
    """The paper's array: f = 10 kHz, d = 0.04 m, c = 1500 m/s."""
    return _ARRAY


@pytest.fixture(scope="session")
def paper_array_sigma(paper_array: UsblArray) -> Mapping[str, Any]:
    """``array`` = :func:`paper_array` and ``phase_noise`` = 0.01 rad (keyword arguments)."""
    return MappingProxyType({"array": paper_array, "phase_noise": _PHASE_NOISE})


@pytest.fixture(scope="session")
def paper_scenario() -> Scenario:
    """The ``paper`` preset (frozen, so shared by the session)."""
    return load_scenario("paper")


@pytest.fixture
def run_cli() -> Callable[..., Result]:
    """``run_cli(args, **kw)``: invoke the ``usblkit`` Typer app in-process (``CliRunner``)."""
    from usblkit.cli import app

    runner = CliRunner()

    def run(args: Sequence[str], **kw: Any) -> Result:
        return runner.invoke(app, [str(a) for a in args], **kw)

    return run


#: The figures ``reproduce --quick`` saved in the session's run ({file stem: Figure}), for the
#: print checks of tests/test_figures_print.py.
REPORT_FIGURES: dict[str, Any] = {}


@pytest.fixture(scope="session")
def reproduce_quick(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """One ``usblkit reproduce --quick`` (the scenario's own seed) per test session, read-only.

    Returns the output folder (``report.html``, ``report.md``, ``results.json``, the figures).
    Tests that only *read* the main job's outputs use it instead of running ``reproduce``
    again; tests of the command's behaviour (refusals, interrupts) still run their own.
    The figure objects it saved are kept in :data:`REPORT_FIGURES`.
    """
    from usblkit import reproduce
    from usblkit.cli import app

    save = reproduce.save_figure

    def keep(fig: Any, path: Any, **kw: Any) -> Any:
        REPORT_FIGURES[os.path.basename(str(path))] = fig
        return save(fig, path, **kw)

    out = tmp_path_factory.mktemp("reproduce-quick") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reproduce, "save_figure", keep)
        result = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out
