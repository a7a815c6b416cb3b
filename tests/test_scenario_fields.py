"""The scenario field machinery on its own: a toy table exercising every kind of field."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from usblkit.scenario import Alternative, FieldRule, ScenarioError, key, keys, one_of, table
from usblkit.scenario.fields import specs
from usblkit.scenario.load import CHECKS, convert, validate_table
from usblkit.scenario.model import SECTIONS, Mission, Scenario

_OPT = FieldRule("float", None, -90.0, 90.0, unit="deg", optional=True)


@dataclass(frozen=True, kw_only=True)
class _Inner:
    v: float = key("v_m", FieldRule("float", 1.0, 0.0, 10.0, unit="m"))


@dataclass(frozen=True, kw_only=True)
class _Toy:
    speed: float = key("speed_knots", FieldRule("float", 2.0, 0.0, 10.0), si=lambda v: v * 0.5)
    pair: tuple[float, float] = keys(
        ("a_m", FieldRule("float", 0.0)), ("b_m", FieldRule("float", 0.0)), si=lambda a, b: (a, b)
    )
    position: tuple[float, float] = one_of(
        Alternative((("x_m", _OPT), ("y_m", _OPT)), lambda x, y: (x, y), "local"),
        Alternative((("lat_deg", _OPT), ("lon_deg", _OPT)), lambda a, b: (-a, -b), "geodetic"),
    )
    inner: _Inner | None = table("inner", _Inner)


def test_every_field_kind_validates_and_converts() -> None:
    data = validate_table(_Toy, {"speed_knots": 4, "lat_deg": 1, "lon_deg": 2, "inner": {}}, "[t]")
    assert data == {
        "speed_knots": 4.0,
        "a_m": 0.0,
        "b_m": 0.0,
        "lat_deg": 1.0,
        "lon_deg": 2.0,
        "inner": {"v_m": 1.0},
    }  # unset optional keys are left out
    toy = convert(_Toy, data)
    assert toy == _Toy(speed=2.0, pair=(0.0, 0.0), position=(-1.0, -2.0), inner=_Inner(v=1.0))
    assert convert(_Toy, validate_table(_Toy, {"x_m": 3, "y_m": 4}, "[t]")).inner is None


@pytest.mark.parametrize(
    ("table_", "match"),
    [
        ({}, r"^\[t\] needs exactly one of x_m, y_m \(local\) or lat_deg, lon_deg \(geodetic\)$"),
        ({"x_m": 1, "lat_deg": 1}, "needs exactly one of"),
        ({"x_m": 1}, r"^\[t\].y_m is required with x_m, y_m$"),
        ({"x_m": 1, "y_m": 1, "inner": {"v_m": 11}}, r"^\[t.inner\].v_m = 11 is invalid"),
        ({"x_m": 1, "y_m": 1, "z": 1}, r"allowed keys: a_m, b_m, lat_deg, lon_deg, speed_knots"),
    ],
)
def test_toy_table_errors(table_: dict[str, object], match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        validate_table(_Toy, table_, "[t]")


def test_field_table_is_read_off_the_dataclasses() -> None:
    root = {s.name for _, s in specs(Scenario) if s.name}
    assert root == set(SECTIONS) - {"pose"}
    assert list(SECTIONS["mission"])[3:5] == ["waypoints_east_m", "waypoints_north_m"]
    assert [a for a, _ in specs(Mission)][3] == "waypoints"


def test_cross_checks_run_on_edge_units() -> None:
    data = {
        "environment": {"sound_speed_m_s": 1500.0},
        "sonar": {"frequency_khz": 10.0},
        "usbl": {"spacing_m": 0.075},
        "mission": {"waypoints_east_m": [0.0], "waypoints_north_m": [0.0]},
    }
    with pytest.raises(ScenarioError, match=r"below half a wavelength"):
        CHECKS[0](data)  # lambda / 2 = 0.075 m exactly: not below
    data["usbl"]["spacing_m"] = math.nextafter(0.075, 0.0)
    CHECKS[0](data)


def test_an_auv_key_cannot_be_overridden(paper_scenario: Scenario) -> None:
    # this once raised a bare TypeError (list indices must be integers)
    with pytest.raises(ScenarioError, match=r"^unknown override 'auv.x_m'$"):
        paper_scenario.with_overrides({"auv.x_m": 1.0})
