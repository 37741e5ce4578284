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
import operator
from dataclasses import dataclass
from typing import NamedTuple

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


class JointReference(NamedTuple):
    """One desired joint state: q_d [m, rad], q_dot_d [m/s, rad/s], q_ddot_d [m/s^2, rad/s^2].

    ``task_error`` [m] is |x - f(q_d)|, ``damped`` whether DLS was active and ``limited``
    whether the velocity or position limits clipped the reference. ``gram`` holds the six
    entries (00, 01, 02, 11, 12, 22) of A = J W^-1 J^T [m^2] at q_d, from which
    :attr:`sigma_min` is computed when asked. ``state`` is [q_d, q_dot_d, q_ddot_d]
    stacked, of which q, v and a are views (None when they were given apart). Immutable
    (a tuple: it is built every tick, where a frozen dataclass costs four times as much).
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    task_error: float
    damped: bool
    limited: bool
    gram: tuple[float, float, float, float, float, float]
    state: np.ndarray | None = None

    @property
    def sigma_min(self) -> float:
        """The smallest singular value [m] of the weighted Jacobian J W^-1/2 at q_d."""
        return math.sqrt(max(smallest_eigenvalue(*self.gram), 0.0))


@dataclass(frozen=True)
class _Inverse:
    pinv: np.ndarray  # (n, m) damped weighted generalized inverse
    null: np.ndarray  # (n, n) null-space projector I - J^+ J (undamped)
    sigma_min: float
    damped: bool


def smallest_eigenvalue(a00: float, a01: float, a02: float, a11: float, a12: float,
                        a22: float) -> float:
    """The smallest eigenvalue of the symmetric 3 x 3 matrix [[a00 a01 a02] [. a11 a12] [. . a22]].

    Closed form (the trigonometric solution of the characteristic cubic), in floats: a
    tenth of the cost of ``np.linalg.eigvalsh`` on a 3 x 3, to ~1e-15 x the largest one.
    """
    off = a01 * a01 + a02 * a02 + a12 * a12
    mean = (a00 + a11 + a22) / 3.0
    if off == 0.0:
        return min(a00, a11, a22)
    b00, b11, b22 = a00 - mean, a11 - mean, a22 - mean
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    det_b = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
             + a02 * (a01 * a12 - b11 * a02))
    r = min(1.0, max(-1.0, det_b / (2.0 * p * p * p)))
    return mean + 2.0 * p * math.cos(math.acos(r) / 3.0 + 2.0 * math.pi / 3.0)


def exceeds(a00: float, a01: float, a02: float, a11: float, a12: float, a22: float,
            bound: float) -> bool:
    """Whether every eigenvalue of the symmetric 3 x 3 matrix A is above ``bound``.

    A - bound I is positive definite iff its leading principal minors are (Sylvester).
    """
    b00, b11, b22 = a00 - bound, a11 - bound, a22 - bound
    minor2 = b00 * b11 - a01 * a01
    return (b00 > 0.0 and minor2 > 0.0 and b22 * minor2 - b00 * a12 * a12
            - a02 * (a02 * b11 - 2.0 * a01 * a12) > 0.0)


def solve_symmetric3(a00: float, a01: float, a02: float, a11: float, a12: float,
                     a22: float, b0: float, b1: float, b2: float
                     ) -> tuple[float, float, float]:
    """Solve A y = b for a symmetric positive definite 3 x 3 A, by its adjugate, in floats.

    Accurate to ~cond(A) x 1e-16; the CLIK calls it only with cond(A) bounded by its
    damping threshold (below it, the SVD path of :meth:`ClikIntegrator.inverse` is used).
    """
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    return ((c00 * b0 + c01 * b1 + c02 * b2) / det, (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det)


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
        self._w_inv = None if weights is None else 1.0 / w
        self._zero = np.zeros(n)
        # The bounds of [q; v]: the position limits, then -/+ the velocity limits.
        self._lower = self._q_low.tolist() + (-self._v_max).tolist()
        self._upper = self._q_high.tolist() + self._v_max.tolist()
        # [z; z - kd v] = self_motion @ [q; v] - offset, z the self-motion term.
        cfg = self.config
        eye = np.eye(n)
        self._self_motion = np.block([[cfg.null_posture * eye, cfg.null_damping * eye],
                                      [cfg.null_posture * eye,
                                       (cfg.null_damping - cfg.kd) * eye]])
        self._transitions: dict[float, np.ndarray] = {}
        self.q_posture = anat.neutral()

    @property
    def q_posture(self) -> np.ndarray:
        """The posture [m, rad] the self-motion is pulled to (set by :meth:`start`)."""
        return self._q_posture

    @q_posture.setter
    def q_posture(self, value: np.ndarray) -> None:
        self._q_posture = finite_array('q_posture', value, self.model.nq).copy()
        offset = self.config.null_posture * self._q_posture
        self._self_motion_offset = np.concatenate((offset, offset))

    def _transition(self, dt: float) -> np.ndarray:
        """Phi with [q; v](t + dt) = Phi [q; v; a](t), exact for a held a."""
        phi = self._transitions.get(dt)
        if phi is None:
            n = self.model.nq
            eye = np.eye(n)
            phi = np.block([[eye, dt * eye, (0.5 * dt * dt) * eye],
                            [np.zeros((n, n)), eye, dt * eye]])
            if len(self._transitions) > 64:  # a caller with ever-changing dt
                self._transitions.clear()
            self._transitions[dt] = phi
        return phi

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
        n = self.model.nq
        state = np.empty(3 * n)
        state[:n], state[n:2 * n] = q, v
        return self._evaluate(state, x, x_dot, x_ddot, limited)

    def _evaluate(self, state: np.ndarray, x: np.ndarray, x_dot: np.ndarray,
                  x_ddot: np.ndarray, limited: bool) -> JointReference:
        """:meth:`evaluate` on ``state`` = [q_d, q_dot_d, (out) q_ddot_d].

        Away from the singularity (sigma_min >= ``sigma_threshold``, no damping) J^+ is
        exact and N = I - J^+ J, so with A = J W^-1 J^T and z the self-motion term,

            q_ddot_d = J^+ task - N z = W^-1 J^T A^-1 (task + J z) - z,

        one 3 x 3 solve and no SVD; the task-space terms are a few floats. Below the
        threshold the damped inverse of :meth:`inverse` (an SVD) is used, as DLS needs.
        """
        cfg = self.config
        n = self.model.nq
        q, v, a = state[:n], state[n:2 * n], state[2 * n:]
        model, data, fid = self.model, self.data, self.anat.tool_frame_id
        pin.forwardKinematics(model, data, q, v, self._zero)
        p = pin.updateFramePlacement(model, data, fid).translation
        drift = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
        pin.computeJointJacobians(model, data)  # on the placements just computed
        J = pin.getFrameJacobian(model, data, fid, _LWA)[:3]
        JW = J if self._w_inv is None else J * self._w_inv  # J W^-1
        (a00, a01, a02), (_, a11, a12), (_, _, a22) = np.dot(JW, J.T).tolist()
        gram = (a00, a01, a02, a11, a12, a22)
        # z = k_null q_dot_d + k_posture (q_d - q_posture), stacked over z - kd q_dot_d.
        zz = self._self_motion.dot(state[:2 * n]) - self._self_motion_offset
        z = zz[:n]
        (j0, j1, j2) = J.dot(zz[n:]).tolist()
        (p0, p1, p2), (d0, d1, d2) = p.tolist(), drift.tolist()
        (x0, x1, x2), (xd0, xd1, xd2) = x.tolist(), x_dot.tolist()
        xa0, xa1, xa2 = x_ddot.tolist()
        e0, e1, e2 = x0 - p0, x1 - p1, x2 - p2
        task_error = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        kp, kd = cfg.kp, cfg.kd
        if exceeds(*gram, cfg.sigma_threshold ** 2):  # sigma_min > threshold: no DLS
            # task + J z = x_ddot + kd x_dot + kp e - J_dot q_dot_d + J (z - kd q_dot_d)
            y = solve_symmetric3(a00, a01, a02, a11, a12, a22,
                                 xa0 + kd * xd0 + kp * e0 - d0 + j0,
                                 xa1 + kd * xd1 + kp * e1 - d1 + j1,
                                 xa2 + kd * xd2 + kp * e2 - d2 + j2)
            np.subtract(JW.T.dot(y), z, out=a)
            return JointReference(q, v, a, task_error, False, limited, gram, state)
        inv = self.inverse(J)
        task = x_ddot + kd * (x_dot - J @ v) + kp * (x - p) - drift
        a[:] = inv.pinv @ task - inv.null @ z
        return JointReference(q, v, a, task_error, inv.damped, limited, gram, state)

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
        n = self.model.nq
        previous = ref.state if ref.state is not None else np.concatenate(ref[:3])
        state = np.empty(3 * n)
        qv = state[:2 * n]
        np.dot(self._transition(dt), previous, out=qv)
        limited = False
        # Compared as floats (a reduction over a small array costs more than this test).
        values = qv.tolist()
        if not (all(map(operator.le, self._lower, values))
                and all(map(operator.le, values, self._upper))):
            q, v = qv[:n], qv[n:]
            ratio = float(np.max(np.abs(v) / self._v_max))
            if ratio > 1.0:
                v /= ratio
                limited = True
            clipped = np.clip(q, self._q_low, self._q_high)
            if np.any(clipped != q):
                v[clipped != q] = 0.0
                q[:] = clipped
                limited = True
        return self._evaluate(state, x, x_dot, x_ddot, limited)

    def clipped(self, ref: JointReference) -> str:
        """Which joints of ``ref`` sit on a limit :meth:`step` clipped them to, for a person.

        A position at its URDF limit, or a velocity at its limit (the scaling puts the
        fastest joint exactly on it); '' when none does.
        """
        names = self.anat.joint_names
        at_position = (ref.q <= self._q_low) | (ref.q >= self._q_high)
        at_velocity = (np.abs(ref.v) >= self._v_max * (1.0 - 1e-9)) & ~at_position
        return ', '.join(
            [f'{names[i]} at its position limit {ref.q[i]:.4f}'
             for i in np.flatnonzero(at_position)]
            + [f'{names[i]} at its velocity limit {ref.v[i]:.3f}'
               for i in np.flatnonzero(at_velocity)])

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
