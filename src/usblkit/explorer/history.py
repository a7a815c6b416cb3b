"""Undo and redo for the explorer: a bounded list of immutable states with a cursor.

Every accepted edit of the page pushes the new :class:`usblkit.scenario.Scenario` (immutable,
so a state is stored as is, never copied) with a label ("move AUV 3"); undo and redo move the
cursor. A push after an undo drops the redo branch, as in every editor. Plain Python, no Bokeh.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

__all__ = ["History", "Step"]

T = TypeVar("T")

#: Edits kept for undo (the page promises at least 50).
DEFAULT_LIMIT = 100


@dataclass(frozen=True)
class Step(Generic[T]):
    """One state and the edit that led to it (``label``; "" for the first state)."""

    state: T
    label: str


class History(Generic[T]):
    """The states of a session, oldest first, with the current one at :attr:`index`.

    ``limit`` edits can be undone (the oldest are forgotten beyond it). ``same`` decides that a
    pushed state equals the current one (then nothing is recorded: a drag that ends where it
    started is no edit).
    """

    def __init__(
        self,
        initial: T,
        *,
        limit: int = DEFAULT_LIMIT,
        same: Callable[[T, T], bool] | None = None,
    ) -> None:
        if limit < 1:
            raise ValueError(f"limit must be >= 1; got {limit}")
        self._steps: list[Step[T]] = [Step(initial, "")]
        self._index = 0
        self._limit = int(limit)
        self._same = same

    @property
    def current(self) -> T:
        """The state on the page."""
        return self._steps[self._index].state

    @property
    def can_undo(self) -> bool:
        return self._index > 0

    @property
    def can_redo(self) -> bool:
        return self._index < len(self._steps) - 1

    @property
    def undo_label(self) -> str:
        """The edit that :meth:`undo` takes back ("" when none)."""
        return self._steps[self._index].label if self.can_undo else ""

    @property
    def redo_label(self) -> str:
        """The edit that :meth:`redo` does again ("" when none)."""
        return self._steps[self._index + 1].label if self.can_redo else ""

    @property
    def depth(self) -> int:
        """How many edits can be undone now."""
        return self._index

    def push(self, state: T, label: str) -> bool:
        """Record ``state`` as the result of the edit ``label``; False if it changes nothing."""
        if self._same is not None and self._same(state, self.current):
            return False
        del self._steps[self._index + 1 :]
        self._steps.append(Step(state, label))
        overflow = len(self._steps) - 1 - self._limit
        if overflow > 0:
            del self._steps[:overflow]
        self._index = len(self._steps) - 1
        return True

    def undo(self) -> Step[T] | None:
        """Go one edit back: the step undone (its label, and the state now current), or None."""
        if not self.can_undo:
            return None
        undone = self._steps[self._index]
        self._index -= 1
        return Step(self.current, undone.label)

    def redo(self) -> Step[T] | None:
        """Go one edit forward: the step redone, or None."""
        if not self.can_redo:
            return None
        self._index += 1
        return self._steps[self._index]
