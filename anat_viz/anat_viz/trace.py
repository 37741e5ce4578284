"""The measured tool trace: the newest points of a stamped stream, thinned and bounded.

Pure: stamps [ns] and points [m] in, the points to draw out; no clock of its own.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np


class ToolTrace:
    """Points at least ``period_ns`` apart in stamp, the last ``duration_ns`` of them.

    ``duration_ns`` 0 keeps every point since the start. A stamp before the newest
    kept one starts the trace over (time went back: a bag played again); a repeated
    stamp is ignored.
    """

    def __init__(self, duration_ns: int, period_ns: int) -> None:
        """An empty trace."""
        self.duration_ns = duration_ns
        self.period_ns = period_ns
        self._points: deque[tuple[int, tuple[float, float, float]]] = deque()

    def wants(self, stamp_ns: int) -> bool:
        """Whether a point at ``stamp_ns`` [ns] would change the trace (read it, then)."""
        if not self._points:
            return True
        newest = self._points[-1][0]
        return stamp_ns < newest or stamp_ns >= newest + max(self.period_ns, 1)

    def add(self, stamp_ns: int, point: Sequence[float]) -> bool:
        """Add the point at ``stamp_ns``; whether the trace changed."""
        if not all(np.isfinite(point)):
            return False
        if self._points and stamp_ns < self._points[-1][0]:
            self._points.clear()
        elif self._points and stamp_ns < self._points[-1][0] + max(self.period_ns, 1):
            return False
        self._points.append((stamp_ns, (float(point[0]), float(point[1]), float(point[2]))))
        if self.duration_ns > 0:
            while self._points[0][0] < stamp_ns - self.duration_ns:
                self._points.popleft()
        return True

    def clear(self) -> None:
        """Forget every point."""
        self._points.clear()

    @property
    def newest(self) -> tuple[float, float, float] | None:
        """The newest point [m], or None."""
        return self._points[-1][1] if self._points else None

    def points(self) -> list[tuple[float, float, float]]:
        """The kept points [m], oldest first."""
        return [p for _, p in self._points]

    def __len__(self) -> int:
        """How many points are kept."""
        return len(self._points)
