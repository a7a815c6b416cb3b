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


def test_link_budget_wraps_the_functions():
    lb = acoustics.LinkBudget(**KW)
    d = np.array([10.0, 500.0, 2000.0])
    assert_allclose(lb.echo_margin(d), acoustics.echo_margin(d, **KW), rtol=0)
    assert lb.detection_range() == float(acoustics.detection_range(**KW))
    kw = dict(KW)
    del kw["spreading"]
    assert lb.max_transmission_loss() == acoustics.max_transmission_loss(**kw)
    # EM(r_c) = 0 (Eq. 9 is the root of Eq. 1)
    assert abs(float(lb.echo_margin(lb.detection_range()))) < 1e-9
    assert dataclasses.asdict(lb) == KW
    kw = {k: v for k, v in KW.items() if k != "detection_threshold"}
    assert_allclose(lb.signal_to_noise_ratio(d), acoustics.signal_to_noise_ratio(d, **kw), rtol=0)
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
