"""A time-indexed buffer of joint reference points, sampled at the controller's time.

The IK runs ahead of the clock; the controller asks for the reference at its own current
time, so the delay between nodes does not show up as tracking error. Between points the
reference is interpolated linearly; a time beyond the newest point by more than
``timeout_ns`` has no reference (the caller then holds).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from anat_description.errors import InvalidInput


@dataclass(frozen=True)
class ReferencePoint:
    """q_d [m, rad], q_dot_d [m/s, rad/s], q_ddot_d [m/s^2, rad/s^2] at time ``t_ns``."""

    t_ns: int
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


class ReferenceBuffer:
    """Sorted points; ``at(t)`` interpolates, ``prune`` drops what lies in the past."""

    def __init__(self, timeout_ns: int, keep_ns: int = 1_000_000_000) -> None:
        """Hold points; a query newer than the last point + ``timeout_ns`` finds none."""
        self.timeout_ns = int(timeout_ns)
        self.keep_ns = int(keep_ns)
        self._times: list[int] = []
        self._points: list[ReferencePoint] = []

    def __len__(self) -> int:
        """Number of points held."""
        return len(self._points)

    @property
    def newest_ns(self) -> int | None:
        """Time of the newest point [ns], or None when empty."""
        return self._times[-1] if self._times else None

    def add(self, point: ReferencePoint) -> None:
        """Insert ``point``; a point at an existing time replaces the old one."""
        for name in ('q', 'v', 'a'):
            if not np.all(np.isfinite(getattr(point, name))):
                raise InvalidInput(f'reference point at {point.t_ns} ns has non-finite {name}')
        self._insert(point)

    def extend(self, times: list[int], q: np.ndarray, v: np.ndarray, a: np.ndarray) -> int:
        """Insert the points (times[k], q[k], v[k], a[k]); return how many were refused.

        One finiteness check for the block; only when it fails are the points checked
        one by one, so that the good ones are kept. Rows are stored as views.
        """
        if np.isfinite(q).all() and np.isfinite(v).all() and np.isfinite(a).all():
            for k, t_ns in enumerate(times):
                point = ReferencePoint(int(t_ns), q[k], v[k], a[k])
                if not self._times or t_ns > self._times[-1]:  # the usual: newer points
                    self._times.append(point.t_ns)
                    self._points.append(point)
                else:
                    self._insert(point)
            return 0
        refused = 0
        for k, t_ns in enumerate(times):
            try:
                self.add(ReferencePoint(int(t_ns), q[k], v[k], a[k]))
            except InvalidInput:
                refused += 1
        return refused

    def _insert(self, point: ReferencePoint) -> None:
        i = bisect.bisect_left(self._times, point.t_ns)
        if i < len(self._times) and self._times[i] == point.t_ns:
            self._points[i] = point
            return
        self._times.insert(i, point.t_ns)
        self._points.insert(i, point)

    def covers(self, t_ns: int) -> bool:
        """True if a point at or after ``t_ns`` is held (interpolation needs no guess)."""
        return bool(self._times) and self._times[-1] >= t_ns

    def at(self, t_ns: int) -> ReferencePoint | None:
        """The reference at ``t_ns``, or None if there is none fresh enough."""
        times = self._times
        if not times or t_ns > times[-1] + self.timeout_ns:
            return None
        i = bisect.bisect_left(times, t_ns)
        if i < len(times) and times[i] == t_ns:
            return self._points[i]
        if i == 0:
            return None  # before the first point: the reference has not begun
        if i == len(times):
            last = self._points[-1]
            return ReferencePoint(t_ns, last.q, last.v, last.a)
        p0, p1 = self._points[i - 1], self._points[i]
        w = (t_ns - p0.t_ns) / (p1.t_ns - p0.t_ns)
        return ReferencePoint(t_ns, p0.q + w * (p1.q - p0.q), p0.v + w * (p1.v - p0.v),
                              p0.a + w * (p1.a - p0.a))

    def prune(self, t_ns: int) -> None:
        """Drop points older than ``t_ns - keep_ns``, keeping one for interpolation."""
        cut = bisect.bisect_left(self._times, t_ns - self.keep_ns)
        cut = min(cut, len(self._times) - 1)
        if cut > 0:
            del self._times[:cut]
            del self._points[:cut]
