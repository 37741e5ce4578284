"""The controller's safe state (ramped gravity hold) and the resume blend's quintic."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.reference_buffer import ReferencePoint
from anat_control.safe_state import (
    MAX_STEP_PERIODS,
    DriveEcho,
    ResumeBlend,
    SafeState,
    limit_step,
    step_periods,
)
from anat_description.errors import ConfigError
from anat_description.hold import GravityHold, HoldConfig
from anat_description.model import load_model
from anat_hw_bridge.plant import Plant, PlantState

MS = 1_000_000  # [ns]


def test_safe_state_ramps_from_the_last_command_to_a_hold_that_carries_joint1():
    """Entered mid-lap, the safe state starts at the last command, stops the robot, holds.

    Its first torque is the last command; with no step limiting at all, each period's
    change stays within the step bound (the stop's feed-forward and the fading offset
    take half each, the PD follows a reference the robot can follow); joint 1 is then
    held within 1 mm and the arm comes to rest where the stop planned it.
    """
    anat = load_model()
    plant = Plant(anat.model)
    safe = SafeState(anat.model, ramp=0.05)
    q0 = anat.neutral() + np.array([0.0, 0.5, -0.6, 0.7, -0.5])
    state = PlantState(q0, np.array([0.02, 0.3, -0.3, 0.4, 0.5]))
    tau_last = np.array([70.0, 1.0, -0.8, 0.5, -0.3])  # a tracking torque, mid-lap
    max_step = 0.02 * np.asarray(anat.model.effortLimit)
    safe.enter(0, state.q, tau_last, state.v, max_step, MS)
    np.testing.assert_allclose(safe.torque(0, state.q, state.v), tau_last)
    previous, q1, worst = tau_last, [], np.zeros(5)
    for k in range(1, 3001):
        tau = safe.torque(k * MS, state.q, state.v)
        worst = np.maximum(worst, np.abs(tau - previous) / max_step)
        previous = tau
        state = plant.step(state, tau, 1e-3)
        q1.append(state.q[0])
    assert np.all(worst <= 1.0), worst
    assert max(q1[100:]) - min(q1[100:]) < 1e-3
    assert np.abs(state.v).max() < 1e-2
    np.testing.assert_allclose(state.q, safe.q_hold, atol=5e-3)


def test_the_stop_reference_comes_to_rest_at_half_the_entry_speed_times_T():
    """The stop's reference: q0, v0 and zero acceleration on entry; at rest at q0 + v0 T/2.

    Its velocity and acceleration are the derivatives of its position, and a faster
    entry gets a longer stop (the feed-forward's jerk bound).
    """
    anat = load_model()
    safe = SafeState(anat.model, ramp=0.05)
    q0, v0 = anat.neutral(), np.array([0.3, -0.5, 0.0, 0.2, 0.0])
    max_step = 0.02 * np.asarray(anat.model.effortLimit)
    safe.enter(0, q0, None, v0, max_step, 2 * MS)
    T = safe.stop_ns
    q, v, a = safe.reference(0)
    np.testing.assert_allclose(q, q0)
    np.testing.assert_allclose(v, v0)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    q, v, a = safe.reference(T)
    np.testing.assert_allclose(q, q0 + v0 * T * 1e-9 / 2)
    np.testing.assert_allclose(safe.q_hold, q)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(safe.reference(3 * T)[0], q)
    h = 10_000  # [ns]
    for t in (0.2 * T, 0.5 * T, 0.8 * T):
        lo, mid, hi = (safe.reference(int(x)) for x in (t - h, t, t + h))
        np.testing.assert_allclose(mid[1], (hi[0] - lo[0]) / (2 * h * 1e-9), rtol=1e-6,
                                   atol=1e-9)
        np.testing.assert_allclose(mid[2], (hi[1] - lo[1]) / (2 * h * 1e-9), rtol=1e-5,
                                   atol=1e-7)
    slow = SafeState(anat.model, ramp=0.05)
    slow.enter(0, q0, None, 0.1 * v0, max_step, 2 * MS)
    assert 50 * MS <= slow.stop_ns < T


def test_safe_state_needs_entry_and_a_positive_ramp():
    """A torque before enter(), or a ramp of 0, is refused with the reason."""
    anat = load_model()
    with pytest.raises(ConfigError, match='safe_ramp'):
        SafeState(anat.model, ramp=0.0)
    with pytest.raises(ConfigError, match='before enter'):
        SafeState(anat.model).torque(0, anat.neutral(), np.zeros(5))


def test_blend_starts_at_the_measured_state_and_ends_on_the_reference():
    """The blend starts at the robot's q, v and ends on the reference at t_r + T.

    Once the robot's initial velocity has faded, the offset's speed stays within half
    the limit.
    """
    limit = np.array([0.5, 2.0])
    blend = ResumeBlend(limit, blend_time=0.2)
    plan = ReferencePoint(0, np.array([0.3, 1.0]), np.array([0.1, 0.0]), np.zeros(2))
    q, v = np.array([0.25, 0.2]), np.array([0.0, -0.4])
    blend.start(0, q, v, plan)
    first = blend.apply(0, plan)
    np.testing.assert_allclose(first.q, q)
    np.testing.assert_allclose(first.v, v)
    T = blend.duration_ns
    assert T == pytest.approx(3.75 * 0.8 / 2.0 * 1e9)  # joint 2 is 0.8 rad off
    speeds = []
    for k in range(1, 100):
        t = k * T // 100
        point = blend.apply(t, plan)
        speeds.append(np.abs(point.v - plan.v - v * 0))
    near_end = blend.apply(T - 1, plan)
    np.testing.assert_allclose(near_end.q, plan.q, atol=1e-9)
    np.testing.assert_allclose(near_end.v, plan.v, atol=1e-6)
    assert blend.apply(T, plan) is plan and not blend.active
    offset_speed = np.max(speeds[20:], axis=0)  # after the initial velocity has faded
    assert np.all(offset_speed <= 0.5 * limit + np.abs(v - plan.v))


def test_blend_offset_is_the_quintic():
    """The offset's velocity and acceleration are the derivatives of its position."""
    blend = ResumeBlend(np.array([2.0]), blend_time=1.0)
    plan = ReferencePoint(0, np.zeros(1), np.zeros(1), np.zeros(1))
    blend.start(0, np.array([0.4]), np.array([0.3]), plan)
    h = 1e-5
    for t in (0.1, 0.4, 0.7):
        a, b, c = (blend.apply(int(round(x * 1e9)), plan) for x in (t - h, t, t + h))
        assert b.v[0] == pytest.approx((c.q[0] - a.q[0]) / (2 * h), rel=1e-5, abs=1e-8)
        assert b.a[0] == pytest.approx((c.v[0] - a.v[0]) / (2 * h), rel=1e-4, abs=1e-6)


def test_command_steps_are_bounded_from_the_last_command():
    """limit_step keeps each joint within max_step of the last command; none: unlimited."""
    last, bound = np.array([60.0, 1.0]), np.array([5.0, 0.4])
    np.testing.assert_array_equal(limit_step(np.array([90.0, -3.0]), last, bound),
                                  [65.0, 0.6])
    np.testing.assert_array_equal(limit_step(np.array([61.0, 1.1]), last, bound), [61.0, 1.1])
    tau = np.array([90.0, -3.0])
    assert limit_step(tau, None, bound) is tau


def hold_entered_moving(rate: float, v: list[float], arm: list[float] | None = None
                        ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Joint 1 over 2 s of a safe hold entered at ``v`` [m/s, rad/s]; its stop; its steps.

    Returns q1 [m], the stop's T [s], per joint the largest step over the whole run
    in units of the step bound, and the fastest joint's speed each period. As the
    controller commands it: each step bounded while the stop and the ramp run, the
    hold's feedback free after them. ``arm``: joints 2-5 [rad] at the start.
    """
    anat = load_model()
    model = anat.model
    safe, plant = SafeState(model, period=1.0 / rate), Plant(model)
    q = anat.neutral()
    q[1:] = arm or [0.6, -0.5, -0.5, -0.5]  # joints 2-5 [rad]
    state = PlantState(q.copy(), np.array(v, dtype=float))
    max_step = 0.02 * np.asarray(model.effortLimit)
    period_ns = int(1e9 / rate)
    last = np.array([62.8, 0.0, 0.0, 0.0, 0.0])  # a tracking torque, mid-lap
    safe.enter(0, state.q, last, state.v, max_step, period_ns)
    q1, speeds, worst = [], [], np.zeros(5)
    for k in range(int(2 * rate)):
        tau = safe.torque(k * period_ns, state.q, state.v)
        if safe.ramping(k * period_ns):
            tau = limit_step(tau, last, max_step)
        worst = np.maximum(worst, np.abs(tau - last) / max_step)
        last = tau
        state = plant.step(state, plant.saturate(tau), 1.0 / rate)
        q1.append(state.q[0])
        speeds.append(np.abs(state.v).max())
    return np.array(q1), safe.stop_ns * 1e-9, worst, np.array(speeds)


@pytest.mark.parametrize('rate', [100.0, 125.0, 250.0, 500.0, 1000.0])
def test_hold_entered_moving_settles_and_its_ramp_keeps_the_step_bound(rate):
    """Entering the safe state at speed: the stop keeps every step within the bound.

    Joint 1 at 0.5 m/s (its limit), and every joint at the lap's speeds of the fault
    tests: each period's change stays within the step bound over the whole run, the
    hold after the stop too (its feedback is not rate-limited: it need not be), and
    joint 1 settles within 10 cm. (A hold at the position of entry, at once, would step
    joint 1 from 0.19 m/s by 5 times the bound a period and send it back up; at 100 Hz a
    hold PD at its full 50 rad/s would throw the light modules: capped for the period,
    every joint settles.)
    """
    for v in ([0.5, 0.0, 0.0, 0.0, 0.0], [-0.185, 0.34, -0.28, -0.64, -0.32]):
        q1, stop, worst, speeds = hold_entered_moving(rate, v)
        settled = q1[len(q1) // 2:]
        assert np.ptp(settled) < 1e-4 and abs(q1 - 0.25).max() < 0.1
        assert speeds[len(speeds) // 2:].max() < 0.05, (v, speeds.max())
        assert stop >= 0.05 and np.all(worst <= 1.0 + 1e-9), (v, worst)
    # The light modules moving as in the fault tests' lap, at 100 Hz.
    *_, speeds = hold_entered_moving(rate, [0.0, 0.1, 0.1, 0.05, 0.0],
                                     [1.473, -0.554, -1.326, -0.991])
    assert speeds[len(speeds) // 2:].max() < 0.05, speeds.max()


def test_drive_echo_tells_the_drives_own_torque_from_ours():
    """The reported effort is ours when it is one of the recent commands, within 10 %.

    The drive's hold stopping a moving robot (132 N where we sent 59 N) is not; nothing
    sent yet, or no effort reported, is no judgement.
    """
    limit = np.array([250.0, 20.0])
    echo = DriveEcho(limit)
    assert not echo.foreign(np.array([132.0, 0.0]))  # nothing sent yet
    for tau in ([58.0, 0.2], [59.0, 0.2], [60.0, 0.3]):
        echo.sent(np.array(tau))
    assert not echo.foreign(np.array([58.5, 0.2]))  # applied a period or two late
    assert not echo.foreign(np.array([70.0, 1.5]))  # within 10 % of each limit
    assert echo.foreign(np.array([132.4, 0.2]))  # the drive's own hold
    assert echo.foreign(np.array([59.0, 4.0]))  # on any one joint
    assert not echo.foreign(None)
    echo.clear()
    assert not echo.foreign(np.array([132.4, 0.2]))


def test_step_periods_are_the_fewer_rounded_and_capped():
    """Periods since the command, by this node's clock and by the drive's stamps."""
    period = 4_000_000
    assert step_periods(4_100_000, 3_900_000, period) == 1
    assert step_periods(12_300_000, 8_000_000, period) == 2  # the fewer of the two
    assert step_periods(8_000_000, 12_300_000, period) == 2
    assert step_periods(1_000_000, 4_000_000, period) == 1  # never fewer than one
    assert step_periods(40_000_000, 40_000_000, period) == MAX_STEP_PERIODS == 4
    assert step_periods(-5, 4_000_000, period) == 1  # a stamp or clock gone backwards



def _hold_under_delay(hold: GravityHold, delay_periods: int, seconds: float = 2.0
                      ) -> tuple[float, float]:
    """Joint 1's spread [m] and the fastest joint [m/s, rad/s] of a hold run late.

    The plant at 4 ms, pushed a little; each command answers the state
    ``delay_periods`` periods old and is held over the period (a starved host's loop).
    """
    anat = load_model()
    plant = Plant(anat.model)
    q0 = anat.neutral() + np.array([0.0, 0.5, -0.6, 0.7, -0.5])
    hold.engage(q0)
    state = PlantState(q0, np.array([0.005, 0.05, -0.05, 0.05, 0.05]))  # a small push
    period = 0.004
    past = [state] * (delay_periods + 1)
    q1, fastest = [], 0.0
    for _ in range(int(seconds / period)):
        seen = past[-1 - delay_periods]
        state = plant.step(state, hold.torque(seen.q, seen.v), period)
        past.append(state)
        q1.append(state.q[0])
        fastest = max(fastest, float(np.abs(state.v).max()))
    return max(q1) - min(q1), fastest


def test_a_hold_whose_bandwidth_suits_the_delay_holds_where_the_full_one_throws():
    """20 ms late, the 50 rad/s hold throws the light modules; limited for it, it holds.

    With the loop's delay d (20 ms of age plus half the 4 ms period), the limited hold's
    bandwidth is 0.39 / d, and joint 1 stays within 1 mm.
    """
    anat = load_model()
    full = GravityHold(anat.model, HoldConfig(), 0.004)
    assert full.bandwidth == 50.0
    spread, fastest = _hold_under_delay(full, 5)
    assert fastest > 5.0  # thrown: the URDF limits are 0.5 m/s and 2 rad/s
    limited = GravityHold(anat.model, HoldConfig(), 0.004)
    limited.limit_delay(0.022)
    w = limited.bandwidth
    assert 0.393 / 0.022 / 2 ** 0.25 < w <= 0.393 / 0.022  # a quarter-octave step
    assert not limited.limit_delay(0.022 / 2 ** 0.2)  # within the hysteresis: no change
    assert limited.bandwidth == w
    spread, fastest = _hold_under_delay(limited, 5)
    assert spread < 1e-3 and fastest < 0.1, (spread, fastest)  # the push was 0.05
    # Back in time: the period's bandwidth again, and gains to match.
    kp = limited.kp.copy()
    limited.limit_delay(0.0)
    assert limited.bandwidth == 50.0
    np.testing.assert_allclose(limited.kp, kp * (50.0 / w) ** 2)
