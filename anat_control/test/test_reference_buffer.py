"""The controller's time-indexed reference buffer: interpolation, timeout, pruning."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.reference_buffer import ReferenceBuffer, ReferencePoint
from anat_description.errors import InvalidInput


def point(t_ns: int, value: float) -> ReferencePoint:
    """A reference point whose q, v, a all equal ``value``."""
    return ReferencePoint(t_ns, np.full(2, value), np.full(2, value), np.full(2, value))


def test_buffer_interpolates_between_points():
    """Between two points the reference is their linear interpolation."""
    buffer = ReferenceBuffer(timeout_ns=10)
    buffer.add(point(100, 1.0))
    buffer.add(point(200, 3.0))
    np.testing.assert_allclose(buffer.at(150).q, 2.0)
    np.testing.assert_allclose(buffer.at(200).a, 3.0)
    assert buffer.at(50) is None  # before the reference began


def test_buffer_times_out_beyond_the_newest_point():
    """Shortly after the newest point it holds that point; past the timeout there is none."""
    buffer = ReferenceBuffer(timeout_ns=50)
    buffer.add(point(100, 1.0))
    np.testing.assert_allclose(buffer.at(140).q, 1.0)
    assert buffer.at(151) is None
    assert buffer.covers(100) and not buffer.covers(101)


def test_buffer_prunes_and_refuses_nan():
    """Old points go, one stays for interpolation; a non-finite point is refused."""
    buffer = ReferenceBuffer(timeout_ns=10, keep_ns=100)
    for t in range(0, 1000, 10):
        buffer.add(point(t, float(t)))
    buffer.prune(990)
    assert len(buffer) == 11 and buffer.at(890) is not None
    with pytest.raises(InvalidInput, match='non-finite q'):
        buffer.add(ReferencePoint(5, np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2)))


def test_extend_keeps_the_good_points_of_a_block_with_a_bad_one():
    """A block with a NaN point: that point is refused and counted, the others kept."""
    buffer = ReferenceBuffer(timeout_ns=10)
    q = np.array([[1.0, 1.0], [np.nan, 2.0], [3.0, 3.0]])
    assert buffer.extend([100, 200, 300], q, np.zeros((3, 2)), np.zeros((3, 2))) == 1
    assert len(buffer) == 2
    np.testing.assert_allclose(buffer.at(200).q, 2.0)  # interpolated over the gap


def test_extend_inserts_an_older_point_in_order_and_replaces_an_equal_time():
    """Points older than the newest go in order; a point at a held time replaces it."""
    buffer = ReferenceBuffer(timeout_ns=10)
    buffer.extend([100, 300], np.array([[1.0, 1.0], [3.0, 3.0]]), np.zeros((2, 2)),
                  np.zeros((2, 2)))
    buffer.extend([200, 300], np.array([[2.0, 2.0], [4.0, 4.0]]), np.zeros((2, 2)),
                  np.zeros((2, 2)))
    assert len(buffer) == 3
    np.testing.assert_allclose(buffer.at(200).q, 2.0)
    np.testing.assert_allclose(buffer.at(300).q, 4.0)
