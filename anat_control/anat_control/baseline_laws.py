"""The two torque laws the hierarchical one is compared with (``anat_compare``).

Both take the paper's gains (:class:`anat_control.hierarchical.HierarchicalConfig`):

- **Computed torque** (the full-model feedback linearization the paper sets its
  hierarchical law against): ``tau = B(q) u + C(q, q_dot) q_dot + G(q) + F q_dot`` with
  ``u = q_ddot_d + Kd (q_dot_d - q_dot) + Kp (q_d - q)`` for all joints at once, one
  RNEA at the measured state. With an exact model every joint's error obeys eq. (20),
  ``e_ddot + Kd e_dot + Kp e = 0``, as under the hierarchical law: the same gains give the
  same closed-loop bandwidth; the two differ in what they assume of the other joints
  (measured here, following their references there).
- **PD plus gravity compensation** (the industrial baseline): ``tau = Kp' (q_d - q) +
  Kd' (q_dot_d - q_dot) + G(q)``, no model of inertia, Coriolis or friction. Its joint
  gains are the paper's scaled by the inertia each joint feels at mid-range of the joint
  limits, ``Kp'_i = B_ii(q_mid) Kp_i``, ``Kd'_i = B_ii(q_mid) Kd_i``: the same bandwidth
  for a joint alone at that configuration, so the comparison shows what the model terms
  buy. Fixed when the law is made, so that no call (a node's warm-up, the first state)
  changes them: scaled at the first state seen, the ROS graph (warmed at mid-range) and
  the offline loop (at the start corner) ran different gains.

Pure: numpy and Pinocchio only.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from anat_control.hierarchical import HierarchicalConfig, PaperGains


class ComputedTorqueLaw(PaperGains):
    """Full-model feedback linearization: one RNEA at the measured (q, v)."""

    name = 'computed_torque'
    #: NaN or inf in any input reaches the RNEA's acceleration or state: tau not finite.
    propagates_non_finite = True

    def __init__(self, model: pin.Model, config: HierarchicalConfig | None = None) -> None:
        """The gains, the friction F = model.damping and the outer loop's buffer."""
        super().__init__(model, config)
        self.friction = np.asarray(model.damping, dtype=float)
        self._u = np.empty(model.nv)

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """tau [N, N.m] = RNEA(q, v, u) + F v, u the outer loop of eq. (19) for all joints."""
        u = self._u
        np.subtract(q_d, q, out=u)
        u *= self.kp
        u += a_d
        u += self.kd * (v_d - v)
        return pin.rnea(self.model, self.data, q, v, u) + self.friction * v


class PdGravityLaw(PaperGains):
    """Joint PD with gravity compensation; gains scaled by the inertia at mid-range."""

    name = 'pd_gravity'
    #: The PD terms carry any NaN or inf of the inputs into the torque.
    propagates_non_finite = True

    def __init__(self, model: pin.Model, config: HierarchicalConfig | None = None) -> None:
        """The paper's gains, scaled at mid-range of the joint limits."""
        super().__init__(model, config)
        q_mid = 0.5 * (np.asarray(model.lowerPositionLimit, dtype=float)
                       + np.asarray(model.upperPositionLimit, dtype=float))
        self.joint_kp, self.joint_kd = self.scale_gains(q_mid)  # [N/m, N.m/rad], [N.s/m, ..]

    def scale_gains(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kp' = B_ii(q0) Kp, Kd' = B_ii(q0) Kd: the paper's bandwidth at ``q0``."""
        inertia = np.diag(pin.crba(self.model, self.data, np.asarray(q0, dtype=float))).copy()
        self.joint_kp, self.joint_kd = inertia * self.kp, inertia * self.kd
        return self.joint_kp, self.joint_kd

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """tau [N, N.m] = Kp' (q_d - q) + Kd' (v_d - v) + G(q); ``a_d`` is not used."""
        kp, kd = self.joint_kp, self.joint_kd
        if not np.all(np.isfinite(q)):
            return np.full(self.model.nv, np.nan)  # the output stage names the input
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)
        # 0 * a_d: a NaN or inf there still makes the torque non-finite (the contract of
        # propagates_non_finite), though the law does not use the acceleration.
        return kp * (q_d - q) + kd * (v_d - v) + gravity + 0.0 * a_d
