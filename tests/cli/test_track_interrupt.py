"""Ctrl-C always wins in ``usblkit track``: a real SIGINT at a random time while a large log is
read (the reader is the project's own, so no third-party ``except:`` can swallow it) exits 130
with one line and leaves the previous output byte for byte. 3 tries in the default tier, 20
with ``-m slow``."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _usblkit() -> list[str]:
    script = Path(sys.executable).with_name("usblkit")
    return [str(script)] if script.exists() else [sys.executable, "-m", "usblkit"]


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def big_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """~15 MB: the shipped log 250 times (the repeats are read and dropped as duplicates)."""
    text = (ROOT / "examples" / "field_survey.nmea").read_text()
    path = tmp_path_factory.mktemp("log") / "big.nmea"
    path.write_text(text * 250)
    return path


def _tries(n: int, big_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    small = ROOT / "examples" / "field_survey.nmea"
    done = subprocess.run(
        [*_usblkit(), "track", str(small), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    before = _snapshot(out)
    rng = np.random.default_rng(2024)
    env = {**os.environ, "USBLKIT_PROGRESS_DELAY_S": "0"}
    for _ in range(n):
        delay = float(rng.uniform(0.05, 2.5))
        proc = subprocess.Popen(
            [*_usblkit(), "track", str(big_log), "--out", str(out), "--force"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise AssertionError(
                f"track did not stop within 60 s of a SIGINT at {delay:.2f} s"
            ) from None
        assert proc.returncode == 130, (delay, err)
        assert "Traceback" not in err
        assert err.strip().splitlines()[-1].startswith("usblkit: interrupted"), err
        assert _snapshot(out) == before, delay


def test_sigint_at_random_times(big_log: Path, tmp_path: Path) -> None:
    _tries(3, big_log, tmp_path)


@pytest.mark.slow
def test_sigint_at_random_times_many(big_log: Path, tmp_path: Path) -> None:
    _tries(20, big_log, tmp_path)
