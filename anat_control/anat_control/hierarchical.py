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
row i of the inverse dynamics, so tau_i is row i of one RNEA call at (q_bar_i,
q_bar_dot_i) with the accelerations [q_ddot_1d .. u_i .. q_ddot_nd]: n RNEA calls per
tick, one per joint. The n problems are independent (each assumes the others follow
their references), so they are solved as one batch: column i of Q_bar, V_bar, A_bar is
joint i's hybrid point, and Pinocchio's ``rneaInParallel`` runs the n RNEAs in C++ in one
call. The paper computes joint n first, then n - 1, down to joint 1; as no joint's
problem uses another's result, the order does not change a bit of the torque.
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


_rnea_batch = pin.rneaInParallel


def _diagonal(matrix: np.ndarray) -> np.ndarray:
    """A writable view of the diagonal of the square ``matrix``."""
    step = matrix.strides[0] + matrix.strides[1]
    return np.lib.stride_tricks.as_strided(matrix, shape=(matrix.shape[0],),
                                           strides=(step,), writeable=True)


class PaperGains:
    """A law on ``model`` with the paper's gains (or ``config``'s), checked per joint."""

    def __init__(self, model: pin.Model, config: HierarchicalConfig | None = None) -> None:
        """Keep the model, its data and the gains Kp [1/s^2], Kd [1/s] as arrays."""
        self.model = model
        self.data = model.createData()
        self.config = (config or HierarchicalConfig()).for_joints(model.nv)
        self.kp = np.asarray(self.config.kp, dtype=float)
        self.kd = np.asarray(self.config.kd, dtype=float)


class HierarchicalLaw(PaperGains):
    """Eq. (18) for every active joint of ``model``, from joint n down to joint 1.

    The hybrid points of eqs. (15)-(17) live in preallocated column-major buffers (one
    column per joint, what ``rneaInParallel`` reads without a copy); nothing is
    allocated per call but the returned torque.
    """

    name = 'hierarchical'
    #: Any NaN or inf input makes some torque non-finite (see :meth:`compute`).
    propagates_non_finite = True

    def __init__(self, model: pin.Model, config: HierarchicalConfig | None = None) -> None:
        """Keep the model, the gains, the friction F = model.damping and the buffers."""
        super().__init__(model, config)
        self.friction = np.asarray(model.damping, dtype=float)  # F_i, eq. (1)
        n = int(model.nv)
        self._pool = pin.ModelPool(model, 1)
        self._q_bar, self._v_bar, self._a_bar, self._tau_bar = (
            np.zeros((n, n), order='F') for _ in range(4))
        # Row views of the transposes: assigning q_d to one fills every column with it.
        self._q_cols, self._v_cols, self._a_cols = (
            b.T for b in (self._q_bar, self._v_bar, self._a_bar))
        self._q_own, self._v_own, self._u, self._tau = (
            _diagonal(b) for b in (self._q_bar, self._v_bar, self._a_bar, self._tau_bar))
        self._scratch = np.empty(n)
        # One attribute read per call instead of fourteen (this runs at the loop rate).
        self._fill = (self._q_cols, self._v_cols, self._a_cols, self._q_own, self._v_own,
                      self._u, self._scratch, self.kp, self.kd)
        self._batch = (1, self._pool, self._q_bar, self._v_bar, self._a_bar, self._tau_bar)

    def compute(self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                a_d: np.ndarray) -> np.ndarray:
        """Return tau [N, N.m] of eq. (18) for measured (q, v) and reference (q_d, v_d, a_d).

        The five inputs are (n,) arrays. A NaN or inf in any of them makes some torque
        non-finite: u_j of eq. (19) sums all five with finite positive gains, tau_j has
        B_jj(q_bar_j) u_j with B_jj > 0, and NaN * 0 is NaN. The output stage checks the
        torque; it never needs to check the inputs one by one.
        """
        q_cols, v_cols, a_cols, q_own, v_own, u, scratch, kp, kd = self._fill
        q_cols[:] = q_d  # every column the reference, eqs. (15)-(17) ...
        v_cols[:] = v_d
        a_cols[:] = a_d
        q_own[:] = q  # ... but joint i's own entry in column i
        v_own[:] = v
        np.subtract(v_d, v, out=u)  # u of eq. (19), on the A_bar diagonal
        u *= kd
        u += a_d
        np.subtract(q_d, q, out=scratch)
        scratch *= kp
        u += scratch
        _rnea_batch(*self._batch)  # the n RNEAs: column i -> tau_bar[:, i]
        return self._tau + self.friction * v

