"""The guidance study's power numbers (usblkit.beyond.paired_power) and its run modes.

Each number of :func:`paired_power` is checked against an independent source: the paired
t-test of SciPy (``scipy.stats.ttest_rel``: its statistic is mean d / SE, so SE = mean d / t)
and hand-evaluated sample statistics of a small table of differences.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from usblkit.beyond import STUDY_MISSIONS, paired_power


def test_paired_power_by_hand() -> None:
    # d = a - b = (-1, -2, -3, -2): mean -2, s_d² = (1 + 0 + 1 + 0) / 3, SE = s_d / 2
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([2.0, 4.0, 6.0, 6.0])
    p = paired_power(a, b)
    sd = math.sqrt(2.0 / 3.0)
    np.testing.assert_allclose(p["mean_difference"], -2.0, rtol=1e-15)
    np.testing.assert_allclose(p["sd_difference"], sd, rtol=1e-14)
    np.testing.assert_allclose(p["se_difference"], sd / 2.0, rtol=1e-14)
    np.testing.assert_allclose(p["mdd"], sd, rtol=1e-14)  # 2 SE
    np.testing.assert_allclose(p["mdd_fraction"], sd / 4.5, rtol=1e-14)  # mean(b) = 4.5
    assert p["n_missions"] == 4
    assert p["verdict"] == "lower"  # |-2| >= 2 · 0.408


def test_paired_power_matches_the_paired_t_test() -> None:
    rng = np.random.default_rng(7)
    b = 1.5 + 0.3 * rng.standard_normal(12)
    a = b - 0.05 + 0.1 * rng.standard_normal(12)
    p = paired_power(a, b)
    ref = stats.ttest_rel(a, b)
    # SE from the t statistic: t = mean d / SE; tolerance a few ulps of the two evaluations
    np.testing.assert_allclose(p["se_difference"], p["mean_difference"] / ref.statistic, rtol=1e-12)
    np.testing.assert_allclose(p["p_value"], ref.pvalue, rtol=1e-10)
    # the 2 SE rule's false-alarm rate is the t distribution's two-sided tail at 2 (11 dof)
    np.testing.assert_allclose(p["false_alarm"], 2.0 * stats.t.sf(2.0, 11), rtol=1e-12)
    # 80 % power at a one-sided z of 0.8416 above the threshold
    np.testing.assert_allclose(p["mdd_80"] / p["se_difference"], 2.0 + stats.norm.ppf(0.8), 1e-12)


@pytest.mark.parametrize(
    ("shift", "verdict"), [(-1.0, "lower"), (1.0, "higher"), (0.0, "not resolved")]
)
def test_paired_power_verdict_needs_two_standard_errors(shift: float, verdict: str) -> None:
    b = np.array([10.0, 11.0, 12.0, 13.0, 14.0])
    noise = np.array([0.1, -0.1, 0.05, -0.05, 0.0])  # SE of d = 0.0354
    assert paired_power(b + shift + noise, b)["verdict"] == verdict


def test_paired_power_one_mission_resolves_nothing() -> None:
    p = paired_power([1.0], [2.0])
    assert p["verdict"] == "not resolved"
    assert math.isnan(p["se_difference"])


def test_paired_power_refuses_unpaired_samples() -> None:
    with pytest.raises(ValueError, match="paired"):
        paired_power([1.0, 2.0], [1.0, 2.0, 3.0])


def test_study_sizes() -> None:
    assert STUDY_MISSIONS["quick"] == 2  # reproduce --quick's numbers stay what they were
    assert 2 <= STUDY_MISSIONS["default"] < STUDY_MISSIONS["full"] == 20


def test_quick_results_carry_the_mode_and_the_power(reproduce_quick: Path) -> None:
    results = json.loads((reproduce_quick / "results.json").read_text())
    assert results["mode"] == "quick"
    survey = results["guidance"]["survey"]
    assert survey["n_missions"] == STUDY_MISSIONS["quick"]
    assert survey["mode"] == "quick"
    p = survey["power"]["info/fixed - tour/fixed"]["error_mean_m"]
    assert p["n_missions"] == 2
    assert p["mdd"] == pytest.approx(2.0 * p["se_difference"], rel=1e-12)
    report = (reproduce_quick / "report.md").read_text()
    assert "paired difference vs tour/fixed" in report


@pytest.mark.parametrize(
    ("margin", "text"),
    [
        # margin = 1 - mean(policy) / mean(tour): positive when the policy's error is lower
        ((0.294, 0.037), "29.4 % ± 3.7 % lower"),
        ((-0.294, 0.037), "29.4 % ± 3.7 % higher"),
        # unresolved: the signed change of the error, so a lower error reads as a minus
        ((0.021, 0.035), "no significant difference (error -2.1 % ± 3.5 %)"),
        ((-0.021, 0.035), "no significant difference (error +2.1 % ± 3.5 %)"),
    ],
)
def test_margin_text_gives_the_sign_of_the_error_change(
    margin: tuple[float, float], text: str
) -> None:
    from usblkit.beyond import _margin_text

    assert _margin_text(list(margin), 20) == text
