"""The controller's one pipeline: law -> output stage -> soft limits -> step bound; hold."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.controller_core import ControllerCore, PipelineConfig, resume_blend
from anat_control.laws import TorqueOutput, make_law
from anat_control.reference_buffer import ReferencePoint
from anat_control.soft_limits import SoftLimitConfig
from anat_control.tick_policy import Tick, TickKind
from anat_description.errors import InvalidInput
from anat_description.testing import random_q

RAW = PipelineConfig(resume_blend=False, step_limit=False,
                     soft_limits=SoftLimitConfig(enabled=False))


def track(q, v, q_d, v_d, a_d, t_ns=0):
    """A TRACK tick at ``t_ns`` [ns] towards the reference."""
    return Tick(TickKind.TRACK, t_ns, t_ns, q, v, ReferencePoint(t_ns, q_d, v_d, a_d))


def test_at_rest_on_the_reference_the_torque_is_gravity(anat, rng):
    """Zero error, zero velocity, inside the soft limits: the generalized gravity."""
    core = ControllerCore(anat.model)
    lo, hi = anat.model.lowerPositionLimit, anat.model.upperPositionLimit
    q, zero = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)), np.zeros(anat.nq)
    tau = core.step(track(q, zero, q, zero, zero), None).tau
    gravity = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), q)
    np.testing.assert_allclose(tau, gravity, atol=1e-9)


def test_with_every_stage_off_a_track_tick_is_the_law_itself(anat, rng):
    """Raw pipeline: the torque is the output stage's, bit for bit, whatever acted before."""
    core = ControllerCore(anat.model, RAW)
    output = TorqueOutput(make_law('hierarchical', anat.model, RAW.gains), anat.model)
    for _ in range(20):
        q, q_d = random_q(anat, rng), random_q(anat, rng)
        v, v_d, a_d = rng.normal(size=(3, anat.nq))
        expected = output.compute(q, v, q_d, v_d, a_d).tau
        tau = core.step(track(q, v, q_d, v_d, a_d), np.zeros(anat.nq)).tau
        assert np.array_equal(tau, expected)


def test_the_step_bound_holds_from_the_acting_torque(anat, rng):
    """On: each joint within max_torque_step x its effort limit of what acted; off: not."""
    limit = np.asarray(anat.model.effortLimit)
    q, zero = random_q(anat, rng), np.zeros(anat.nq)
    tick = track(q, zero, q + 0.2, zero, zero)  # a large error: a large torque
    acting = np.zeros(anat.nq)
    bounded = ControllerCore(anat.model).step(tick, acting).tau
    free = ControllerCore(anat.model, PipelineConfig(step_limit=False)).step(tick, acting).tau
    assert np.all(np.abs(bounded - acting) <= 0.02 * limit + 1e-12)
    assert np.any(np.abs(free - acting) > 0.02 * limit)
    # No torque known to act (the first command): nothing to bound from.
    assert np.array_equal(ControllerCore(anat.model).step(tick, None).tau, free)


def test_the_step_bound_is_per_control_period_between_commands(anat, rng):
    """Three periods since the acting command: three bounds of room, and no more."""
    limit = np.asarray(anat.model.effortLimit)
    q, zero = random_q(anat, rng), np.zeros(anat.nq)
    tick = track(q, zero, q + 0.2, zero, zero)
    acting = np.zeros(anat.nq)
    free = ControllerCore(anat.model, PipelineConfig(step_limit=False)).step(tick, acting).tau
    one = ControllerCore(anat.model).step(tick, acting).tau
    three = ControllerCore(anat.model).step(tick, acting, periods=3).tau
    assert np.all(np.abs(three - acting) <= 3 * 0.02 * limit + 1e-12)
    bound_binds = np.abs(free) > 3 * 0.02 * limit
    assert bound_binds.any()
    np.testing.assert_allclose(np.abs(three[bound_binds]), 3 * 0.02 * limit[bound_binds])
    assert np.all(np.abs(three) >= np.abs(one) - 1e-12)


def test_a_hold_enters_once_from_the_drives_effort_when_nothing_of_ours_acts(anat, rng):
    """HOLD with no command of ours: the ramp starts at the drive's reported effort."""
    core = ControllerCore(anat.model)
    q, zero = random_q(anat, rng), np.zeros(anat.nq)
    applied = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), q)
    reads = []

    def drive() -> np.ndarray:
        reads.append(1)
        return applied

    hold = ReferencePoint(0, q, zero, zero)
    first = core.step(Tick(TickKind.HOLD, 0, 0, q, zero, hold, entered_hold=True), None, drive)
    assert first.entered_hold and reads == [1]
    np.testing.assert_allclose(first.tau, applied, atol=1e-9)
    later = core.step(Tick(TickKind.HOLD, 10**6, 10**6, q, zero, hold), first.tau, drive)
    assert not later.entered_hold and reads == [1]  # read only on entry


def test_a_non_finite_state_gets_no_torque(anat):
    """A NaN in q or v: InvalidInput, in tracking and in the hold; NO_STATE likewise."""
    core = ControllerCore(anat.model)
    q, zero = anat.neutral(), np.zeros(anat.nq)
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(InvalidInput):
        core.step(track(bad, zero, q, zero, zero), None)
    with pytest.raises(InvalidInput):
        core.step(Tick(TickKind.HOLD, 0, 0, bad, zero, ReferencePoint(0, q, zero, zero),
                       entered_hold=True), None)
    with pytest.raises(InvalidInput):
        core.step(Tick(TickKind.NO_STATE, 0), None)


def test_the_blend_switch_gives_the_policy_a_blend_or_none(anat):
    """resume_blend on: a blend of blend_time; off: none (the law sees the plan at once)."""
    blend = resume_blend(anat.model, PipelineConfig(blend_time=0.25))
    assert blend is not None and blend.blend_time == 0.25
    assert resume_blend(anat.model, RAW) is None


def test_the_safe_hold_of_a_late_loop_is_softer_and_changes_without_a_step(anat, rng):
    """The loop's delay lowers the hold's bandwidth, so its gains; the torque does not jump.

    Mid-hold, with an error to the hold's reference, the new gains' feedback differs
    from the old by far more than the step bound; the torque moves less than half of
    it from one period to the next, and fades to the new gains' hold.
    """
    core = ControllerCore(anat.model, PipelineConfig(rate=250.0))
    period = core.period_ns
    q, zero = random_q(anat, rng), np.zeros(anat.nq)
    hold = ReferencePoint(0, q, zero, zero)
    core.step(Tick(TickKind.HOLD, 0, 0, q, zero, hold, entered_hold=True), None)
    kp = core.safe.hold.kp.copy()
    assert core.safe.hold.bandwidth == 50.0
    t = 100 * period  # held, ramps over
    pushed = q + np.array([0.004, 0.02, -0.03, 0.03, 0.06])
    before = core.step(Tick(TickKind.HOLD, t, t, pushed, zero, hold), None).tau
    core.set_loop_delay(0.02)
    after = core.step(Tick(TickKind.HOLD, t + period, t + period, pushed, zero, hold),
                      before).tau
    w = core.safe.hold.bandwidth
    assert 0.393 / 0.02 / 2 ** 0.25 < w <= 0.393 / 0.02
    np.testing.assert_allclose(core.safe.hold.kp, kp * (w / 50.0) ** 2)
    jump = (kp - core.safe.hold.kp) * (q - pushed)  # what a switch of the gains steps
    assert np.all(np.abs(jump) > core.max_step)
    assert np.all(np.abs(after - before) <= 0.5 * core.max_step + 1e-9)
    taus = [after]
    for k in range(2, 400):
        tick = Tick(TickKind.HOLD, t + k * period, t + k * period, pushed, zero, hold)
        taus.append(core.step(tick, taus[-1]).tau)
    assert np.all(np.abs(np.diff(taus, axis=0)) <= 0.5 * core.max_step + 1e-9)
    settled = core.safe.torque(t + 400 * period, pushed, zero)
    np.testing.assert_allclose(taus[-1], settled, atol=1e-9)
    np.testing.assert_allclose(before - taus[-1], jump, rtol=1e-6)
