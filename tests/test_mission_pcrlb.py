"""The PCRLB bounds the mission's filter error, over enough missions (slow: ~30 s).

Monte Carlo against the bound, with a tolerance from the standard error: 60 survey missions
(tour guidance, fixed formation, 20 min, seeds 100-159), the mean square horizontal error of
the second half of each mission against the mean of tr P_PCRLB over the same steps. A lower
bound on the expectation: the sample mean may fall below it only by sampling error.

Why 60 and not the report's 4 (or 20 with ``--full``): a mission's mean square error is
right-skewed (a few missions have long excursions: per-mission values 0.85-13.7 m² here,
median 2.6, bound 3.1), so a small sample's mean usually lies *below* its expectation and its
standard error is underestimated. The first 12 of these seeds give 2.22 ± 0.24 m² against a
bound of 3.09 m², 3.7 SE below it; all 60 give 3.32 ± 0.28 against 3.11 (measured when this
test was written). The report's guidance study therefore tests its ratio with Student's t on
n - 1 degrees of freedom and says how few missions it has.
"""

from __future__ import annotations

import numpy as np
import pytest

from usblkit import mission
from usblkit.scenario import load_scenario

pytestmark = pytest.mark.slow

MISSIONS = 60


def test_the_pcrlb_bounds_the_survey_missions_error_within_its_standard_error() -> None:
    sc = load_scenario("survey").with_overrides(
        {"mission.duration_s": 1200.0, "mission.guidance": "tour"}
    )
    mse, bound = np.empty(MISSIONS), np.empty(MISSIONS)
    for i in range(MISSIONS):
        r = mission.simulate_scenario(sc, seed=100 + i)
        late = slice(r.times.size // 2, None)
        mse[i] = np.mean(np.sum(r.position_error[late] ** 2, axis=-1))
        bound[i] = np.mean(np.trace(r.pcrlb[late, :, :2, :2], axis1=-2, axis2=-1))
    se = float(np.std(mse, ddof=1) / np.sqrt(MISSIONS))
    # one-sided, 2.5 SE: a mean below the bound by more is not sampling error
    assert mse.mean() >= bound.mean() - 2.5 * se, (mse.mean(), se, bound.mean())
    # and the filter is near-efficient there: not far above the bound either
    assert mse.mean() <= 1.5 * bound.mean(), (mse.mean(), bound.mean())
