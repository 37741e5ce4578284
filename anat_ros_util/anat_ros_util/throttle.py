"""Rate limits for reports, by kind; pure (no rclpy)."""

from __future__ import annotations


class KindThrottle:
    """At most one report of each kind per ``period_ns`` [ns], whatever the call site.

    rclpy's ``throttle_duration_sec`` limits per call site; a refusal logged from two
    places, or one place for many kinds, needs one limit per kind. Pure (time is an
    argument).
    """

    def __init__(self, period_ns: int = 5_000_000_000) -> None:
        """No kind reported yet."""
        self.period_ns = int(period_ns)
        self._last: dict[str, int] = {}

    def allow(self, kind: str, now_ns: int) -> bool:
        """Whether a report of ``kind`` may go out at ``now_ns`` (and note it if so)."""
        last = self._last.get(kind)
        if last is not None and now_ns - last < self.period_ns:
            return False
        self._last[kind] = int(now_ns)
        return True
