"""Soft joint limits for a torque-controlled robot: ros_control's law, in accelerations.

ros_control's effort soft limits (``EffortJointSoftLimitsHandle``) bound the command of
joint i by the measured position q and velocity v:

    v_lo = clamp(-k_p (q - q_lo), -v_max, v_max),  v_hi = clamp(-k_p (q - q_hi), -v_max, v_max)
    lo = -k_v (v - v_lo),                          hi = -k_v (v - v_hi)

so a joint near its soft position limit q_lo / q_hi may move towards it only as fast as
k_p times the distance left, and no joint faster than its URDF velocity limit v_max.
ros_control applies lo, hi to the joint's effort. On the ANAT that fights the robot:
at rest at the upper soft limit it allows 0 N on joint 1, which carries about 63 N, and
a distal module's effort during tracking is mostly the coupling from the others, which
a per-joint bound that is stable at 1 kHz would cut. Here the same bounds apply to the
*joint acceleration* the command causes on the model (k_v in 1/s):

    a = M^-1 (tau - F v - h(q, v))   (Pinocchio's aba), a_i clamped to [lo_i, hi_i],
    and if any was clamped: tau = rnea(q, v, a) + F v, clamped to the effort limits,

so at rest on a soft limit the torque is the gravity torque (it holds), the other
joints keep the accelerations the law asked for, and the joint's own approach is the
first-order v' = -k_v (v - v_hi). When no bound binds, ``tau`` is returned as it came
(the law's result bit for bit). The soft limits lie ``margin`` of each joint's range
inside the URDF limits. Pure (no rclpy, no clock).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError
from anat_description.validation import require_positive


@dataclass(frozen=True)
class SoftLimitConfig:
    """The soft limits' settings; units in the field comments."""

    enabled: bool = True
    margin: float = 0.02  # fraction of each joint's range between soft and URDF limit
    k_position: float = 20.0  # [1/s] k_p: allowed speed per distance left to the limit
    k_velocity: float = 50.0  # [1/s] k_v: allowed acceleration per velocity excess

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        if not 0.0 <= self.margin < 0.5:
            raise ConfigError(f'soft_limit_margin = {self.margin} must be in [0, 0.5)')
        require_positive('soft_limit_k_position', self.k_position)
        require_positive('soft_limit_k_velocity', self.k_velocity)


class SoftLimits:
    """Bound a torque command by the soft position limits and the velocity limits."""

    def __init__(self, model: pin.Model, config: SoftLimitConfig | None = None) -> None:
        """Limits from the URDF (``model``), gains from ``config``."""
        self.config = cfg = config if config is not None else SoftLimitConfig()
        self.model, self.data = model, model.createData()
        low = np.asarray(model.lowerPositionLimit, dtype=float)
        high = np.asarray(model.upperPositionLimit, dtype=float)
        span = high - low
        self.q_low = low + cfg.margin * span  # [m, rad] the soft limits
        self.q_high = high - cfg.margin * span
        self.v_max = np.asarray(model.velocityLimit, dtype=float)  # [m/s, rad/s]
        self.effort = np.asarray(model.effortLimit, dtype=float)  # [N, N.m]
        self.friction = np.asarray(model.damping, dtype=float)  # F, eq. (1)

    def bounds(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) [m/s^2, rad/s^2]: the bounds of each joint's acceleration at q, v."""
        cfg, v_max = self.config, self.v_max
        v_lo = np.clip(-cfg.k_position * (q - self.q_low), -v_max, v_max)
        v_hi = np.clip(-cfg.k_position * (q - self.q_high), -v_max, v_max)
        return -cfg.k_velocity * (v - v_lo), -cfg.k_velocity * (v - v_hi)

    def apply(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray | None]:
        """``tau`` [N, N.m] within the soft limits at the measured q, v.

        Returns the torque and the mask of the joints whose acceleration it bound (None:
        it bound none, and the torque is ``tau`` itself). Disabled: ``tau`` unchanged.
        """
        if not self.config.enabled:
            return tau, None
        lo, hi = self.bounds(q, v)
        friction = self.friction * v
        a = pin.aba(self.model, self.data, q, v, tau - friction)
        bound = (a < lo) | (a > hi)
        if not bound.any():
            return tau, None
        a = np.where(bound, np.minimum(np.maximum(a, lo), hi), a)
        out = pin.rnea(self.model, self.data, q, v, a) + friction
        return np.clip(out, -self.effort, self.effort), bound

    def describe(self, q: np.ndarray, v: np.ndarray, bound: np.ndarray,
                 names: tuple[str, ...] | list[str]) -> str:
        """Which joints the soft limits bound and why, for a person (log, diagnostics)."""
        parts = []
        for i in np.flatnonzero(bound):
            if q[i] >= self.q_high[i] - self.v_max[i] / self.config.k_position and v[i] > 0:
                why = f'near its upper soft limit {self.q_high[i]:.3f}'
            elif q[i] <= self.q_low[i] + self.v_max[i] / self.config.k_position and v[i] < 0:
                why = f'near its lower soft limit {self.q_low[i]:.3f}'
            else:
                why = f'velocity {v[i]:.3f} against its limit {self.v_max[i]:.3f}'
            parts.append(f'{names[i]} at {q[i]:.3f} ({why})')
        return 'soft limits bound ' + ', '.join(parts)
