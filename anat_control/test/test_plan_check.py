"""Refuse before moving: the IK's planned joint path against the robot's limits."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.ik import ClikIntegrator
from anat_control.plan_check import PlanChecker, PlanLimits, SampledPlan
from anat_description.errors import ConfigError
from anat_trajectory.rectangle import Rectangle, RectangleConfig

#: Two infeasible rectangles: a 1 s lap, and one in the horizontal plane
#: around the joint-2 axis (at x = 0.10 m), which drives joint 2 onto its limit.
TOO_FAST = RectangleConfig(t_start=1.0, lap_duration=1.0)
AROUND_JOINT2 = RectangleConfig(t_start=1.0, center=(0.10, 0.0, 0.25), u=(1.0, 0.0, 0.0),
                                v=(0.0, 1.0, 0.0), width=0.3, height=0.3)


def check(anat, config, rate=100.0, **limits):
    """The verdict on ``config`` sampled at ``rate`` [Hz], from the IK's default seed."""
    rectangle = Rectangle(config)
    times = list(np.arange(0.0, rectangle.t_end + 1e-9, 1.0 / rate))
    samples = [(s.x, s.x_dot, s.x_ddot) for s in map(rectangle.sample, times)]
    ik = ClikIntegrator(anat)
    checker = PlanChecker(anat, ik, PlanLimits.of(anat, anat.acceleration_limits(), **limits))
    return checker.check(times, samples, ik.default_seed(), 0.01)


def test_the_experiment_rectangle_is_within_every_limit(anat):
    """The default 8 s lap passes, with every limit's peak use below 1."""
    verdict = check(anat, RectangleConfig(t_start=1.0))
    assert verdict.ok, verdict.reason()
    assert verdict.points == 901 and verdict.duration == pytest.approx(9.0)
    assert 0.05 < verdict.peak['velocity'] < 1.0 and 0.05 < verdict.peak['effort'] < 1.0
    assert 'within limits' in verdict.reason()


def test_a_one_second_lap_is_refused_naming_joint_limit_and_time(anat):
    """Too fast: joint 2's acceleration first, just after the start, and more after it."""
    verdict = check(anat, TOO_FAST)
    assert not verdict.ok
    first = verdict.violations[0]
    assert first.joint == 'joint2' and first.limit == 'acceleration'
    assert 1.0 < first.t < 1.1  # just after the motion starts at 1 s
    assert abs(first.value) > first.bound > 0
    reason = verdict.reason()
    assert reason.startswith('trajectory refused before motion: joint2 acceleration')
    assert 'rad/s^2' in reason and 't = 1.0' in reason
    times = [v.t for v in verdict.violations]
    assert times == sorted(times)


def test_a_rectangle_around_the_joint_2_axis_is_refused_at_the_limit(anat):
    """Around the joint-2 axis: joint 2 reaches its position limit (less the margin)."""
    verdict = check(anat, AROUND_JOINT2)
    assert not verdict.ok
    first = verdict.violations[0]
    assert (first.joint, first.limit) == ('joint2', 'position')
    assert first.bound == pytest.approx(2.6 - 0.02 * 5.2)
    assert 'joint2 position reaches' in verdict.reason() and 'rad' in verdict.reason()


def test_the_headroom_decides(anat):
    """A headroom of 0.15 refuses the experiment's lap: velocity, and joint 1's weight.

    The lap uses about a fifth of the velocity limit and joint 1's weight a quarter of
    its effort, the weight from t = 0.
    """
    verdict = check(anat, RectangleConfig(t_start=1.0), headroom=0.15)
    assert not verdict.ok
    first = {(v.joint, v.limit): v for v in verdict.violations}
    assert first['joint1', 'effort'].t == 0.0
    assert any(limit == 'velocity' and v.t > 1.0 for (_, limit), v in first.items())


def test_sampled_plan_deviation_and_remainder():
    """Interpolated between points, held after the last, none before the first."""
    x = [np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.0])]
    zero = np.zeros(3)
    plan = SampledPlan([10, 20, 30], [(p, zero, zero) for p in x])
    assert plan.deviation(5, x[0]) is None  # before the plan
    assert plan.deviation(15, np.array([0.5, 0.0, 0.0])) == pytest.approx(0.0)
    assert plan.deviation(25, np.array([1.0, 1.0, 0.0])) == pytest.approx(0.0)
    assert plan.deviation(99, np.array([1.0, 2.0, 0.5])) == pytest.approx(0.5)  # held
    times, samples = plan.after(20)
    assert times == [30] and samples[0][0] is x[2]
    with pytest.raises(ConfigError, match='increase'):
        SampledPlan([10, 10], [(x[0], zero, zero)] * 2)
