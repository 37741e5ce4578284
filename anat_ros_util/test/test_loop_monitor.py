"""Loop statistics for /diagnostics: rate, jitter, overruns per window."""

from __future__ import annotations

import pytest

from anat_ros_util.loop_monitor import LoopMonitor


def test_loop_monitor_reports_rate_jitter_and_overruns():
    """Ticks every 1 ms with one 3 ms gap: 1 overrun, rate near 1 kHz, max period 3 ms."""
    monitor = LoopMonitor(1e-3)
    t = 0.0
    for k in range(1000):
        t += 3e-3 if k == 500 else 1e-3
        monitor.tick(t)
    report = monitor.report()
    assert report.overruns == 1
    assert report.period_max_s == pytest.approx(3e-3)
    assert report.rate_hz == pytest.approx(999 / (t - 1e-3), rel=1e-9)
    assert report.period_std_s > 0.0
    assert monitor.report().ticks == 0  # a new window starts empty
