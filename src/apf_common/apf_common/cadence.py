"""A publication due at a rate on a clock (markers, status, base/state). Pure.

Counting ticks gives the wrong rate when the tick rate varies (detections plus a timer); a
cadence on the clock keeps the average rate, and restarts after a gap or a jump of the clock.
"""
from __future__ import annotations

import math


class Cadence:
    """Due every ``period_s`` of a clock."""

    def __init__(self) -> None:
        self._due_s = -math.inf   # the next due time [s]; the first call is due

    def due(self, now_s: float, period_s: float) -> bool:
        """Whether it is due at ``now_s``; if so, the next due time is set.

        The average rate is kept (the next due time is one period after this one) unless it fell
        behind by more than a period or the clock went back: then it restarts from ``now_s``.
        """
        due = self._due_s
        if now_s >= due or due - now_s > period_s:
            self._due_s = due + period_s if now_s - period_s <= due <= now_s \
                else now_s + period_s
            return True
        return False

    def restart(self, now_s: float, period_s: float) -> None:
        """Published out of turn at ``now_s``: the next one is a period later."""
        self._due_s = now_s + period_s
