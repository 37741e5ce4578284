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


class SoonReport:
    """A report at once on an event, at most one per ``period_ns``, none held back for long.

    An event (an input refused, the node's state changed) is reported at once unless a
    report of this kind went out less than ``period_ns`` [ns] before; then it is held
    back and :meth:`due` says when to report it, at the end of that period. Any report
    (the 1 Hz one too, :meth:`reported`) covers the events held back. So a burst of
    refusals is reported at its first and, within ``period_ns``, counted whole. Pure
    (time is an argument).
    """

    def __init__(self, period_ns: int = SOON_NS) -> None:
        """Nothing reported, nothing held back."""
        self.period_ns = int(period_ns)
        self.last_ns: int | None = None
        self.held = False

    def _free(self, now_ns: int) -> bool:
        return self.last_ns is None or now_ns - self.last_ns >= self.period_ns

    def event(self, now_ns: int) -> bool:
        """An event at ``now_ns``: whether to report it now (else it is held back)."""
        if self._free(now_ns):
            self.last_ns, self.held = int(now_ns), False
            return True
        self.held = True
        return False

    def due(self, now_ns: int) -> bool:
        """Whether an event held back is to be reported now (ask at least each period)."""
        if self.held and self._free(now_ns):
            self.last_ns, self.held = int(now_ns), False
            return True
        return False

    def reported(self) -> None:
        """A report went out: it covers every event held back."""
        self.held = False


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
