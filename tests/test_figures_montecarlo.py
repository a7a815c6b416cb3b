"""Fig. 7 (usblkit.figures.montecarlo) built under Agg and checked for content."""

from __future__ import annotations

import io

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit.figures.montecarlo import plot_fig7
from usblkit.montecarlo import TrialDesign
from usblkit.reproduce import fig7_trials
from usblkit.usbl import MeasurementNoise, UsblArray

PAPER = {"array": UsblArray(10e3, 0.04, 1500.0), "noise": MeasurementNoise(phase=0.01)}


def test_fig7_trials_and_plot():
    calls = []
    res = fig7_trials(
        **PAPER,
        horizontal_distance=[0.0, 1500.0, 3000.0],
        n_auv=(1, 3),
        design=TrialDesign(n_samples=200, seed=1),
        progress=lambda d, t: calls.append((d, t)),
    )
    assert sorted(res) == [1, 3]
    assert calls[-1] == (2 * 3 * 200, 2 * 3 * 200)
    assert all(r.estimator == "shared-offset" for r in res.values())
    fig = plot_fig7(res)
    ax_e, ax_d = fig.axes
    # one bound curve and one Monte Carlo series per m on each panel
    assert len(ax_e.lines) >= 2
    assert len(ax_e.containers) == 2
    assert len(ax_d.containers) == 2
    # the bound curve at p = 0 for m = 1 is sqrt(2) sigma S / K (J_1 isotropic below the USV)
    K = 2 * np.pi * 10e3 * 0.04 / 1500.0
    first = ax_e.lines[0].get_ydata()[0]
    assert_allclose(first, np.sqrt(2) * 0.01 * 800.0 / K, rtol=1e-12)
    # the Monte Carlo point of m = 3 at p = 1500 is plotted where the result says
    mc = ax_e.containers[1].lines[0].get_ydata()
    assert_allclose(mc, res[3].point_error)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    assert buf.getvalue()[:4] == b"\x89PNG"


def test_plot_fig7_rejects_empty():
    with pytest.raises(ValueError, match="results must hold at least one TrialResult"):
        plot_fig7({})
