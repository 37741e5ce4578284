"""Report rate limits with synthetic time: a burst is reported at once and counted whole."""

from __future__ import annotations

from anat_ros_util.throttle import SOON_NS, SoonReport

MS = 1_000_000  # [ns]


def test_an_event_is_reported_at_once_and_a_burst_again_at_the_end_of_the_period():
    """The first of a burst at once; the rest held back to SOON_NS after it, not later."""
    soon = SoonReport(SOON_NS)
    assert soon.event(0)                      # the first: at once
    assert not soon.event(1 * MS)             # the rest of the burst: held back
    assert not soon.event(2 * MS)
    assert not soon.due(99 * MS)              # not before the period is over
    assert soon.due(100 * MS)                 # at its end: the burst counted whole
    assert not soon.due(300 * MS)             # once
    assert soon.event(300 * MS)               # a later event: at once again


def test_any_report_covers_the_events_held_back():
    """A report that went out meanwhile (the 1 Hz one) leaves nothing to report."""
    soon = SoonReport(SOON_NS)
    assert soon.event(0)
    assert not soon.event(10 * MS)
    soon.reported()
    assert not soon.due(200 * MS)


def test_a_held_back_event_opens_a_new_period():
    """Reported at the end of one period, the next event waits for the end of the next."""
    soon = SoonReport(SOON_NS)
    assert soon.event(0) and not soon.event(50 * MS)
    assert soon.due(120 * MS)
    assert not soon.event(150 * MS)           # within SOON_NS of the held-back report
    assert not soon.due(210 * MS) and soon.due(220 * MS)
