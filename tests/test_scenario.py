"""Scenario files: presets, unit conversion at the edge, and every validation error."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from usblkit.scenario import ScenarioError, list_presets, load_scenario, loads


def test_presets_listed_and_load() -> None:
    assert {"paper", "paper-realistic-sl"} <= set(list_presets())
    for name in list_presets():
        assert load_scenario(name).name == name


def test_paper_preset_matches_the_paper() -> None:
    sc = load_scenario("paper")
    assert sc.sonar.source_level == 500.0  # as printed (SL, implausible: see preset comment)
    assert sc.sonar.target_strength == 3.0
    assert sc.sonar.detection_threshold == 10.0
    assert sc.sonar.frequency == 10e3  # 10 kHz -> Hz at the edge
    assert sc.sonar.n_transducers == 5
    assert sc.environment.sound_speed == 1500.0
    assert sc.environment.wind_speed == 0.2
    assert sc.environment.shipping == 0.5
    assert sc.usbl.spacing == 0.04
    assert sc.usv.turning_radius == 3.0
    assert sc.usv.start is not None
    assert sc.usv.goal is not None
    assert_allclose(sc.usv.start.as_array(), [20.0, 0.0, math.radians(60.0)])
    assert_allclose(sc.usv.goal.as_array(), [45.0, 20.0, math.radians(60.0)])
    assert_allclose(sc.circles(), [[25, 10, 3], [25, 23, 4], [36, 40, 3]])
    assert sc.montecarlo.samples == 500
    assert load_scenario("paper-realistic-sl").sonar.source_level == 190.0


def test_course_deg_is_compass() -> None:
    sc = loads("[usv.start]\nx_m = 0\ny_m = 0\ncourse_deg = 30\n")
    assert sc.usv.start is not None
    assert_allclose(sc.usv.start.heading, math.radians(60.0))  # 30 deg east of north
    sc = loads("[usv.start]\nx_m = 0\ny_m = 0\ncourse_deg = 90\n")
    assert sc.usv.start is not None
    assert_allclose(sc.usv.start.heading, 0.0, atol=1e-15)  # due east = +x


def test_degrees_become_radians() -> None:
    sc = loads("[usbl]\nheading_noise_deg = 1.5\n[formation]\nazimuth_step_deg = 90\n")
    assert_allclose(sc.usbl.heading_noise, math.radians(1.5))
    assert sc.formation.azimuth_step is not None
    assert_allclose(sc.formation.azimuth_step, math.pi / 2)
    assert loads("").formation.azimuth_step is None


def test_defaults_round_trip_through_to_dict() -> None:
    sc = load_scenario("paper")
    again = sc.with_overrides({})
    assert again == sc
    assert sc.to_dict()["sonar"]["frequency_khz"] == 10.0


def test_overrides_are_validated() -> None:
    sc = load_scenario("paper")
    assert sc.with_overrides({"sonar.source_level_db": 190, "x.y": None}).sonar.source_level == 190
    with pytest.raises(ScenarioError, match=r"\[sonar\].frequency_khz = -2"):
        sc.with_overrides({"sonar.frequency_khz": -2})
    with pytest.raises(ScenarioError, match="unknown override"):
        sc.with_overrides({"bogus.key": 1})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[sonar]\nfoo = 1\n", r"\[sonar\]: unknown key 'foo'; allowed keys: .*frequency_khz"),
        ("[sonnar]\n", "unknown section or key 'sonnar'"),
        ("[sonar]\nfrequency_khz = -1\n", r"frequency_khz = -1 .*\[0.1, 1000\] kHz"),
        ("[sonar]\nfrequency_khz = nan\n", "frequency_khz = nan"),
        ("[sonar]\nfrequency_khz = 'ten'\n", "frequency_khz = 'ten'"),
        ("[sonar]\nn_transducers = 2.5\n", "n_transducers = 2.5 .*integer"),
        ("[sonar]\nn_transducers = true\n", "n_transducers = True"),
        ("[environment]\nshipping = 1.5\n", r"shipping = 1.5 .*\[0, 1\]"),
        ("[usbl]\nsigma_model = 'magic'\n", "sigma_model = 'magic' .*'constant', 'snr'"),
        ("[usbl]\nspacing_m = 0.08\n", r"spacing_m = 0.08 .*half a wavelength"),
        ("[usv.start]\nx_m = 1\ny_m = 2\n", "exactly one of heading_deg"),
        ("[usv.start]\nx_m = 1\ny_m = 2\nheading_deg = 0\ncourse_deg = 0\n", "exactly one"),
        ("[usv.start]\nx_m = 1\nheading_deg = 0\n", r"\[usv.start\].y_m is required"),
        ("[[auv]]\nx_m = 1\ny_m = 1\ndepth_m = -5\n", r"depth_m = -5 .*\[0, 12000\] m"),
        ("[[auv]]\nx_m = 1\ny_m = 1\n", "depth_m is required"),
        ("[montecarlo]\nm_values = [1, 0]\n", r"m_values\[1\] = 0"),
        ("[montecarlo]\nm_values = []\n", "m_values = \\[\\]"),
        ("auv = 3\n", "array of tables"),
        ("[sonar\n", "not valid TOML"),
    ],
)
def test_validation_errors_name_key_value_and_range(text: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        loads(text)


def test_missing_file_and_unknown_preset(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'.*presets: paper"):
        load_scenario("nope")


def test_load_from_file(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('name = "mine"\n[sonar]\nsource_level_db = 185\n')
    sc = load_scenario(f)
    assert sc.name == "mine"
    assert sc.sonar.source_level == 185.0
    assert sc.source == str(f)


def test_estimator_choices_match_the_montecarlo_engine() -> None:
    from usblkit.montecarlo import ESTIMATORS
    from usblkit.scenario import field_rule

    assert set(field_rule("montecarlo", "estimator").choices) == set(ESTIMATORS)


def test_the_scenario_builds_the_model_objects() -> None:
    """``Scenario.array()`` and ``Scenario.link_budget()``: the objects the models take."""
    from usblkit.acoustics import LinkBudget
    from usblkit.usbl import UsblArray

    sc = load_scenario("paper-realistic-sl")
    assert sc.array() == UsblArray(
        frequency=sc.sonar.frequency,
        spacing=sc.usbl.spacing,
        sound_speed=sc.environment.sound_speed,
    )
    link = sc.link_budget()
    assert isinstance(link, LinkBudget)
    s, e = sc.sonar, sc.environment
    assert (link.source_level, link.target_strength, link.n_transducers) == (
        s.source_level, s.target_strength, s.n_transducers,
    )  # fmt: skip
    assert (link.detection_threshold, link.frequency, link.bandwidth, link.spreading) == (
        s.detection_threshold, s.frequency, s.bandwidth, s.spreading,
    )  # fmt: skip
    assert (link.wind_speed, link.shipping) == (e.wind_speed, e.shipping)
    assert link.frequency == sc.array().frequency  # one [sonar] frequency for both
