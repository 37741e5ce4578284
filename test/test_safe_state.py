"""The controller's safe state (ramped gravity hold) and the resume blend's quintic."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.reference_buffer import ReferencePoint
from anat_control.safe_state import ResumeBlend, SafeState, limit_step
from anat_description.errors import ConfigError
from anat_description.model import load_model
from anat_hw_bridge.plant import Plant, PlantState

MS = 1_000_000  # [ns]


def test_safe_state_ramps_from_the_last_command_to_a_hold_that_carries_joint1():
    """Ramped in, the safe hold carries joint 1 (within 1 mm) and brings the arm to rest.

    Each torque step stays within (tau_hold - tau_last) x dt / ramp plus the hold's own
    change over the period.
    """
    anat = load_model()
    plant = Plant(anat.model)
    safe = SafeState(anat.model, ramp=0.05)
    q0 = anat.neutral() + np.array([0.0, 0.5, -0.6, 0.7, -0.5])
    state = PlantState(q0, np.array([0.02, 0.3, -0.3, 0.4, 0.5]))
    tau_last = np.array([150.0, 10.0, -8.0, 5.0, -3.0])  # a tracking torque, mid-lap
    safe.enter(0, state.q, tau_last)
    np.testing.assert_allclose(safe.torque(0, state.q, state.v), tau_last)
    previous, target_before, q1 = tau_last, safe.hold.torque(state.q, state.v), []
    worst = np.zeros(5)
    for k in range(1, 3001):
        target = safe.hold.torque(state.q, state.v)
        tau = safe.torque(k * MS, state.q, state.v)
        # (s_k - s_k-1)(H_k - tau_last) + s_k-1 (H_k - H_k-1): the ramp and the hold
        bound = (np.abs(target - tau_last) * min(1.0, 1e-3 / 0.05)
                 + np.abs(target - target_before))
        assert np.all(np.abs(tau - previous) <= bound + 1e-9), k
        worst = np.maximum(worst, np.abs(tau - previous))
        previous, target_before = tau, target
        state = plant.step(state, tau, 1e-3)
        q1.append(state.q[0])
    assert worst[0] < 10.0  # [N] per 1 ms on joint 1, 4 % of its effort limit
    assert max(q1[100:]) - min(q1[100:]) < 1e-3
    assert np.abs(state.v).max() < 1e-2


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


def hold_entered_moving(rate: float, v1: float, slew_limited: bool
                        ) -> tuple[np.ndarray, float, float]:
    """Joint 1 over 2 s of a safe hold entered at ``v1`` [m/s]; its ramp; its steps.

    Returns q1 [m], the ramp [s] and the largest step during the ramp over the bound.
    As the controller commands it: each step bounded while the hold ramps in; with
    ``slew_limited`` for good.
    """
    anat = load_model()
    model = anat.model
    safe, plant = SafeState(model), Plant(model)
    q = anat.neutral()
    q[1:] = [0.6, -0.5, -0.5, -0.5]
    state = PlantState(q.copy(), np.array([v1, 0.0, 0.0, 0.0, 0.0]))
    max_step = 0.02 * np.asarray(model.effortLimit)
    period_ns = int(1e9 / rate)
    safe.enter(0, state.q, np.array([62.8, 0.0, 0.0, 0.0, 0.0]), state.v, max_step,
               period_ns)
    last = np.array([62.8, 0.0, 0.0, 0.0, 0.0])
    q1, ramp_step = [], 0.0
    for k in range(int(2 * rate)):
        tau = safe.torque(k * period_ns, state.q, state.v)
        ramping = safe.ramping(k * period_ns)
        if slew_limited or ramping:
            tau = limit_step(tau, last, max_step)
        if ramping:
            ramp_step = max(ramp_step, float(np.max(np.abs(tau - last) / max_step)))
        last = tau
        state = plant.step(state, plant.saturate(tau), 1.0 / rate)
        q1.append(state.q[0])
    return np.array(q1), safe.entry_ramp_ns * 1e-9, ramp_step


@pytest.mark.parametrize('rate', [250.0, 500.0, 1000.0])
def test_hold_entered_moving_settles_and_its_ramp_keeps_the_step_bound(rate):
    """Entering the safe hold at 0.5 m/s: joint 1 settles within 10 cm, at any rate.

    The ramp lasts long enough for its part of each period's change to stay within
    the step bound. The same hold slew-limited by the step bound (as tracking commands
    are) limit-cycles from stop to stop at 500 Hz: that is why the hold's feedback is
    not rate-limited.
    """
    q1, ramp, ramp_step = hold_entered_moving(rate, 0.5, slew_limited=False)
    settled = q1[len(q1) // 2:]
    assert np.ptp(settled) < 1e-4 and abs(q1 - 0.25).max() < 0.1  # 0.5 m/s: its limit
    assert ramp >= 0.05 and ramp_step <= 1.0 + 1e-9
    if rate == 500.0:
        cycling, _, _ = hold_entered_moving(rate, 0.5, slew_limited=True)
        assert np.ptp(cycling[len(cycling) // 2:]) > 0.3
