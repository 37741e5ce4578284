"""Screening joint reference points: lengths, negative times, URDF limits; the throttle."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.reference_check import KINDS, JointLimits, screen_points
from anat_description.model import load_model
from anat_ros_util.throttle import KindThrottle

NAMES = ('joint1', 'joint2', 'joint3', 'joint4', 'joint5')


@pytest.fixture(scope='module')
def limits():
    """The shipped 5-joint model's limits, in model order."""
    return JointLimits.of(load_model().model)


def good(q1: float = 0.25) -> tuple[int, list[float], list[float], list[float]]:
    """A point inside every limit."""
    return 1_000_000, [q1, 0.1, 0.2, 0.3, 0.4], [0.1] * 5, [0.0] * 5


@pytest.mark.parametrize('bad, kind', [
    ((0, [0.25] * 4, [], []), 'length'),
    ((0, [0.25] * 5, [0.0] * 3, []), 'length'),
    ((0, [0.25] * 5, [], [0.0] * 6), 'length'),
    ((-1, [0.25] * 5, [], []), 'negative_time'),
    ((0, [5.0, 0.0, 0.0, 0.0, 0.0], [], []), 'position_limit'),  # 5 m on a 0.5 m stroke
    ((0, [0.25, 0.0, 0.0, 0.0, 2.7], [], []), 'position_limit'),
    ((0, [0.25] * 5, [0.0, 0.0, 0.0, 2.5, 0.0], []), 'velocity_limit'),
])
def test_a_bad_point_is_refused_by_kind_and_the_good_ones_pass(limits, bad, kind):
    """The bad point is counted under its kind with a reason naming it; the rest go on."""
    points = [good(0.2), bad, good(0.3)]
    out = screen_points(*zip(*points, strict=True), limits, NAMES)
    assert out.refused == {kind: 1} and 'point 1' in out.reasons[kind]
    assert out.offsets_ns == [1_000_000, 1_000_000]
    np.testing.assert_array_equal(out.q[:, 0], [0.2, 0.3])
    assert kind in KINDS


def test_empty_velocities_and_accelerations_are_zero(limits):
    """A point with positions only (a JointTrajectory may omit the rest) is at rest."""
    out = screen_points([0], [[0.25] * 5], [[]], [[]], limits, NAMES)
    assert not out.refused
    np.testing.assert_array_equal(out.v, np.zeros((1, 5)))
    np.testing.assert_array_equal(out.a, np.zeros((1, 5)))


def test_limits_follow_the_message_column_order():
    """Columns in another order are compared with their own joint's limits."""
    model = load_model().model
    order = np.array([4, 3, 2, 1, 0])  # the message lists joint5 first
    limits = JointLimits.of(model, order)
    assert limits.high[4] == model.upperPositionLimit[0]  # joint1's stroke, column 4
    out = screen_points([0], [[0.0, 0.0, 0.0, 0.0, 0.45]], [[]], [[]], limits, NAMES[::-1])
    assert not out.refused  # 0.45 m is inside the stroke; as a joint angle too


def test_throttle_is_per_kind_not_per_call():
    """One report per kind per period; another kind is not held back."""
    throttle = KindThrottle(period_ns=100)
    assert throttle.allow('length', 0) and not throttle.allow('length', 99)
    assert throttle.allow('negative_time', 50)
    assert throttle.allow('length', 100)
