"""acoustics.LinkBudget: the frozen wrapper equals the functions it wraps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from usblkit import acoustics

KW = {
    "source_level": 190.0,
    "target_strength": 10.0,
    "n_transducers": 4,
    "detection_threshold": 10.0,
    "frequency": 10e3,
    "wind_speed": 5.0,
    "shipping": 0.5,
    "bandwidth": 1.0,
    "spreading": 1.5,
}


def test_link_budget_is_eq_1_term_by_term():
    """EM, SNR, TL_max and r_c of the object against Eq. (1) assembled here from its terms
    (each term has its own hand-value test in test_acoustics.py)."""
    lb = acoustics.LinkBudget(**KW)
    d = np.array([10.0, 500.0, 2000.0])
    nl = acoustics.noise_spectrum_level(10e3, wind_speed=5.0, shipping=0.5)
    tl = acoustics.transmission_loss(d, frequency=10e3, spreading=1.5)
    no_dt = 190.0 + 10.0 + 10.0 * np.log10(4.0) - (nl + 10.0 * np.log10(1.0))
    assert_allclose(lb.echo_margin(d), no_dt - 10.0 - 2.0 * tl, rtol=1e-14)
    assert_allclose(lb.signal_to_noise_ratio(d), no_dt - 2.0 * tl, rtol=1e-14)
    assert_allclose(lb.max_transmission_loss(), 0.5 * (no_dt - 10.0), rtol=1e-14)
    # EM(r_c) = 0 (Eq. 9 is the root of Eq. 1)
    assert abs(float(lb.echo_margin(lb.detection_range()))) < 1e-9
    assert dataclasses.asdict(lb) == KW


def test_a_batch_of_links_broadcasts():
    """Array fields are a batch of links: r_c over frequencies x source levels in one call
    equals the scalar links one by one."""
    f = np.linspace(5e3, 40e3, 4)
    sl = np.array([[180.0], [200.0]])
    batch = acoustics.LinkBudget(**{**KW, "frequency": f, "source_level": sl})
    rc = acoustics.detection_range(link=batch)
    assert rc.shape == (2, 4)
    for i in range(2):
        for j in range(4):
            one = acoustics.LinkBudget(**{**KW, "frequency": f[j], "source_level": sl[i, 0]})
            assert rc[i, j] == one.detection_range()
    with pytest.raises(ValueError, match="read-only"):
        batch.frequency[0] = 1.0
    with pytest.raises(ValueError, match="frequency"):
        acoustics.LinkBudget(**{**KW, "frequency": np.array([1e3, -1.0])})


def test_link_budget_other_terms():
    lb = acoustics.LinkBudget(**KW)
    d = np.array([10.0, 500.0, 2000.0])
    assert lb.noise_level() == float(
        acoustics.noise_spectrum_level(KW["frequency"], wind_speed=5.0, shipping=0.5)
    )
    assert_allclose(
        lb.transmission_loss(d),
        acoustics.transmission_loss(d, frequency=KW["frequency"], spreading=1.5),
        rtol=0,
    )
    with pytest.raises(ValueError, match="shipping"):
        acoustics.LinkBudget(**{**KW, "shipping": 2.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        lb.source_level = 0.0  # type: ignore[misc]
