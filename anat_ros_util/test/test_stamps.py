"""Stamps judged on the receiver's clock: the tolerance, and the queue lag after a stall."""

from __future__ import annotations

from anat_ros_util.stamps import QueueLag, stamp_refusal

MS = 1_000_000


def test_a_stamp_far_from_the_receivers_clock_is_refused_either_way():
    """Within the tolerance: accepted; +100 s or -100 s: refused, saying by how much."""
    assert stamp_refusal(1000 * MS, 1200 * MS, 500 * MS) is None
    assert 'stamp +100.000 s' in str(stamp_refusal(100_000 * MS, 0, 500 * MS))
    assert 'stamp -100.000 s' in str(stamp_refusal(0, 100_000 * MS, 500 * MS))


def test_a_message_that_waited_behind_a_stall_is_stale_however_late_it_runs():
    """1 kHz states with 0.3 ms transport and a 7 ms clock offset; then a 0.3 s stall.

    The queued states run late with fresh callback times: their lag stands out above
    the floor (offset + transport) and they are stale; the first one after the queue
    has drained is fresh again. An offset between the clocks alone is never stale.
    """
    lag = QueueLag(50 * MS)
    offset = 7 * MS  # the sender's clock is behind
    for k in range(300):
        stamp = k * MS
        assert not lag.stale(stamp, stamp + offset + 300_000)
    # A 300 ms stall: the 300 states of it run one after another at its end.
    end = 600 * MS
    stale = [lag.stale(stamp, end + offset) for stamp in range(300 * MS, 600 * MS, MS)]
    assert all(stale[:240]) and not any(stale[-40:])  # only those that waited > 50 ms
    assert not lag.stale(601 * MS, 601 * MS + offset + 300_000)


def test_the_floor_follows_a_new_clock_offset():
    """A clock that stepped by +80 ms: stale for at most its memory (2 s), then fresh."""
    lag = QueueLag(50 * MS)
    for k in range(200):
        lag.stale(k * MS, k * MS + 300_000)
    later = [lag.stale(k * MS, k * MS + 80 * MS) for k in range(200, 3000)]
    assert all(later[:1000]) and not any(later[-300:])
