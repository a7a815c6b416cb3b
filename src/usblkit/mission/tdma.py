"""The TDMA USBL cycle: AUVs interrogated round-robin, one slot at a time.

A slot lasts the two-way travel time 2S/c plus the transponder turnaround delay τ and a guard
time (for a silent AUV, the two-way time of its predicted range, at most r_c). An AUV answers
only within the communication range r_c and when its echo margin (Eq. 1 of [1], with a
log-normal fading draw) is positive. :class:`Tdma` holds the timing and the link decision,
:class:`Channel` the round-robin state, :class:`Slot` one slot's record and
:class:`SlotTable` the log as arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from usblkit._types import FloatArray

__all__ = [
    "FIX",
    "NEGATIVE_MARGIN",
    "OUT_OF_RANGE",
    "SLOT_BUSY",
    "STATUS_NAMES",
    "Channel",
    "Reception",
    "Slot",
    "SlotTable",
    "Tdma",
]

#: Per-AUV, per-step status codes of :attr:`MissionResult.status`.
FIX, OUT_OF_RANGE, NEGATIVE_MARGIN, SLOT_BUSY = 0, 1, 2, 3
STATUS_NAMES = ("fix", "out_of_range", "negative_echo_margin", "slot_busy")


@dataclass(frozen=True)
class Reception:
    """The link's answer to one interrogation: outcome, EM with fading [dB], fading [dB]."""

    outcome: int
    echo_margin: float
    fade: float


@dataclass(frozen=True)
class Tdma:
    """Slot timing and the link decision of the TDMA cycle.

    Attributes
    ----------
    n_auv : int
        Number of AUVs m (round robin over 0 .. m-1).
    sound_speed : float
        c [m/s].
    turnaround_delay : float
        Transponder turnaround delay τ [s].
    guard_time : float
        Guard time after each reply or timeout [s].
    communication_range : float
        r_c [m]: no reply from farther.
    fading : float
        σ of the log-normal fading of the echo margin [dB].
    """

    n_auv: int
    sound_speed: float
    turnaround_delay: float
    guard_time: float
    communication_range: float
    fading: float

    def receive(
        self, slant_range: float, echo_margin: float, rng: np.random.Generator
    ) -> Reception:
        """Draw the fading (one standard normal from ``rng``) and decide the outcome."""
        fade = self.fading * float(rng.standard_normal())
        em = echo_margin + fade
        if slant_range > self.communication_range:
            outcome = OUT_OF_RANGE
        else:
            outcome = NEGATIVE_MARGIN if em < 0.0 else FIX
        return Reception(outcome, em, fade)

    def reply_time(self, start: float, slant_range: float) -> float:
        """Arrival of the reply, start + 2S/c + τ [s]."""
        return start + 2.0 * slant_range / self.sound_speed + self.turnaround_delay

    def reply_end(self, reply: float) -> float:
        """End of a slot with a reply: the reply plus the guard time [s]."""
        return reply + self.guard_time

    def timeout_end(self, start: float, predicted_range: float) -> float:
        """End of a silent slot: the two-way time of the predicted range (<= r_c), τ, guard [s]."""
        S = min(predicted_range, self.communication_range)
        return start + 2.0 * S / self.sound_speed + self.turnaround_delay + self.guard_time


@dataclass(frozen=True)
class Channel:
    """Round-robin state: the channel is free from ``free_at`` [s]; ``turn`` is asked next."""

    free_at: float = 0.0
    turn: int = 0

    def is_free(self, t: float) -> bool:
        """Whether a slot starts by time t (1 ns tolerance)."""
        return self.free_at <= t + 1e-9

    def after(self, slot_end: float, n_auv: int) -> Channel:
        """The state after the slot of ``turn`` that ends at ``slot_end``."""
        return Channel(slot_end, (self.turn + 1) % n_auv)


@dataclass(frozen=True)
class Slot:
    """One TDMA slot: AUV k interrogated at ``start`` during step ``step``.

    ``reply`` [s] and ``sigma`` [rad] are NaN without a reply; ``slant_range`` [m] is the true
    range; ``echo_margin`` [dB] includes the fading.
    """

    auv: int
    step: int
    start: float
    reply: float
    end: float
    outcome: int
    slant_range: float
    echo_margin: float
    sigma: float


@dataclass(frozen=True)
class SlotTable:
    """The slot log as arrays (n_s,) (field names as in :class:`Slot`)."""

    auv: np.ndarray
    step: np.ndarray
    start: FloatArray
    reply: FloatArray
    end: FloatArray
    outcome: np.ndarray
    slant_range: FloatArray
    echo_margin: FloatArray
    sigma: FloatArray

    @classmethod
    def from_slots(cls, slots: Sequence[Slot]) -> SlotTable:
        """Columns of the slot records (int AUV/step, int8 outcome)."""

        def col(name: str) -> FloatArray:
            return np.array([float(getattr(s, name)) for s in slots], dtype=float)

        return cls(
            auv=col("auv").astype(np.intp),
            step=col("step").astype(np.intp),
            start=col("start"),
            reply=col("reply"),
            end=col("end"),
            outcome=col("outcome").astype(np.int8),
            slant_range=col("slant_range"),
            echo_margin=col("echo_margin"),
            sigma=col("sigma"),
        )
