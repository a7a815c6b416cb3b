"""Mission figures: limits fitted to the data, the formation's stop, a legible 1280 px GIF."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from PIL import Image  # noqa: E402

from usblkit import mission  # noqa: E402
from usblkit.figures.mission import (  # noqa: E402
    animate_mission,
    formation_stop_time,
    plot_mission,
)
from usblkit.scenario import load_scenario  # noqa: E402


@pytest.fixture(scope="module")
def result() -> mission.MissionResult:
    sc = load_scenario("paper").with_overrides({"mission.duration_s": 120.0})
    return mission.simulate_scenario(sc, seed=1)


def test_stop_time_is_when_the_task_points_stop(result: mission.MissionResult) -> None:
    assert formation_stop_time(result) is None  # 120 s: the formation still moves at the end
    frozen = result.task_point.copy()
    frozen[60:] = frozen[60]  # stops moving after step 60
    stopped = dataclasses.replace(result, task_point=frozen)
    assert formation_stop_time(stopped) == pytest.approx(float(result.times[60]))


def test_track_panel_is_fitted_to_the_data(result: mission.MissionResult) -> None:
    fig = plot_mission(result, title="t")
    ax_map, ax_zoom = fig.axes[:2]
    pts = np.concatenate(
        [
            result.usv_pose[:, :2],
            result.true_position[:, :, :2].reshape(-1, 2),
            result.dr_position.reshape(-1, 2),
        ]
    )
    span = np.ptp(pts, axis=0)
    x0, x1 = ax_map.get_xlim()
    y0, y1 = ax_map.get_ylim()
    # at most 10 % of the larger span as margin on each side: no empty half-panel
    margin = 0.1 * float(span.max()) + 1.0
    assert pts[:, 0].min() - margin <= x0 <= pts[:, 0].min()
    assert pts[:, 0].max() <= x1 <= pts[:, 0].max() + margin
    assert pts[:, 1].min() - margin <= y0 <= pts[:, 1].min()
    assert pts[:, 1].max() <= y1 <= pts[:, 1].max() + margin
    assert "zoom" in ax_zoom.get_title()
    # the zoom is at metre scale, where truth and EKF differ visibly
    assert np.ptp(ax_zoom.get_xlim()) < 50.0
    gap = fig.axes[-1]
    assert "between fixes" in gap.get_title()
    # the fix rates: the figure's legend, under the gap panel
    assert any("fixes (" in t.get_text() for t in fig.legends[0].get_texts())


def test_gif_is_at_least_1280_wide(result: mission.MissionResult, tmp_path: Path) -> None:
    path = animate_mission(result, tmp_path / "m.gif", frames=3)
    with Image.open(path) as im:
        assert im.size[0] >= 1280
        assert im.n_frames == 3
