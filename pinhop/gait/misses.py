"""The record of what the gait's controller could not do (:class:`Misses`)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Miss", "Misses"]


@dataclass
class Miss:
    """A purpose a controller could not meet, and what it did instead."""

    t: float
    mode: str
    what: str


class Misses(list[Miss]):
    """The misses in order; one repeated within a stay in a mode (a limit met at every tick)
    is recorded once, one repeated in a later stay (the same re-plan in the next cycle)
    again."""

    def record(self, t: float, mode: str, entered: float, what: str) -> None:
        """Record ``what`` missed at t [s] in ``mode``, entered at ``entered`` [s]."""
        last = self[-1] if self else None
        if last is None or last.what != what or last.mode != mode or last.t < entered:
            self.append(Miss(t, mode, what))
