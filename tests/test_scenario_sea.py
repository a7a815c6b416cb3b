"""The at-sea scenario keys: defaults are the paper's water and array, values convert to SI,
bad values name the key, and the profile key accepts presets and files."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from usblkit.scenario import ScenarioError, load_scenario


def test_defaults_are_the_papers_water_and_array() -> None:
    sc = load_scenario("paper")
    assert not sc.at_sea
    assert sc.sound_speed_profile().speed[0] == 1500.0
    assert sc.installation().lever_arm == (0.0, 0.0, 0.0)
    assert sc.mission.ekf_ray_model == "ray-traced"


def test_values_convert_to_si(tmp_path: Path) -> None:
    table = tmp_path / "ssp.csv"
    table.write_text("depth_m,speed_m_s\n0,1510\n2000,1490\n")
    sc = load_scenario("paper").with_overrides(
        {
            "environment.sound_speed_profile": str(table),
            "environment.sound_speed_uncertainty_m_s": 0.5,
            "usbl.misalignment_roll_deg": 1.0,
            "usbl.misalignment_yaw_deg": -2.0,
            "usbl.lever_arm_forward_m": 1.5,
            "usbl.lever_arm_up_m": -4.0,
            "usbl.misalignment_residual_deg": 0.1,
            "usv.roll_pitch_noise_deg": 0.05,
            "usv.roll_amplitude_deg": 5.0,
        }
    )
    assert sc.at_sea
    assert_allclose(sc.sound_speed_profile().speed, [1510.0, 1490.0])
    assert_allclose(sc.installation().misalignment, [math.radians(1.0), 0.0, math.radians(-2.0)])
    assert sc.installation().lever_arm == (1.5, 0.0, -4.0)
    n = sc.noise()
    assert_allclose([n.misalignment, n.roll_pitch, n.sound_speed],
                    [math.radians(0.1), math.radians(0.05), 0.5])  # fmt: skip
    assert_allclose(sc.usv.roll_amplitude, math.radians(5.0))


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("usbl.misalignment_pitch_deg", 50.0, r"\[usbl\].misalignment_pitch_deg = 50"),
        ("usbl.lever_arm_port_m", 1e3, r"\[usbl\].lever_arm_port_m = 1000"),
        ("usv.roll_pitch_noise_deg", -1.0, r"\[usv\].roll_pitch_noise_deg = -1"),
        ("usv.roll_amplitude_deg", 60.0, r"\[usv\].roll_amplitude_deg = 60"),
        ("mission.ekf_ray_model", "bent", r"\[mission\].ekf_ray_model = 'bent'"),
        ("environment.sound_speed_profile", "atlantis", "not a named profile"),
        ("environment.sound_speed_uncertainty_m_s", -2.0, "sound_speed_uncertainty_m_s = -2"),
    ],
)
def test_bad_values_name_the_key(key: str, value: object, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario("paper").with_overrides({key: value})


def test_a_profile_file_named_in_a_scenario_is_relative_to_the_scenario_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # repro: a scenario in survey/ naming "cast.csv" (next to it) was read from the current
    # folder: "not a named profile ... nor a CSV file" unless run from survey/ (sweep specs
    # already resolve their scenario against the spec's folder)
    from usblkit.scenario import load_scenario

    folder = tmp_path / "survey"
    folder.mkdir()
    (folder / "cast.csv").write_text("depth_m,speed_m_s\n0,1500\n500,1490\n5000,1530\n")
    (folder / "s.toml").write_text('[environment]\nsound_speed_profile = "cast.csv"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "cast.csv").write_text("depth_m,speed_m_s\n0,1400\n5000,1400\n")  # a decoy
    monkeypatch.chdir(elsewhere)
    sc = load_scenario(Path("..") / "survey" / "s.toml")
    assert sc.environment.sound_speed_profile == str(folder / "cast.csv")
    assert sc.sound_speed_profile().speed_at(0.0) == pytest.approx(1500.0)
    # the path survives overrides, and a named profile or an absolute path is left as it is
    assert sc.with_overrides({"usbl.phase_noise_rad": 0.02}).sound_speed_profile().speed_at(
        0.0
    ) == pytest.approx(1500.0)
    (folder / "named.toml").write_text('[environment]\nsound_speed_profile = "munk"\n')
    assert load_scenario(folder / "named.toml").environment.sound_speed_profile == "munk"
    # text without a file: the current folder, as before
    from usblkit.scenario import loads

    here = loads('[environment]\nsound_speed_profile = "cast.csv"\n')
    assert here.sound_speed_profile().speed_at(0.0) == pytest.approx(1400.0)
