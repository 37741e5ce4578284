"""Rate limits for reports, by kind; pure (no rclpy)."""

from __future__ import annotations

#: [ns] the shortest time between two /diagnostics reports a node sends at once (on a
#: refused input, on a change of its loop's state) besides its 1 Hz one.
SOON_NS = 100_000_000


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


class RecentReport:
    """The newest report and when it came, so /diagnostics can raise a level for a while.

    A refused input is logged once per kind per period, but the node's 1 Hz status must
    show it whenever one came within ``window_ns`` [ns]. Pure (time is an argument).
    """

    def __init__(self, window_ns: int = 2_000_000_000) -> None:
        """Nothing reported yet."""
        self.window_ns = int(window_ns)
        self.message: str | None = None
        self.at_ns = 0

    def note(self, message: str, now_ns: int) -> None:
        """Remember ``message`` as the newest, at ``now_ns``."""
        self.message, self.at_ns = message, int(now_ns)

    def recent(self, now_ns: int) -> str | None:
        """The newest message if it came within the window before ``now_ns``, else None."""
        if self.message is None or now_ns - self.at_ns > self.window_ns:
            return None
        return self.message
