"""The loop's delay, the phase margin the gains keep under it, and the slow-loop guard."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.controller_core import ControllerCore, PipelineConfig
from anat_control.hierarchical import PAPER_KD, PAPER_KP
from anat_control.loop_delay import (
    HOLD_QUANTILE,
    LEAVE_KEEP,
    RESUME_KEEP,
    LoopDelay,
    SlowLoopGuard,
    guard_for,
    hold_delay,
    tracking_allowance,
)
from anat_control.reference_buffer import ReferencePoint
from anat_control.safe_state import step_periods
from anat_control.tick_policy import Tick, TickKind
from anat_description.hold import PHASE_KEEP, delay_margin
from anat_description.model import load_model
from anat_hw_bridge.plant import Plant, PlantState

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
    assert delay.quantiles_ns(0.5)[0] == 3 * MS
    t = _feed(delay, t + 50 * MS, 1, 0, 1 * MS)  # a gap of the loop
    assert delay.quantiles_ns(0.5)[0] == 3 * MS
    # A loop that runs late for good: answers 12 ms old, 8 ms apart.
    t = _feed(delay, t, 200, 8 * MS, 12 * MS)
    assert delay.quantiles_ns(0.5)[0] == 16 * MS
    # Intervals are counted at most max_interval: a lost state's business beyond it.
    capped = LoopDelay(max_interval_ns=50 * MS)
    _feed(capped, 0, 3, 400 * MS, 0)
    assert capped.quantiles_ns(0.5)[0] == 25 * MS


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


def test_the_quantiles_and_the_hold_delay():
    """The window's quantiles; the hold's delay is the high one plus a period."""
    delay = LoopDelay()
    assert delay.quantiles_ns(0.5, 0.9) == [0.0, 0.0]
    for k in range(1, 12):  # ages 1..10 ms, every 4 ms: the delays are age + 2 ms
        delay.sent(k * 4 * MS, (k - 1) * MS)
    assert delay.quantiles_ns(0.5, 0.9) == pytest.approx([7.5 * MS, 11.1 * MS])
    assert hold_delay(11.1 * MS, 4 * MS) == pytest.approx(0.0151)


def _starved_estop(seed: int, delay: str, v0: float) -> tuple[float, float, float]:
    """A safe hold entered at v0 [m/s] on joint 1, from a loop at 250 Hz on a starved host.

    Commands come 1-5 periods apart and answer states 1-3 periods old (a drive that
    applies the newest command at its ticks); the hold's bandwidth is chosen from the
    loop's delay as the node measures it, by ``delay``: 'median' or 'hold' (hold_delay).
    Returns the largest command step per period [of the bound], joint 1's spread after
    0.3 s [m] and the fastest joint [m/s, rad/s].
    """
    anat = load_model()
    model, period = anat.model, 4 * MS
    rng = np.random.default_rng(seed)
    plan = [(int(rng.integers(1, 6)), int(rng.integers(1, 4))) for _ in range(200)]
    measured, t = LoopDelay(), 0
    for gap, age in plan:
        t += gap * period
        measured.sent(t, age * period)
    median, high = measured.quantiles_ns(0.5, HOLD_QUANTILE)
    core = ControllerCore(model, PipelineConfig(rate=250.0))
    core.set_loop_delay(median * 1e-9 if delay == 'median' else hold_delay(high, period))
    plant = Plant(model)
    q0 = np.array([0.3, 0.5, -0.6, 0.7, -0.5])
    v = np.zeros(5)
    v[0] = v0
    applied = pin.rnea(model, model.createData(), q0, v, np.zeros(5)).copy()
    states = [PlantState(q0, v)]
    sent: list[tuple[int, np.ndarray]] = []  # (the state's step, the command)
    next_k = last_k = last_seen = 0
    for k in range(150):
        if k >= next_k:
            gap, age = plan[len(sent)]
            seen_k = max(0, k - age)
            seen = states[seen_k]
            tick = Tick(TickKind.HOLD, k * period, seen_k * period, seen.q, seen.v,
                        ReferencePoint(k * period, seen.q, np.zeros(5), np.zeros(5)),
                        entered_hold=not sent)
            periods = step_periods((k - last_k) * period, (seen_k - last_seen) * period,
                                   period)
            applied = core.step(tick, applied, None, periods).tau
            sent.append((seen_k, applied.copy()))
            next_k, last_k, last_seen = k + gap, k, seen_k
        states.append(plant.step(states[-1], applied, period * 1e-9))
    taus = np.array([c for _, c in sent])
    per = np.maximum(1, np.diff([s for s, _ in sent]))
    steps = np.abs(np.diff(taus, axis=0)) / per[:, None] / core.max_step
    q1 = [s.q[0] for s in states[75:]]
    return float(steps.max()), max(q1) - min(q1), max(float(np.abs(s.v).max()) for s in states)


def test_a_starved_loops_hold_is_made_for_its_worse_commands():
    """Made for hold_delay, the hold keeps the step bound in every scenario; for the median, not.

    Six starved loops, each entering the hold at three speeds of joint 1: made for
    hold_delay, every command stays within the step bound per period, joint 1 within
    1 mm once stopped and every joint below its speed on entry plus 0.05; made for the
    median delay, some command steps by more than the bound.
    """
    median_worst = 0.0
    for seed in range(6):
        for v0 in (-0.15, -0.3, 0.2):
            worst, spread, fastest = _starved_estop(seed, 'hold', v0)
            assert worst <= 1.0 + 1e-9, (seed, v0, worst)
            assert spread < 1e-3 and fastest < abs(v0) + 0.05, (seed, v0, spread, fastest)
            median_worst = max(median_worst, _starved_estop(seed, 'median', v0)[0])
    assert median_worst > 1.2, median_worst
