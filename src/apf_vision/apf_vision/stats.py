"""Percentiles of per-frame timings over one diagnostics period. Pure."""
from __future__ import annotations

import math
from typing import NamedTuple


class Percentiles(NamedTuple):
    """Median and 99th percentile of one period's samples (NaN when there were none)."""

    n: int
    p50: float
    p99: float


class Window:
    """Samples collected until :meth:`take` (a bounded number: the newest ``max_samples``)."""

    def __init__(self, max_samples: int = 1000) -> None:
        self._max = max_samples
        self._xs: list[float] = []

    def add(self, x: float) -> None:
        """One sample (non-finite ones are ignored)."""
        if math.isfinite(x):
            self._xs.append(x)
            if len(self._xs) > 2 * self._max:
                del self._xs[:-self._max]

    def take(self) -> Percentiles:
        """The percentiles of the samples since the last call, which are then forgotten."""
        xs, self._xs = sorted(self._xs[-self._max:]), []
        if not xs:
            return Percentiles(0, math.nan, math.nan)
        n = len(xs)
        return Percentiles(n, xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2]),
                           xs[min(n - 1, round(0.99 * (n - 1)))])
