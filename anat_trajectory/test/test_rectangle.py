"""The rectangle reference: corners, smoothness, holds, and the reach check."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from anat_description.errors import ConfigError, UnreachableTarget
from anat_trajectory.rectangle import Rectangle, RectangleConfig


def corner_times(rect: Rectangle) -> list[float]:
    """Times [s] at which the reference passes a corner during the first lap."""
    t0 = rect.config.t_start
    return list(t0 + np.concatenate(([0.0], np.cumsum(rect.edge_durations))))


@pytest.mark.parametrize('start_corner', [0, 1, 2, 3])
def test_corners_hit_exactly(start_corner):
    """At each corner time the reference is exactly at that corner, at rest."""
    rect = Rectangle(RectangleConfig(start_corner=start_corner, laps=2, t_start=0.5))
    for lap in range(2):
        for k, t in enumerate(corner_times(rect)[:4]):
            s = rect.sample(t + lap * rect.config.lap_duration)
            np.testing.assert_allclose(s.x, rect.corners[k], atol=1e-12)
            np.testing.assert_allclose(s.x_dot, 0.0, atol=1e-12)
            np.testing.assert_allclose(s.x_ddot, 0.0, atol=1e-9)


def test_corner_times_are_every_corner_of_every_lap():
    """corner_times(): 4 a lap, then the end; at each the reference is at a corner."""
    rect = Rectangle(RectangleConfig(laps=3, t_start=0.5, start_corner=2))
    times = rect.corner_times()
    assert len(times) == 13 and times[-1] == rect.t_end
    np.testing.assert_allclose(times[:4], corner_times(rect)[:4], atol=1e-12)
    for k, t in enumerate(times):
        np.testing.assert_allclose(rect.sample(t).x, rect.corners[k % 4], atol=1e-12)


def test_corners_form_the_configured_rectangle():
    """The corners lie in the (u, v) plane, with the configured width and height."""
    cfg = RectangleConfig()
    rect = Rectangle(cfg)
    sides = np.roll(rect.corners, -1, axis=0) - rect.corners
    np.testing.assert_allclose(np.linalg.norm(sides, axis=1),
                               [cfg.width, cfg.height, cfg.width, cfg.height])
    np.testing.assert_allclose(rect.corners.mean(axis=0), cfg.center, atol=1e-15)
    assert abs(sides[0] @ sides[1]) < 1e-15
    normal = np.cross(cfg.u, cfg.v)
    np.testing.assert_allclose(sides @ normal, 0.0, atol=1e-15)


def test_reference_is_continuous():
    """No jump in x, x_dot or x_ddot: each step is bounded by its derivative's peak x dt."""
    rect = Rectangle(RectangleConfig(laps=2))
    t = np.linspace(-0.5, rect.t_end + 0.5, 40001)
    dt = t[1] - t[0]
    samples = [rect.sample(ti) for ti in t]
    x, x_dot, x_ddot = (np.array([getattr(s, f) for s in samples])
                        for f in ('x', 'x_dot', 'x_ddot'))
    sides = np.linalg.norm(np.roll(rect.corners, -1, axis=0) - rect.corners, axis=1)
    jerk_peak = np.max(60.0 * sides / rect.edge_durations ** 3)  # the quintic's peak jerk
    for values, rate_peak in ((x, np.max(np.linalg.norm(x_dot, axis=1))),
                              (x_dot, np.max(np.linalg.norm(x_ddot, axis=1))),
                              (x_ddot, jerk_peak)):
        steps = np.linalg.norm(np.diff(values, axis=0), axis=1)
        assert np.max(steps) <= 1.01 * rate_peak * dt


def test_derivatives_match_finite_differences():
    """x_dot and x_ddot equal central finite differences of x and x_dot."""
    rect = Rectangle(RectangleConfig())
    h = 1e-5
    for t in np.linspace(0.01, rect.t_end - 0.01, 97):
        mid, before, after = rect.sample(t), rect.sample(t - h), rect.sample(t + h)
        np.testing.assert_allclose(mid.x_dot, (after.x - before.x) / (2 * h), atol=1e-8)
        # The jerk jumps at a corner, so there the difference is off by ~jerk * h.
        np.testing.assert_allclose(mid.x_ddot, (after.x_dot - before.x_dot) / (2 * h),
                                   atol=1e-5)


def test_holds_still_before_and_after():
    """Before the start and after the last lap the reference rests at the start corner."""
    rect = Rectangle(RectangleConfig(t_start=1.0, laps=3))
    for t in (-10.0, 0.0, 1.0, rect.t_end, rect.t_end + 100.0):
        s = rect.sample(t)
        np.testing.assert_array_equal(s.x, rect.corners[0])
        np.testing.assert_array_equal(s.x_dot, 0.0)
        np.testing.assert_array_equal(s.x_ddot, 0.0)
    assert rect.duration == pytest.approx(3 * rect.config.lap_duration)


def test_default_fits_the_workspace(anat):
    """The default rectangle passes the reach check."""
    Rectangle(RectangleConfig()).check_reachable(anat.workspace())


def test_oversize_rectangle_refused_naming_corner(anat):
    """A rectangle wider than the reach is refused, naming the corner that is too far."""
    rect = Rectangle(RectangleConfig(width=1.5))
    with pytest.raises(UnreachableTarget, match=r'corner \(-u,-v\) .* beyond the reach'):
        rect.check_reachable(anat.workspace())


def test_edge_through_dead_zone_refused_naming_edge(anat):
    """Corners in reach but an edge through the joint-2 axis: the edge is named."""
    ws = anat.workspace()
    cfg = RectangleConfig(center=(ws.axis_xy[0], ws.axis_xy[1] + 0.1, 0.25), width=0.6,
                          height=0.02, u=(1.0, 0.0, 0.0), v=(0.0, 1.0, 0.0))
    with pytest.raises(UnreachableTarget, match=r'edge \(-u,-v\) -> \(\+u,-v\) .* dead zone'):
        Rectangle(cfg).check_reachable(ws)


def test_too_high_rectangle_refused(anat):
    """A rectangle above the joint-1 stroke is refused, naming its height."""
    with pytest.raises(UnreachableTarget, match='height'):
        Rectangle(RectangleConfig(center=(0.4, 0.05, 0.7))).check_reachable(anat.workspace())


@pytest.mark.parametrize('change, message', [
    ({'width': 0.0}, r'width = 0.0 must be > 0'),
    ({'laps': 0}, r'laps = 0 must be an integer >= 1'),
    ({'start_corner': 4}, r'start_corner = 4 must be one of 0, 1, 2, 3'),
    ({'v': (0.0, 2.0, 0.0)}, r'must not be parallel'),
    ({'center': (0.0, float('nan'), 0.0)}, r'center\[1\] = nan must be a finite'),
    ({'lap_duration': float('inf')}, r'lap_duration = inf must be a finite'),
])
def test_bad_config_refused(change, message):
    """Each invalid field is refused with its name and rule."""
    with pytest.raises(ConfigError, match=message):
        replace(RectangleConfig(), **change)
