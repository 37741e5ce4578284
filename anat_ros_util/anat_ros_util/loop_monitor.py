"""Statistics of a periodic loop for diagnostics: rate, jitter, overruns, input age.

Pure: the caller passes the tick times; the monitor keeps only running sums over the
current reporting window, so it costs O(1) per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class LoopReport:
    """One window of a loop: ``rate_hz`` [Hz], period mean/std/max [s], overruns."""

    ticks: int
    rate_hz: float
    period_mean_s: float
    period_std_s: float
    period_max_s: float
    overruns: int


class LoopMonitor:
    """Collect tick times [s] and report a window; overrun = period > factor x nominal."""

    def __init__(self, nominal_period_s: float, overrun_factor: float = 1.5) -> None:
        """Start an empty window for a loop of ``nominal_period_s`` [s]."""
        self.nominal = nominal_period_s
        self.threshold = overrun_factor * nominal_period_s
        self._last: float | None = None
        self._reset()

    def _reset(self) -> None:
        self._n = 0
        self._sum = 0.0
        self._sum_sq = 0.0
        self._max = 0.0
        self._overruns = 0
        self._start = self._last

    def tick(self, t: float) -> None:
        """Record a tick at time ``t`` [s] (any monotonic clock)."""
        if self._last is not None:
            period = t - self._last
            self._n += 1
            self._sum += period
            self._sum_sq += period * period
            self._max = max(self._max, period)
            if period > self.threshold:
                self._overruns += 1
        else:
            self._start = t
        self._last = t

    def report(self) -> LoopReport:
        """Return the statistics since the previous report and start a new window."""
        n = self._n
        mean = self._sum / n if n else 0.0
        var = max(self._sum_sq / n - mean * mean, 0.0) if n else 0.0
        span = (self._last - self._start) if (self._last is not None and
                                              self._start is not None) else 0.0
        rate = n / span if span > 0.0 else 0.0
        out = LoopReport(n, rate, mean, math.sqrt(var), self._max, self._overruns)
        self._reset()
        return out
