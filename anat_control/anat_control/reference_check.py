"""Screen joint reference points before they reach the law; pure (no rclpy).

A ``joint_reference`` point is refused, and counted by kind, when:

- ``length``: its positions are not one per joint, or its velocities or accelerations
  are neither empty (taken as 0) nor one per joint;
- ``negative_time``: its ``time_from_start`` is negative;
- ``position_limit``: a position lies outside the URDF limits;
- ``velocity_limit``: a velocity exceeds the URDF limit.

(A non-finite value is the reference buffer's refusal, ``non_finite``.) The rest go on,
as arrays with one row per point, in the message's column order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

#: The kinds of refusal, in the order they are checked.
KINDS = ('length', 'negative_time', 'position_limit', 'velocity_limit')


@dataclass(frozen=True)
class JointLimits:
    """Position [m, rad] and velocity [m/s, rad/s] limits of the active joints."""

    low: np.ndarray
    high: np.ndarray
    velocity: np.ndarray

    @classmethod
    def of(cls, model: pin.Model, order: np.ndarray | None = None) -> JointLimits:
        """The URDF limits of ``model``; ``order`` maps them to a message's columns."""
        limits = [np.asarray(x, dtype=float) for x in
                  (model.lowerPositionLimit, model.upperPositionLimit, model.velocityLimit)]
        if order is not None:
            inverse = np.empty_like(order)
            inverse[order] = np.arange(len(order))
            limits = [x[inverse] for x in limits]
        return cls(*limits)


@dataclass
class Screened:
    """The points that passed, as rows, and what was refused, by kind."""

    offsets_ns: list[int]
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    refused: dict[str, int] = field(default_factory=dict)
    reasons: dict[str, str] = field(default_factory=dict)  # the first of each kind

    def refuse(self, kind: str, reason: str) -> None:
        """Count one refusal of ``kind``; keep the first reason of each kind."""
        self.refused[kind] = self.refused.get(kind, 0) + 1
        self.reasons.setdefault(kind, reason)


def screen_points(offsets_ns: Sequence[int], positions: Sequence[Sequence[float]],
                  velocities: Sequence[Sequence[float]],
                  accelerations: Sequence[Sequence[float]], limits: JointLimits,
                  names: Sequence[str]) -> Screened:
    """Check each point (``time_from_start`` [ns] and its fields, in ``names`` order).

    Limits are compared with a margin of 1e-9 (a point computed at a limit stays in).
    """
    n = len(names)
    zeros = [0.0] * n
    keep: list[int] = []
    rows: tuple[list[Sequence[float]], list[Sequence[float]], list[Sequence[float]]] = (
        [], [], [])
    out = Screened([], np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n)))
    for k, (t, q, v, a) in enumerate(
            zip(offsets_ns, positions, velocities, accelerations, strict=True)):
        if len(q) != n or len(v) not in (0, n) or len(a) not in (0, n):
            out.refuse('length', f'point {k}: {len(q)} positions, {len(v)} velocities, '
                       f'{len(a)} accelerations for {n} joints (velocities and '
                       'accelerations: none or one per joint)')
            continue
        if t < 0:
            out.refuse('negative_time', f'point {k}: time_from_start {t * 1e-9:.6f} s < 0')
            continue
        q_k = np.asarray(q, dtype=float)
        outside = np.flatnonzero((q_k < limits.low - 1e-9) | (q_k > limits.high + 1e-9))
        if outside.size:
            j = int(outside[0])
            out.refuse('position_limit', f'point {k}: {names[j]} at {q_k[j]:.4g} outside '
                       f'[{limits.low[j]:.4g}, {limits.high[j]:.4g}]')
            continue
        v_k = np.asarray(v if len(v) else zeros, dtype=float)
        fast = np.flatnonzero(np.abs(v_k) > limits.velocity + 1e-9)
        if fast.size:
            j = int(fast[0])
            out.refuse('velocity_limit', f'point {k}: {names[j]} at speed {v_k[j]:.4g} over '
                       f'its limit {limits.velocity[j]:.4g}')
            continue
        keep.append(int(t))
        rows[0].append(q)
        rows[1].append(v if len(v) else zeros)
        rows[2].append(a if len(a) else zeros)
    if keep:
        out.offsets_ns = keep
        out.q, out.v, out.a = (np.array(r, dtype=float) for r in rows)
    return out
