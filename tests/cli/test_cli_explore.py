"""``usblkit explore``: option handling (the page itself: tests/test_explorer_browser.py)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from usblkit.cli import app

pytest.importorskip("bokeh", reason="bokeh (the [explore] extra) is not installed")


def test_a_bad_scenario_fails_before_the_server_starts() -> None:
    result = CliRunner().invoke(app, ["explore", "--scenario", "nosuch", "--port", "0"])
    assert result.exit_code == 2
    assert result.stderr.startswith("usblkit: error: unknown scenario 'nosuch'")
    assert result.stdout == ""


def test_a_non_local_host_warns_and_the_server_stops_by_itself() -> None:
    # 127.0.0.2 is loopback (never reachable from elsewhere) but not the default address
    args = ["explore", "--host", "127.0.0.2", "--port", "0", "--stop-after", "0.2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "usblkit: warning: --host 127.0.0.2 makes the explorer reachable" in result.stderr
    assert "serving http://127.0.0.2:" in result.stdout


@pytest.mark.parametrize("load_s", [0.0, 1.5])
def test_a_slow_kernel_load_at_start_says_so(
    load_s: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the first start after an install compiles the kernels (~10 s): one line, not silence
    import time

    from usblkit import _kernels

    monkeypatch.setattr(_kernels, "compile_all", lambda: time.sleep(load_s) or load_s)
    args = ["explore", "--port", "0", "--stop-after", "0.2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    said = "usblkit explore: compiling the numerical kernels (once after an install, ~10 s)\n"
    assert result.stderr == (said if load_s > 1.0 else "")
    assert "serving http://127.0.0.1:" in result.stdout
