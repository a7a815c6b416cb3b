"""The benchmarks' stand-ins keep the interfaces they stand in for.

``benchmarks/bench_mission.py`` times the mission GIF against Matplotlib's ``PillowWriter``
through a shim with :class:`usblkit.figures._animation.BlitGifWriter`'s interface; a change of
that interface (``canvas``, ``lay_out``) broke the shim unnoticed until ``make bench`` ran.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from PIL import Image

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_the_pillow_writer_shim_writes_the_mission_gif(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, paper_scenario: object
) -> None:
    monkeypatch.syspath_prepend(str(BENCH))
    import bench_mission
    from usblkit import mission

    r = mission.simulate_scenario(paper_scenario, seed=0, duration=20.0)
    path = tmp_path / "p.gif"
    bench_mission._pillow_gif(r, path, frames=3)
    with Image.open(path) as im:
        assert im.n_frames == 3
    sys.modules.pop("bench_mission", None)
