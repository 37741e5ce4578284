"""The loop's delay, the phase margin the gains keep under it, and the slow-loop guard."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.hierarchical import PAPER_KD, PAPER_KP
from anat_control.loop_delay import (
    LEAVE_KEEP,
    RESUME_KEEP,
    LoopDelay,
    SlowLoopGuard,
    guard_for,
    tracking_allowance,
)
from anat_description.hold import PHASE_KEEP, delay_margin

MS = 1_000_000  # [ns]


def _phase_margin(kp: float, kd: float, delay: float) -> float:
    """The phase margin [rad] of kp + kd s over s^2 with a delay, from L(jw) on a grid."""
    w = np.linspace(0.01, 2000.0, 2_000_001)
    loop = (kp + 1j * kd * w) / (-(w ** 2)) * np.exp(-1j * w * delay)
    crossing = int(np.argmin(np.abs(np.abs(loop) - 1.0)))
    return float(np.angle(loop[crossing] * -1.0))  # the angle above -180 degrees


@pytest.mark.parametrize('kp, kd', [(80.0, 80.0), (35.0, 1.85), (25.0, 12.0), (2500.0, 100.0)])
def test_the_delay_margin_spends_the_phase_margin_down_to_what_it_keeps(kp, kd):
    """At the delay it gives, the loop's own frequency response keeps ``keep``."""
    pm = _phase_margin(kp, kd, 0.0)
    for keep in (PHASE_KEEP, LEAVE_KEEP, RESUME_KEEP):
        d = float(delay_margin(kp, kd, keep))
        assert d > 0.0
        np.testing.assert_allclose(_phase_margin(kp, kd, d), min(keep, pm / 2), atol=2e-3)


def test_the_paper_gains_take_15_ms_before_they_keep_less_than_20_degrees():
    """Joint 1 (kp = kd = 80) sets it: 15.1 ms to leave, 10.8 ms to resume."""
    assert tracking_allowance(PAPER_KP, PAPER_KD) == pytest.approx(
        float(delay_margin(80.0, 80.0, LEAVE_KEEP)))
    assert tracking_allowance(PAPER_KP, PAPER_KD) == pytest.approx(0.01511, abs=5e-5)
    assert tracking_allowance(PAPER_KP, PAPER_KD, RESUME_KEEP) == pytest.approx(0.01075,
                                                                                abs=5e-5)


def _feed(delay: LoopDelay, start_ns: int, count: int, interval_ns: int, age_ns: int) -> int:
    t = start_ns
    for _ in range(count):
        t += interval_ns
        delay.sent(t, age_ns)
    return t


def test_the_loop_delay_is_the_median_of_age_plus_half_the_interval():
    """Commands 4 ms apart answering 1 ms old states: 3 ms; one 50 ms gap changes nothing."""
    delay = LoopDelay(window_ns=500 * MS)
    t = _feed(delay, 0, 60, 4 * MS, 1 * MS)
    assert not delay.full  # 236 ms of commands: less than half the window
    t = _feed(delay, t, 10, 4 * MS, 1 * MS)
    assert delay.full
    assert delay.median_ns() == 3 * MS
    t = _feed(delay, t + 50 * MS, 1, 0, 1 * MS)  # a gap of the loop
    assert delay.median_ns() == 3 * MS
    # A loop that runs late for good: answers 12 ms old, 8 ms apart.
    t = _feed(delay, t, 200, 8 * MS, 12 * MS)
    assert delay.median_ns() == 16 * MS
    # Intervals are counted at most max_interval: a lost state's business beyond it.
    capped = LoopDelay(max_interval_ns=50 * MS)
    _feed(capped, 0, 3, 400 * MS, 0)
    assert capped.median_ns() == 25 * MS


def test_the_guard_leaves_tracking_when_late_and_resumes_after_a_second_in_time():
    """Slow above the leave delay over a full window; in time below resume for 1 s."""
    guard, delay = SlowLoopGuard(0.015, 0.0105, recover=1.0, every=0.05), LoopDelay()
    t = _feed(delay, 0, 100, 4 * MS, 1 * MS)
    assert guard.update(t, delay) is None and not guard.slow
    t = _feed(delay, t, 200, 8 * MS, 12 * MS)  # 16 ms late
    assert guard.update(t, delay) is True and guard.slow
    assert guard.delay_ns == 16 * MS
    # 12 ms: below the leave delay but not below resume: still slow.
    t = _feed(delay, t, 200, 4 * MS, 10 * MS)
    assert guard.update(t, delay) is None and guard.slow
    # 3 ms late: in time after one second of it, judged every 50 ms.
    events = []
    for _ in range(500):
        t = _feed(delay, t, 1, 4 * MS, 1 * MS)
        events.append((t, guard.update(t, delay), guard.delay_ns))
    resumed = [t_ns for t_ns, event, _ in events if event is False]
    assert len(resumed) == 1 and not guard.slow
    below = next(t_ns for t_ns, _, median in events if median < guard.resume_ns)
    assert 1_000 * MS <= resumed[0] - below <= 1_050 * MS


def test_the_guard_of_the_gains_follows_them():
    """Softer gains take a longer delay before the guard leaves tracking."""
    paper = guard_for(PAPER_KP, PAPER_KD)
    soft = guard_for(PAPER_KP, (20.0, *PAPER_KD[1:]))
    assert soft.allowance_ns > paper.allowance_ns > paper.resume_ns
