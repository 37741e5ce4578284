"""The hierarchical feedback-linearization torque law, eqs. (6)-(20).

Joint i is controlled as if every other joint followed its desired trajectory. With
the hybrid coordinates of eqs. (15)-(17),

    q_bar_i     = [q_1d .. q_(i-1)d, q_i,     q_(i+1)d .. q_nd]
    q_bar_dot_i = [q_dot_1d .. q_dot_i .. q_dot_nd]

the law of eq. (18) is

    tau_i = sum_{j != i} B_ij(q_bar_i) q_ddot_jd + B_ii(q_bar_i) u_i
            + C_i(q_bar_i, q_bar_dot_i) + F_i q_dot_i + G_i(q_bar_i),
    u_i   = q_ddot_id + Kd_i (q_dot_id - q_dot_i) + Kp_i (q_id - q_i),        eq. (19)

which turns joint i's error dynamics into eq. (20). Row i of B(q) a + C(q, v) + G(q) is
row i of the inverse dynamics, so tau_i is one RNEA call at (q_bar_i, q_bar_dot_i) with
the accelerations [q_ddot_1d .. u_i .. q_ddot_nd]: n RNEA calls per tick, computed for
joint n first and down to joint 1 as the paper orders them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError
from anat_description.validation import require_vector

#: The paper's gains, Section IV: joint 1 (prismatic) first.
PAPER_KP: tuple[float, ...] = (80.0, 35.0, 25.0, 25.0, 20.0)  # [1/s^2]
PAPER_KD: tuple[float, ...] = (80.0, 1.85, 2.0, 12.0, 12.0)  # [1/s]


@dataclass(frozen=True)
class HierarchicalConfig:
    """Per-joint gains Kp_i [1/s^2] and Kd_i [1/s] of eq. (19), joint 1 first."""

    kp: tuple[float, ...] = PAPER_KP
    kd: tuple[float, ...] = PAPER_KD

    def __post_init__(self) -> None:
        """Check the gains are finite and > 0 (eq. (20) is stable only then)."""
        require_vector('kp', self.kp, len(self.kp), positive=True)
        require_vector('kd', self.kd, len(self.kd), positive=True)
        if len(self.kp) != len(self.kd):
            raise ConfigError(f'kp has {len(self.kp)} gains but kd has {len(self.kd)}')

    def for_joints(self, n: int) -> HierarchicalConfig:
        """Return self if it has ``n`` gains; raise ConfigError otherwise."""
        if len(self.kp) != n:
            raise ConfigError(f'kp and kd have {len(self.kp)} gains, the model has {n} '
                              'active joints')
        return self


class HierarchicalLaw:
    """Eq. (18) for every active joint of ``model``, from joint n down to joint 1."""

    name = 'hierarchical'

    def __init__(self, model: pin.Model, config: HierarchicalConfig | None = None) -> None:
        """Keep the model, a data buffer, the gains and the friction F = model.damping."""
        self.model = model
        self.data = model.createData()
        self.config = (config or HierarchicalConfig()).for_joints(model.nv)
        self.kp = np.asarray(self.config.kp, dtype=float)
        self.kd = np.asarray(self.config.kd, dtype=float)
        self.friction = np.asarray(model.damping, dtype=float)  # F_i, eq. (1)

    def auxiliary_input(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray,
                        v_d: np.ndarray, a_d: np.ndarray) -> np.ndarray:
        """Return u of eq. (19) for every joint [m/s^2, rad/s^2]."""
        return a_d + self.kd * (v_d - v) + self.kp * (q_d - q)

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """Return tau [N, N.m] of eq. (18) for measured (q, v) and reference (q_d, v_d, a_d)."""
        u = self.auxiliary_input(q, v, q_d, v_d, a_d)
        tau = np.empty(self.model.nv)
        q_bar, v_bar, a_bar = q_d.copy(), v_d.copy(), a_d.copy()
        for i in reversed(range(self.model.nv)):
            q_bar[i], v_bar[i], a_bar[i] = q[i], v[i], u[i]  # eqs. (15)-(17)
            tau[i] = pin.rnea(self.model, self.data, q_bar, v_bar, a_bar)[i]
            q_bar[i], v_bar[i], a_bar[i] = q_d[i], v_d[i], a_d[i]
        return tau + self.friction * v

