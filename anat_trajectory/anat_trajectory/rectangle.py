"""The rectangular workspace trajectory of the experiment (Section IV, Fig. 5).

The tool goes round a rectangle in a plane of any orientation. Each edge follows the
quintic time law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, so position, velocity and
acceleration are continuous everywhere and velocity and acceleration are zero at every
corner. Edge durations are proportional to edge lengths. Before ``t_start`` and after the
last lap the reference holds still at the start corner.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from anat_description.errors import ConfigError, UnreachableTarget
from anat_description.model import Workspace
from anat_description.validation import require_positive, require_vector

CORNER_NAMES = ('(-u,-v)', '(+u,-v)', '(+u,+v)', '(-u,+v)')


@dataclass(frozen=True)
class RectangleConfig:
    """A rectangle in the base frame and its time law.

    ``center`` [m]; ``u`` and ``v`` span the plane (normalised here; ``v`` is made
    orthogonal to ``u``); ``width`` [m] along u, ``height`` [m] along v; ``lap_duration``
    [s]; ``laps`` >= 1; ``start_corner`` 0..3 indexes CORNER_NAMES, the tool then goes
    towards +u from corners 0 and 3 (counter-clockwise about u x v); ``t_start`` [s] is
    when the motion begins.

    The default lies in a plane tilted 45 degrees about the base y axis, so the tool
    moves in x, y and z and all five active joints move.
    """

    center: tuple[float, float, float] = (0.40, 0.05, 0.25)
    u: tuple[float, float, float] = (0.0, 1.0, 0.0)
    v: tuple[float, float, float] = (1.0, 0.0, 1.0)
    width: float = 0.16
    height: float = 0.12
    lap_duration: float = 8.0
    laps: int = 1
    start_corner: int = 0
    t_start: float = 0.0

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        require_vector('center', self.center, 3)
        u = np.array(require_vector('u', self.u, 3))
        v = np.array(require_vector('v', self.v, 3))
        if np.linalg.norm(u) < 1e-9:
            raise ConfigError(f'u = {self.u} must be a non-zero vector')
        if np.linalg.norm(np.cross(u, v)) < 1e-9 * max(float(np.linalg.norm(v)), 1.0):
            raise ConfigError(f'v = {self.v} must not be parallel to u = {self.u}')
        require_positive('width', self.width)
        require_positive('height', self.height)
        require_positive('lap_duration', self.lap_duration)
        if int(self.laps) != self.laps or self.laps < 1:
            raise ConfigError(f'laps = {self.laps} must be an integer >= 1')
        if self.start_corner not in (0, 1, 2, 3):
            raise ConfigError(f'start_corner = {self.start_corner} must be one of 0, 1, 2, 3 '
                              f'({", ".join(CORNER_NAMES)})')
        if not math.isfinite(self.t_start):
            raise ConfigError(f't_start = {self.t_start} must be finite')


@dataclass(frozen=True)
class WorkspaceSample:
    """Desired tool position x [m], velocity x_dot [m/s], acceleration x_ddot [m/s^2]."""

    x: np.ndarray
    x_dot: np.ndarray
    x_ddot: np.ndarray


def _quintic(tau: float) -> tuple[float, float, float]:
    """Return s, ds/dtau, d2s/dtau2 of the minimum-jerk law on tau in [0, 1]."""
    t2 = tau * tau
    t3 = t2 * tau
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)
    return s, ds, dds


class Rectangle:
    """Evaluate the rectangle reference x(t), x_dot(t), x_ddot(t) at any time t [s]."""

    def __init__(self, config: RectangleConfig) -> None:
        """Precompute the corners and edge timing of ``config``."""
        self.config = config
        u = np.asarray(config.u, dtype=float)
        u = u / np.linalg.norm(u)
        v = np.asarray(config.v, dtype=float)
        v = v - u * float(u @ v)
        v = v / np.linalg.norm(v)
        c = np.asarray(config.center, dtype=float)
        hw, hh = 0.5 * config.width, 0.5 * config.height
        ring = [c - hw * u - hh * v, c + hw * u - hh * v, c + hw * u + hh * v, c - hw * u + hh * v]
        k = config.start_corner
        #: Corners in visiting order, starting at the start corner; [m] base frame.
        self.corners = np.array([ring[(k + i) % 4] for i in range(4)])
        self.corner_labels = tuple(CORNER_NAMES[(k + i) % 4] for i in range(4))
        lengths = np.linalg.norm(np.roll(self.corners, -1, axis=0) - self.corners, axis=1)
        #: Duration of each edge [s], proportional to its length.
        self.edge_durations = config.lap_duration * lengths / lengths.sum()
        self._edge_starts = np.concatenate(([0.0], np.cumsum(self.edge_durations)[:-1]))
        self.t_end = config.t_start + config.laps * config.lap_duration

    def corner_times(self) -> np.ndarray:
        """Times [s] at which the tool is at a corner: every corner of every lap, the end."""
        cfg = self.config
        laps = [cfg.t_start + lap * cfg.lap_duration + self._edge_starts
                for lap in range(cfg.laps)]
        return np.append(np.concatenate(laps), self.t_end)

    @property
    def duration(self) -> float:
        """Time from the start of the motion to its end [s]."""
        return self.t_end - self.config.t_start

    def sample(self, t: float) -> WorkspaceSample:
        """Return the reference at time ``t`` [s]; holds still outside the motion."""
        zero = np.zeros(3)
        if not math.isfinite(t):
            raise ConfigError(f't = {t} must be finite')
        if t <= self.config.t_start or t >= self.t_end:
            return WorkspaceSample(self.corners[0].copy(), zero, zero.copy())
        t_lap = math.fmod(t - self.config.t_start, self.config.lap_duration)
        edge = int(np.searchsorted(self._edge_starts, t_lap, side='right') - 1)
        edge = min(max(edge, 0), 3)
        duration = self.edge_durations[edge]
        tau = min(max((t_lap - self._edge_starts[edge]) / duration, 0.0), 1.0)
        s, ds, dds = _quintic(tau)
        a = self.corners[edge]
        delta = self.corners[(edge + 1) % 4] - a
        return WorkspaceSample(a + delta * s, delta * (ds / duration),
                               delta * (dds / duration ** 2))

    def check_reachable(self, workspace: Workspace, points_per_edge: int = 50) -> None:
        """Raise UnreachableTarget naming the first corner or edge outside ``workspace``."""
        for i, corner in enumerate(self.corners):
            why = workspace.violation(corner)
            if why is not None:
                raise UnreachableTarget(
                    f'rectangle corner {self.corner_labels[i]} at {_xyz(corner)} is '
                    f'unreachable: {why}')
        for i in range(4):
            a, b = self.corners[i], self.corners[(i + 1) % 4]
            for s in np.linspace(0.0, 1.0, points_per_edge + 1)[1:-1]:
                point = a + (b - a) * s
                why = workspace.violation(point)
                if why is not None:
                    raise UnreachableTarget(
                        f'rectangle edge {self.corner_labels[i]} -> '
                        f'{self.corner_labels[(i + 1) % 4]} is unreachable at {_xyz(point)}: '
                        f'{why}')


def _xyz(p: Sequence[float]) -> str:
    return '(' + ', '.join(f'{float(c):.4f}' for c in p) + ') m'


#: The RectangleConfig fields a node takes as parameters (all but t_start).
RECTANGLE_FIELDS = ('center', 'u', 'v', 'width', 'height', 'lap_duration', 'laps',
                    'start_corner')


def rectangle_config(values: Mapping[str, Any], t_start: float = 0.0) -> RectangleConfig:
    """Build a validated RectangleConfig from parameter values (missing ones: defaults)."""
    default = RectangleConfig()
    kwargs: dict[str, Any] = {}
    for name in RECTANGLE_FIELDS:
        value = values.get(name, getattr(default, name))
        if name in ('center', 'u', 'v'):
            value = tuple(float(c) for c in value)
        elif name in ('laps', 'start_corner'):
            value = int(value)
        else:
            value = float(value)
        kwargs[name] = value
    return RectangleConfig(t_start=float(t_start), **kwargs)
