"""Tests of usblkit.mission.tdma: the link decision, slot timing, round robin, the slot table."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from usblkit.mission import tdma
from usblkit.mission.tdma import FIX, NEGATIVE_MARGIN, OUT_OF_RANGE, Channel, Slot, SlotTable, Tdma

T = Tdma(
    n_auv=3,
    sound_speed=1500.0,
    turnaround_delay=0.05,
    guard_time=0.3,
    communication_range=1000.0,
    fading=0.0,
)


def test_outcome_rules_without_fading():
    rng = np.random.default_rng(0)
    assert T.receive(999.0, 0.1, rng).outcome == FIX
    assert T.receive(999.0, -0.1, rng).outcome == NEGATIVE_MARGIN
    assert T.receive(1000.5, 50.0, rng).outcome == OUT_OF_RANGE  # range wins over a good margin
    assert T.receive(1000.5, -5.0, rng).outcome == OUT_OF_RANGE


def test_one_normal_draw_per_slot_and_its_spread():
    faded = Tdma(3, 1500.0, 0.0, 0.3, 1e9, fading=3.0)
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    rx = faded.receive(100.0, 2.0, a)
    z = float(b.standard_normal())
    assert rx.fade == 3.0 * z
    assert rx.echo_margin == 2.0 + 3.0 * z
    assert a.standard_normal() == b.standard_normal()  # the streams stay in step
    fades = np.array([faded.receive(100.0, 0.0, a).fade for _ in range(4000)])
    assert abs(fades.std() - 3.0) < 4 * 3.0 / math.sqrt(2 * fades.size)


def test_slot_timing():
    t0, S = 12.0, 750.0
    reply = T.reply_time(t0, S)
    assert_allclose(reply, t0 + 2 * S / 1500.0 + 0.05, rtol=1e-15)
    assert_allclose(T.reply_end(reply), reply + 0.3, rtol=1e-15)
    # a silent AUV: the two-way time of its predicted range, capped at r_c
    assert_allclose(T.timeout_end(t0, 600.0), t0 + 2 * 600.0 / 1500.0 + 0.05 + 0.3, rtol=1e-15)
    assert_allclose(T.timeout_end(t0, 5000.0), t0 + 2 * 1000.0 / 1500.0 + 0.05 + 0.3, rtol=1e-15)


def test_channel_round_robin():
    ch = Channel()
    order = []
    for end in (1.0, 2.0, 3.5, 4.0, 6.0):
        assert ch.is_free(ch.free_at)
        order.append(ch.turn)
        ch = ch.after(end, 3)
    assert order == [0, 1, 2, 0, 1]
    assert ch.free_at == 6.0
    assert ch.is_free(6.0 - 1e-10)  # 1 ns tolerance
    assert not ch.is_free(5.9)


def test_slot_table_columns():
    slots = [
        Slot(0, 0, 0.0, 1.1, 1.4, FIX, 800.0, 5.0, 0.01),
        Slot(1, 1, 1.4, math.nan, 2.9, OUT_OF_RANGE, 1200.0, -3.0, math.nan),
    ]
    table = SlotTable.from_slots(slots)
    assert_array_equal(table.auv, [0, 1])
    assert table.auv.dtype == np.intp
    assert table.outcome.dtype == np.int8
    assert_array_equal(table.outcome, [FIX, OUT_OF_RANGE])
    assert_allclose(table.reply, [1.1, math.nan])
    assert_allclose(table.slant_range, [800.0, 1200.0])
    assert tdma.STATUS_NAMES[OUT_OF_RANGE] == "out_of_range"
