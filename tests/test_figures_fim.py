"""The Fisher-information figures build under Agg and contain what they claim."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Arc  # noqa: E402
from numpy.testing import assert_allclose  # noqa: E402

from usblkit import fisher, formation  # noqa: E402
from usblkit.figures.fim import fim_levels, plot_fim_map, plot_fim_maps, plot_formations  # noqa: E402


def test_fim_map_axes_and_content(paper_array_sigma: Mapping[str, float]) -> None:
    p = np.linspace(0.0, 3000.0, 31)
    z = np.linspace(5.0, 1000.0, 21)
    phi = formation.optimal_azimuths(3)
    lg = fisher.log10_det(
        fisher.fisher_information_ring(p[:, None], z[None, :], phi, **paper_array_sigma)
    )
    ax = plot_fim_map(p, z, lg, title="m = 3")
    lo, hi = ax.get_ylim()
    assert lo > hi  # depth axis inverted: USV at the top-left
    assert ax.get_xlim() == (0.0, 3000.0)
    assert ax.get_title() == "m = 3"
    assert len(ax.figure.axes) == 2  # map + colour bar
    assert any(t.get_text() for t in ax.texts)  # contour labels
    # the default levels are Fig. 5's rule (the CLI fim-map and the report agree)
    assert_allclose(ax.collections[0].levels, fim_levels(lg))
    with pytest.raises(ValueError, match="lg_det must have shape"):
        plot_fim_map(p, z, lg.T, title="bad")
    with pytest.raises(ValueError, match="finite"):
        plot_fim_map(p, z, np.full(lg.shape, -np.inf), title="bad")


def test_formations_panels() -> None:
    fig = plot_formations()
    axes = fig.axes
    assert len(axes) == 4
    n_auv = [sum(1 for line in ax.lines if line.get_marker() == "o") for ax in axes]
    assert n_auv == [2, 3, 3, 4]
    labels = [[t.get_text() for t in ax.texts if t.get_text().endswith("°")] for ax in axes]
    assert labels[0] == ["90°"]
    assert sorted(labels[1]) == ["60°", "60°"]
    assert sorted(labels[2]) == ["120°", "120°", "120°"]
    assert sorted(labels[3]) == ["45°"] * 3  # the report's m = 4 panel (90° in its note)
    assert all(any(isinstance(a, Arc) for a in ax.patches) for ax in axes)
    one = plot_formations([("m = 5", formation.optimal_azimuths(5))])
    assert "$F$ = 6.25" in one.axes[0].get_title()
    # AUV labels sit beyond their markers (radius 1), never on them
    for ax in axes:
        for t in ax.texts:
            if t.get_text().startswith("AUV"):
                assert np.hypot(*t.get_position()) > 1.1
    notes = [t.get_text() for t in axes[3].texts if "not unique" in t.get_text()]
    assert notes, "panel (d) says that the m = 4 optimum is not unique"
    with pytest.raises(ValueError, match="panels"):
        plot_formations([])


def test_fim_levels_cover_the_whole_range() -> None:
    lv = fim_levels([np.array([-4.79, 0.3]), np.array([[7.76, np.nan], [-np.inf, 1.0]])])
    assert lv[0] == -5.0
    assert lv[-1] == 8.0
    assert_allclose(np.diff(lv), 0.5)
    with pytest.raises(ValueError, match="finite"):
        fim_levels(np.array([np.nan]))


def test_fim_maps_show_each_pair_and_its_difference(paper_array_sigma: Mapping[str, float]) -> None:
    from usblkit.analysis import fim_map

    maps = [
        fim_map(
            azimuths,
            max_distance=3000.0,
            max_depth=1000.0,
            n_points=21,
            **paper_array_sigma,
        )
        for azimuths in (
            formation.azimuths_m3(np.radians(60.0)),
            formation.azimuths_m3(np.radians(90.0)),
            formation.azimuths_m4(np.radians(45.0)),
            formation.azimuths_m4(np.radians(90.0)),
        )
    ]
    fig = plot_fim_maps(["(a)", "(b)", "(c)", "(d)"], maps, pairs=((0, 1), (2, 3)))
    assert len(fig.axes) == 2 * 3 + 2  # two rows of map, map, difference; two colour bars
    maps_bar, diff_bar = fig.axes[-2:]
    assert "m}^{-4}" in maps_bar.get_xlabel()
    assert "Delta" in diff_bar.get_xlabel()
    # the difference panel holds (b) - (a): F = 2 against 2.25, so below zero away from p = 0
    d = np.asarray(maps[1].lg_det - maps[0].lg_det)
    assert np.nanmax(d) <= 1e-12 < -np.nanmin(d)
    texts = [t.get_text() for t in fig.axes[5].texts]
    assert any(t.startswith("identical: max |Δ| = 0") for t in texts)  # (d) - (c)
    assert fig.axes[2].get_title() == "(b) − (a)"
