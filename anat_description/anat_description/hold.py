"""A position hold with a gravity feed-forward: what holds the ANAT when nothing else does.

tau = tau_ff + Kp (q_hold - q) - Kd q_dot, saturated at the URDF effort limits, where the
feed-forward tau_ff is the model's gravity torque at q_hold (joint 1 carries about 63 N)
or a torque given by the caller (a microcontroller that knows no model uses its last
command). Used by the drive's command-loss reaction (``anat_hw_bridge.command_loss``)
and by the controller's safe state (``anat_control.safe_state``).

The PD gains follow from the inertia each joint feels at the hold position with the
others free, m_i = 1 / (M^-1)_ii: Kp_i = m_i w^2 and Kd_i = 2 zeta m_i w for one
bandwidth w [rad/s] and damping ratio zeta, so the same two numbers suit any number of
modules. (With M_ii instead, the coupled distal modules would see up to 17 x the gain:
unstable at a 1 ms period.) A PD sampled every ``period`` [s] holds while w period stays
small: at the default 50 rad/s it holds sampled every 8 ms and throws the light modules
at 10 ms (a controller at 100 Hz), so the bandwidth used is at most MAX_W_PERIOD / period.

A loop that runs late (a starved host: states answered tens of ms after they were
measured, commands held as long) has a delay the period does not show: a PD on a double
integrator, kp + kd s over s^2, crosses over at w_c^2 = (kd^2 + sqrt(kd^4 + 4 kp^2)) / 2
with the phase margin atan(kd w_c / kp), and a delay d costs it w_c d.
:func:`delay_margin` is the delay a loop takes while it keeps PHASE_KEEP of its margin
(half of it, if it has less than twice that); :meth:`GravityHold.limit_delay` lowers the
hold's bandwidth so that its margin covers the delay measured (about 0.39 / d for zeta 1:
8 ms at the default 50 rad/s).
Pure (no rclpy, no clock).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.validation import require_positive

#: The largest w x sample period the hold uses (half the 8 ms one that still held).
MAX_W_PERIOD = 0.25
#: [rad] The phase margin a delayed loop keeps (30 degrees; half its own if that is less).
PHASE_KEEP = np.pi / 6.0


def delay_margin(kp: np.ndarray | float, kd: np.ndarray | float,
                 keep: float = PHASE_KEEP) -> np.ndarray:
    """The delay [s] a PD loop on a double integrator takes, per joint, keeping ``keep``.

    ``kp`` [1/s^2] and ``kd`` [1/s] in acceleration units (a feedback-linearized joint,
    eq. (20), or a hold's w^2 and 2 zeta w). The loop kp + kd s over s^2 crosses over at
    w_c with the phase margin pm = atan(kd w_c / kp); the delay it takes while it keeps
    ``keep`` [rad] of it (half of it, if it has less than twice that) is
    (pm - min(keep, pm / 2)) / w_c. The paper's joint 1 (kp = kd = 80) crosses over at
    80.5 rad/s with an 89 degree margin: 12.9 ms keeping 30 degrees; its joint 2
    (35, 1.85) at 6.1 rad/s with 18 degrees: 26 ms.
    """
    kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
    w_c = np.sqrt(0.5 * (kd * kd + np.sqrt(kd ** 4 + 4.0 * kp * kp)))
    pm = np.arctan2(kd * w_c, kp)
    return (pm - np.minimum(keep, 0.5 * pm)) / w_c


@dataclass(frozen=True)
class HoldConfig:
    """The local PD of the ``hold`` reaction."""

    bandwidth: float = 50.0  # [rad/s] w of every joint
    damping_ratio: float = 1.0  # zeta

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        require_positive('hold_bandwidth', self.bandwidth)
        require_positive('hold_damping_ratio', self.damping_ratio)


class GravityHold:
    """A PD at the hold position with a feed-forward, saturated at the effort limits.

    ``model`` is the drive's idea of the robot (the nominal model, not the plant's true
    masses: the PD takes up the difference).
    """

    def __init__(self, model: pin.Model, config: HoldConfig | None = None,
                 period: float = 0.0) -> None:
        """Not engaged: :meth:`engage` sets the position to hold.

        ``period`` [s]: how often the PD is sampled (0: continuously, or faster than any
        cap matters); the bandwidth is ``config.bandwidth``, at most MAX_W_PERIOD / period.
        """
        self.model, self.data = model, model.createData()
        self.config = config if config is not None else HoldConfig()
        self.bandwidth = (min(self.config.bandwidth, MAX_W_PERIOD / period) if period > 0
                          else self.config.bandwidth)  # [rad/s] the w used
        self.period_bandwidth = self.bandwidth  # [rad/s] the w of the period, no delay
        self.level = 0  # quarter octaves below it (limit_delay)
        # [s] the delay the hold takes at 1 rad/s (at w: this / w)
        self.delay_at_1 = float(delay_margin(1.0, 2.0 * self.config.damping_ratio))
        self.inertia = np.zeros(int(model.nv))  # [kg, kg.m^2] felt at the hold position
        self.effort_limit = np.asarray(model.effortLimit, dtype=float)
        n = int(model.nv)
        self.q_hold = np.zeros(n)  # [m, rad]
        self.feed_forward = np.zeros(n)  # [N, N.m]
        self.kp = np.zeros(n)  # [N/m, N.m/rad]
        self.kd = np.zeros(n)  # [N.s/m, N.m.s/rad]

    def engage(self, q: np.ndarray, feed_forward: np.ndarray | None = None) -> None:
        """Hold at ``q`` [m, rad]; feed-forward the gravity torque there, or the one given."""
        self.q_hold = np.array(q, dtype=float)
        self.feed_forward = (pin.computeGeneralizedGravity(self.model, self.data, self.q_hold)
                             .copy() if feed_forward is None
                             else np.array(feed_forward, dtype=float))
        self.inertia = 1.0 / np.diag(pin.computeMinverse(self.model, self.data, self.q_hold))
        self._gains()

    def limit_delay(self, delay: float) -> bool:
        """Hold with a loop delay of ``delay`` [s]: the bandwidth whose margin covers it.

        The bandwidth goes in steps of a quarter octave below the period's, the largest
        whose margin covers ``delay`` (``delay`` <= 0: the period's); lowered at once,
        raised only as far as leaves a quarter octave to spare (hysteresis: a delay near
        a step does not change the gains each tick). Returns whether the
        gains changed (an engaged hold's do; the position held does not).
        """
        wanted = self.delay_at_1 / delay if delay > 0.0 else np.inf

        def level_for(w: float) -> int:  # the least steps down to a bandwidth <= w
            return (0 if w >= self.period_bandwidth
                    else int(np.ceil(4.0 * np.log2(self.period_bandwidth / w) - 1e-9)))

        level = level_for(wanted)
        if level <= self.level:
            level = min(self.level, level_for(wanted * 2.0 ** -0.25))
        if level == self.level:
            return False
        self.level = level
        self.bandwidth = self.period_bandwidth * 2.0 ** (-0.25 * level)
        self._gains()
        return True

    def _gains(self) -> None:
        w, zeta = self.bandwidth, self.config.damping_ratio
        self.kp, self.kd = self.inertia * w * w, 2.0 * zeta * self.inertia * w

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The hold torque [N, N.m] at the measured q [m, rad] and v [m/s, rad/s]."""
        tau = self.feed_forward + self.kp * (self.q_hold - q) - self.kd * v
        return np.clip(tau, -self.effort_limit, self.effort_limit)
