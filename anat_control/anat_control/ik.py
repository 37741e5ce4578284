"""Inverse kinematics with the generalized inverse Jacobian, eq. (3), as a second-order CLIK.

Eq. (3) maps the workspace velocity to the joint space through J^+ = J^T (J J^T)^-1. To
give the controller q_d, q_dot_d and q_ddot_d that are consistent with each other and do
not drift, the reference is integrated from the second-order relation

    q_ddot_d = J^+ (x_ddot + kd (x_dot - J q_dot_d) + kp (x - f(q_d)) - J_dot q_dot_d)
               - N (k_null q_dot_d + k_posture (q_d - q_posture)),

where f is the direct kinematics of eq. (4) and N = I - J^+ J projects on the null space
(the self-motion of the redundant trunk, damped so that it cannot build up over laps).
With W = I and no damping J^+ is exactly eq. (3)'s matrix. A joint weighting W gives
J^+ = W^-1 J^T (J W^-1 J^T)^-1 (metres against radians; larger weight, less motion), and
below ``sigma_threshold`` the inverse is damped (damped least squares), which bounds the
joint velocity near the stretched-out singularity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError, UnreachableTarget
from anat_description.model import AnatModel
from anat_description.validation import finite_array, require_positive, require_vector

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: A workspace sample: x [m], x_dot [m/s], x_ddot [m/s^2], base frame.
Sample = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class IkConfig:
    """Gains and numerics of the CLIK; units in the field comments."""

    kp: float = 400.0  # [1/s^2] task position correction
    kd: float = 40.0  # [1/s] task velocity correction (critical damping for kp = 400)
    null_damping: float = 10.0  # [1/s] damping of the self-motion velocity
    null_posture: float = 4.0  # [1/s^2] pull of the self-motion towards the start posture
    sigma_threshold: float = 0.02  # [m] smallest singular value below which DLS damps
    damping_max: float = 0.02  # [m] the DLS damping lambda at a singular value of 0
    joint_weights: tuple[float, ...] | None = None  # W diagonal, one per active joint
    start_tolerance: float = 1e-10  # [m] residual accepted by the start solve
    start_iterations: int = 500

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        for name in ('kp', 'kd', 'sigma_threshold', 'damping_max', 'start_tolerance'):
            require_positive(name, getattr(self, name))
        for name in ('null_damping', 'null_posture'):
            require_positive(name, getattr(self, name), allow_zero=True)
        if self.joint_weights is not None:
            require_vector('joint_weights', self.joint_weights, len(self.joint_weights),
                           positive=True)
        if int(self.start_iterations) != self.start_iterations or self.start_iterations < 1:
            raise ConfigError(f'start_iterations = {self.start_iterations} must be an '
                              'integer >= 1')


@dataclass(frozen=True)
class JointReference:
    """One desired joint state: q_d [m, rad], q_dot_d [m/s, rad/s], q_ddot_d [m/s^2, rad/s^2].

    ``task_error`` [m] is |x - f(q_d)|, ``sigma_min`` [m] the smallest singular value of
    the weighted Jacobian, ``damped`` whether DLS was active and ``limited`` whether the
    velocity or position limits clipped the reference.
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    task_error: float
    sigma_min: float
    damped: bool
    limited: bool


@dataclass(frozen=True)
class _Inverse:
    pinv: np.ndarray  # (n, m) damped weighted generalized inverse
    null: np.ndarray  # (n, n) null-space projector I - J^+ J (undamped)
    sigma_min: float
    damped: bool


class ClikIntegrator:
    """Integrate the joint reference of a workspace trajectory (second-order CLIK).

    Pure: the reference state is an argument and a result; no clock inside.
    """

    def __init__(self, anat: AnatModel, config: IkConfig | None = None) -> None:
        """Prepare the model data and the weighting of ``config`` for ``anat``."""
        self.anat = anat
        self.config = config if config is not None else IkConfig()
        self.model = anat.model
        self.data = self.model.createData()
        n = self.model.nq
        weights = self.config.joint_weights
        if weights is not None and len(weights) != n:
            raise ConfigError(f'joint_weights has {len(weights)} values, expected {n} '
                              f'(one per active joint {list(anat.joint_names)})')
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
        self._w_inv_sqrt = 1.0 / np.sqrt(w)
        self._w_sqrt = np.sqrt(w)
        self._v_max = np.asarray(self.model.velocityLimit, dtype=float)
        self._q_low = np.asarray(self.model.lowerPositionLimit, dtype=float)
        self._q_high = np.asarray(self.model.upperPositionLimit, dtype=float)
        self.q_posture = anat.neutral()

    # Kinematics -------------------------------------------------------------------
    def kinematics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
        """Return tool position f(q) [m], Jacobian J (3 x n) and drift J_dot v [m/s^2]."""
        model, data, fid = self.model, self.data, self.anat.tool_frame_id
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        p = data.oMf[fid].translation.copy()
        drift = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear.copy()
        J = pin.computeFrameJacobian(model, data, q, fid, _LWA)[:3, :]
        return p, J, drift

    def inverse(self, J: np.ndarray) -> _Inverse:
        """Weighted, damped generalized inverse of ``J`` and its null-space projector."""
        Jw = J * self._w_inv_sqrt  # J W^-1/2
        U, s, Vt = np.linalg.svd(Jw, full_matrices=False)
        sigma_min = float(s[-1])
        eps, lam_max = self.config.sigma_threshold, self.config.damping_max
        lam2 = 0.0 if sigma_min >= eps else (1.0 - (sigma_min / eps) ** 2) * lam_max ** 2
        pinv = (self._w_inv_sqrt[:, None] * Vt.T) @ np.diag(s / (s * s + lam2)) @ U.T
        Vr = Vt[s > 1e-12 * max(s[0], 1e-300)].T
        null = np.eye(J.shape[1]) - (self._w_inv_sqrt[:, None] * Vr) @ (Vr.T * self._w_sqrt)
        return _Inverse(pinv, null, sigma_min, lam2 > 0.0)

    # The CLIK ---------------------------------------------------------------------
    def evaluate(self, q: np.ndarray, v: np.ndarray, x: np.ndarray, x_dot: np.ndarray,
                 x_ddot: np.ndarray, limited: bool = False) -> JointReference:
        """Return the reference at (q_d, q_dot_d) with q_ddot_d from the CLIK relation."""
        cfg = self.config
        p, J, drift = self.kinematics(q, v)
        inv = self.inverse(J)
        e = x - p
        task = x_ddot + cfg.kd * (x_dot - J @ v) + cfg.kp * e - drift
        a = inv.pinv @ task - inv.null @ (cfg.null_damping * v
                                          + cfg.null_posture * (q - self.q_posture))
        return JointReference(q, v, a, float(np.linalg.norm(e)), inv.sigma_min,
                              inv.damped, limited)

    def start(self, x: np.ndarray, x_dot: np.ndarray, x_ddot: np.ndarray,
              q_seed: np.ndarray | None = None) -> JointReference:
        """Solve q_d(0) with f(q_d(0)) = x near ``q_seed``; q_dot_d(0) = J^+ x_dot, eq. (3).

        The solution is also the posture the self-motion is pulled to. Raises
        UnreachableTarget if no configuration within the joint limits reaches ``x``.
        """
        n = self.model.nq
        x = finite_array('x', x, 3)
        seed = self.default_seed() if q_seed is None else finite_array('q_seed', q_seed, n)
        q = self.solve_position(x, seed)
        self.q_posture = q.copy()
        _, J, _ = self.kinematics(q, np.zeros(n))
        v = self.inverse(J).pinv @ finite_array('x_dot', x_dot, 3)
        return self.evaluate(q, v, x, x_dot, finite_array('x_ddot', x_ddot, 3))

    def default_seed(self) -> np.ndarray:
        """A bent posture in the middle of the stroke: away from the straight singularity."""
        q = self.anat.neutral()
        q[1:] = -0.5
        q[1] = 0.6
        return np.clip(q, self._q_low, self._q_high)

    def solve_position(self, x: np.ndarray, q_seed: np.ndarray) -> np.ndarray:
        """Return q within the limits with f(q) = x, nearest ``q_seed`` in the W metric."""
        cfg = self.config
        q = np.clip(q_seed.copy(), self._q_low, self._q_high)
        zero = np.zeros(self.model.nv)
        residual = np.inf
        for _ in range(cfg.start_iterations):
            p, J, _ = self.kinematics(q, zero)
            e = x - p
            residual = float(np.linalg.norm(e))
            if residual < cfg.start_tolerance:
                return q
            inv = self.inverse(J)
            step = inv.pinv @ e + 0.2 * (inv.null @ (q_seed - q))
            q = np.clip(q + step, self._q_low, self._q_high)
        raise UnreachableTarget(
            f'no configuration within the joint limits reaches ({x[0]:.4f}, {x[1]:.4f}, '
            f'{x[2]:.4f}) m: residual {residual:.3g} m after {cfg.start_iterations} '
            'iterations')

    def step(self, ref: JointReference, x: np.ndarray, x_dot: np.ndarray,
             x_ddot: np.ndarray, dt: float) -> JointReference:
        """Advance ``ref`` by ``dt`` [s] and evaluate it against the sample at t + dt.

        The integration is exact for the held acceleration, so q_d, q_dot_d and q_ddot_d
        stay consistent. Velocities are scaled into the URDF velocity limits and
        positions clipped to the joint limits; ``limited`` reports it.
        """
        q = ref.q + ref.v * dt + 0.5 * ref.a * dt * dt
        v = ref.v + ref.a * dt
        limited = False
        ratio = float(np.max(np.abs(v) / self._v_max))
        if ratio > 1.0:
            v = v / ratio
            limited = True
        clipped = np.clip(q, self._q_low, self._q_high)
        if np.any(clipped != q):
            v = np.where(clipped != q, 0.0, v)
            q = clipped
            limited = True
        return self.evaluate(q, v, x, x_dot, x_ddot, limited)

    def advance(self, ref: JointReference, start: Sample, end: Sample, dt: float,
                max_step: float) -> JointReference:
        """Advance ``ref`` over a gap of ``dt`` [s] from sample ``start`` to ``end``.

        A gap longer than ``max_step`` [s] is integrated in equal sub-steps against
        samples interpolated linearly between the two: holding ``end`` over the whole gap
        would feed a time-shifted task error into q_ddot_d. Each sample is
        (x [m], x_dot [m/s], x_ddot [m/s^2]); the last sub-step uses ``end`` exactly.
        """
        steps = max(1, math.ceil(dt / max_step - 1e-9))
        for j in range(1, steps + 1):
            w = j / steps
            x, x_dot, x_ddot = (a + w * (b - a) for a, b in zip(start, end, strict=True))
            ref = self.step(ref, x, x_dot, x_ddot, dt / steps)
        return ref
