"""The tool trace: thinned by stamp, bounded in time, started over when time goes back."""

from __future__ import annotations

import math

from anat_viz.trace import ToolTrace

MS = 1_000_000  # [ns]


def test_points_are_kept_a_period_apart_for_the_duration():
    """10 ms apart, the last 100 ms: of 1 kHz points, every tenth, 11 at most."""
    trace = ToolTrace(duration_ns=100 * MS, period_ns=10 * MS)
    changed = [trace.add(k * MS, (k, 0.0, 0.0)) for k in range(1000)]
    assert sum(changed) == 100
    assert trace.points() == [(float(k), 0.0, 0.0) for k in range(890, 1000, 10)]
    assert trace.newest == (990.0, 0.0, 0.0)


def test_a_zero_duration_keeps_the_whole_run_and_repeats_are_ignored():
    """duration 0: every point; the same stamp twice adds nothing."""
    trace = ToolTrace(duration_ns=0, period_ns=0)
    for k in range(500):
        assert trace.add(k * MS, (0.0, k, 0.0))
        assert not trace.add(k * MS, (1.0, k, 0.0))
    assert len(trace) == 500


def test_time_going_back_starts_over_and_non_finite_points_are_skipped():
    """A stamp before the newest (a bag played again) clears; NaN is not drawn."""
    trace = ToolTrace(duration_ns=0, period_ns=MS)
    trace.add(10 * MS, (1.0, 2.0, 3.0))
    assert not trace.add(20 * MS, (math.nan, 0.0, 0.0))
    assert trace.add(5 * MS, (4.0, 5.0, 6.0))
    assert trace.points() == [(4.0, 5.0, 6.0)]
    empty = ToolTrace(0, 0)
    assert empty.newest is None and empty.points() == []
