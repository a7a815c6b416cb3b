"""The guidance comparison at full size (slow: ``pytest -m slow tests/test_guidance_study.py``).

The same run as ``usblkit compare-guidance -s survey`` (docs/guidance.md): 20 missions per
(guidance, formation policy) pair on the survey preset. Checks what the table in
docs/guidance.md states: info's time-mean error is lower than tour's by more than two standard
errors of the paired ratio, and every policy pair ran the same missions at the same USV speed.
"""

from __future__ import annotations

import numpy as np
import pytest

from usblkit.beyond import STUDY_SCENARIOS, guidance_study
from usblkit.scenario import load_scenario
from usblkit.sweep.missions import MissionSweep


@pytest.mark.slow
def test_info_beats_tour_on_the_survey() -> None:
    spec = MissionSweep(
        load_scenario("survey"),
        n_missions=20,
        duration=STUDY_SCENARIOS["survey"],
        formation_policies=("fixed",),
    )
    study = guidance_study(spec, scheduler="processes")
    margin, se = study.margin()["info/fixed"]
    assert margin > 2.0 * se
    dist = study.sweep.columns["usv_distance_m"]
    np.testing.assert_allclose(dist, dist[0], rtol=1e-3)  # equal USV speed, equal distance
