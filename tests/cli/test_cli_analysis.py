"""Derived datasets (Figs 3, 5, 8, 9) and the fim-map / formation commands."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import analysis, fisher, formation

K = 2 * math.pi * 10e3 * 0.04 / 1500.0


def test_fim_map_matches_direct_fisher_information(paper_array_sigma: Mapping[str, float]) -> None:
    phi = formation.azimuths_m3(math.radians(60.0))
    mp = analysis.fim_map(
        phi, max_distance=3000.0, max_depth=1000.0, n_points=7, **paper_array_sigma
    )
    assert np.isnan(mp.lg_det[0, 0])
    for i in (1, 3, 6):
        for j in (0, 2, 6):
            auvs = formation.ring(
                azimuths=phi, horizontal_distance=mp.horizontal_distance[i], depth=mp.depth[j]
            )
            J = fisher.fisher_information(np.zeros(2), auvs, **paper_array_sigma)
            assert_allclose(mp.lg_det[i, j], np.log10(np.linalg.det(J)), rtol=1e-10)


def test_fim_map_equal_range_closed_form(paper_array_sigma: Mapping[str, float]) -> None:
    # det J_m = (K²/σ²)² / S⁴ [m² s + (1 - s)² F] (SPEC §3), s = (z/S)^4
    phi = formation.optimal_azimuths(4)
    mp = analysis.fim_map(
        phi, max_distance=2000.0, max_depth=900.0, n_points=5, **paper_array_sigma
    )
    P, Z = np.meshgrid(mp.horizontal_distance, mp.depth, indexing="ij")
    S2 = P**2 + Z**2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = Z**4 / S2**2
        det = (K**2 / 0.01**2) ** 2 / S2**2 * (16 * s + (1 - s) ** 2 * 4.0)
        expected = np.log10(det)
    ok = np.isfinite(mp.lg_det)
    assert_allclose(mp.lg_det[ok], expected[ok], rtol=1e-11)


def test_theta_sweep_m4_is_flat_and_m3_peaks_at_60_and_120(
    paper_array_sigma: Mapping[str, float],
) -> None:
    theta = np.radians(np.arange(0.0, 181.0, 5.0))
    p = np.array([0.0, 800.0, 3000.0])
    m4 = analysis.theta_sweep(
        "m4", theta=theta, horizontal_distance=p, depth=800.0, **paper_array_sigma
    )
    assert_allclose(m4.spread, 4.0, rtol=1e-12)
    assert_allclose(np.ptp(m4.lg_det, axis=0), 0.0, atol=1e-12)  # refuted paper claim (§4.3)
    m3 = analysis.theta_sweep(
        "m3", theta=theta, horizontal_distance=p, depth=800.0, **paper_array_sigma
    )
    best = np.sort(np.degrees(theta[np.argsort(m3.lg_det[:, -1])[-2:]]))
    assert_allclose(best, [60.0, 120.0])
    with pytest.raises(ValueError, match="family"):
        analysis.theta_sweep(
            "m5", theta=theta, horizontal_distance=p, depth=800.0, **paper_array_sigma
        )  # type: ignore[arg-type]


def test_formation_summary_optimum_closed_form(paper_array_sigma: Mapping[str, float]) -> None:
    for m in (1, 2, 3, 4, 5):
        s = analysis.formation_summary(
            m, horizontal_distance=900.0, depth=800.0, **paper_array_sigma
        )
        S2 = 900.0**2 + 800.0**2
        sk = (800.0**2 / S2) ** 2
        if m >= 2:
            assert_allclose(s.spread, m * m / 4, rtol=1e-12)
            # eps_p² = 4 σ² S² / (K² m (1 + s)) at the optimum
            assert_allclose(s.point_error_bound**2, 4 * 0.01**2 * S2 / (K**2 * m * (1 + sk)))
        else:
            # m = 1: J eigenvalues K²s/(σ²S²), K²/(σ²S²) -> trace J⁻¹ = σ²S²(1 + 1/s)/K²
            assert_allclose(s.point_error_bound**2, 0.01**2 * S2 * (1 + 1 / sk) / K**2)


def test_azimuths_from_step() -> None:
    assert_allclose(analysis.azimuths_from_step(3, math.radians(90)), np.radians([0, 90, 180]))
    assert_allclose(analysis.azimuths_from_step(4, None), formation.optimal_azimuths(4))
    with pytest.raises(ValueError, match="m must be"):
        analysis.azimuths_from_step(0, None)


def test_cli_fim_map_json_csv_and_figure(run_cli, tmp_path: Path) -> None:
    res = run_cli(
        [
            "fim-map",
            "--m",
            "4",
            "--alpha-deg",
            "90",
            "--points",
            "11",
            "--format",
            "json",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["spread_F"] == pytest.approx(4.0)
    assert data["azimuths_deg"] == pytest.approx([0, 90, 180, 270])
    rows = list(csv.DictReader(io.StringIO((tmp_path / "fim_map.csv").read_text())))
    assert len(rows) == 121
    row = next(r for r in rows if r["horizontal_distance_m"] == "3000" and r["depth_m"] == "1000")
    assert float(row["lg_det_J"]) == pytest.approx(data["lg_det_at_far_corner"], rel=1e-9)
    assert (tmp_path / "fim_map.png").stat().st_size > 20_000


def test_cli_formation(run_cli, tmp_path: Path) -> None:
    res = run_cli(
        [
            "formation",
            "--m",
            "3",
            "--depth-m",
            "800",
            "--horizontal-distance-m",
            "900",
            "--format",
            "json",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["spread_F"] == pytest.approx(2.25)
    assert data["lg_det_J"] == pytest.approx(-2.9193572457, abs=1e-9)
    assert data["alternative_optimum_deg"] == pytest.approx([0, 120, 240])
    assert (tmp_path / "formation.png").exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["fim-map", "--m", "0"], "--m"),
        (["fim-map", "--alpha-deg", "-10"], "azimuth_step_deg = -10"),
        (["fim-map", "--points", "2"], "map_points = 2"),
        (["formation", "--depth-m", "nan"], "depth_m = nan"),
        (["formation", "--phase-noise-rad", "0"], "phase_noise_rad = 0"),
    ],
)
def test_cli_bad_input(run_cli, tmp_path: Path, args: list[str], match: str) -> None:
    res = run_cli([*args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert match in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_fim_map_table_with_out(run_cli, tmp_path: Path) -> None:
    res = run_cli(["fim-map", "--points", "5", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "lg det J range" in res.stdout
    first = (tmp_path / "fim_map.csv").read_text().splitlines()[:2]
    assert first == ["horizontal_distance_m,depth_m,lg_det_J", "0,0,nan"]
