"""The simulated ANAT: forward dynamics of eq. (1) with actuator and sensor effects.

B(q) q_ddot + C(q, q_dot) + F q_dot + G(q) = tau is integrated with Pinocchio's ABA and
classical RK4 on sub-steps no longer than ``max_step``; the torque is held over a call
(zero-order hold, as a PWM stage holds its duty cycle). Efforts saturate at the URDF
limits, joint limits act as inelastic hard stops, and the plant may differ from the
controller's model (mass/inertia and friction scales). Measurements add encoder
quantization and Gaussian noise. Pure: the state is an argument, no clock inside, so the
mock plant node, an emulated microcontroller or a test can drive the same core.
"""

from __future__ import annotations

import math
import operator
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError
from anat_description.validation import finite_array, require_positive

_F8 = np.dtype(np.float64)


@dataclass(frozen=True)
class PlantConfig:
    """Integration, mismatch and sensor settings of the simulated robot."""

    max_step: float = 0.0005  # [s] longest RK4 sub-step
    mass_scale: float = 1.0  # plant masses and inertias = model's x this
    friction_scale: float = 1.0  # plant viscous friction = model's F x this
    hard_stops: bool = True  # joint position limits stop the joint (inelastic)
    encoder_resolution: tuple[float, ...] | None = None  # [m or rad per count], per joint
    position_noise: float = 0.0  # [m or rad] std of the position measurement noise
    velocity_noise: float = 0.0  # [m/s or rad/s] std of the velocity measurement noise
    command_delay: int = 0  # [periods] a command acts this many steps after its own

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        require_positive('max_step', self.max_step)
        if not 0 <= self.command_delay <= 100:
            raise ConfigError(f'command_delay = {self.command_delay} must be an integer '
                              'number of periods in [0, 100]')
        require_positive('mass_scale', self.mass_scale)
        require_positive('friction_scale', self.friction_scale, allow_zero=True)
        require_positive('position_noise', self.position_noise, allow_zero=True)
        require_positive('velocity_noise', self.velocity_noise, allow_zero=True)
        if self.encoder_resolution is not None:
            for i, r in enumerate(self.encoder_resolution):
                require_positive(f'encoder_resolution[{i}]', r)


class CommandDelay:
    """A transport delay of ``periods`` steps between a command and the torque it sets.

    ``delayed(tau)`` takes the newest command and returns the one ``periods`` steps older,
    to apply over the coming step; until that many have come, the first one (as if the
    drive had held it since). ``periods`` = 0 passes each command through.
    """

    def __init__(self, periods: int) -> None:
        """An empty line of ``periods`` steps."""
        self.periods = periods
        self._line: deque[np.ndarray] = deque()

    def delayed(self, tau: np.ndarray) -> np.ndarray:
        """Push ``tau`` [N, N.m]; the command to apply now."""
        if self.periods == 0:
            return tau
        if not self._line:
            self._line.extend(tau.copy() for _ in range(self.periods))
        self._line.append(tau.copy())
        return self._line.popleft()


class PlantState(NamedTuple):
    """True joint positions q [m, rad] and velocities v [m/s, rad/s].

    Immutable (a tuple, built every step, where a frozen dataclass costs three times
    as much).
    """

    q: np.ndarray
    v: np.ndarray


def scaled_model(model: pin.Model, mass_scale: float) -> pin.Model:
    """Return a copy of ``model`` whose link masses and inertias are multiplied."""
    out = model.copy()
    for i in range(1, out.njoints):
        inertia = out.inertias[i]
        out.inertias[i] = pin.Inertia(inertia.mass * mass_scale, inertia.lever.copy(),
                                      inertia.inertia * mass_scale)
    return out


class Plant:
    """Integrate the ANAT's dynamics; holds the model and buffers, never the state."""

    def __init__(self, model: pin.Model, config: PlantConfig | None = None) -> None:
        """Build the plant model (with mismatch) from the controller's ``model``."""
        self.config = config if config is not None else PlantConfig()
        self.model = scaled_model(model, self.config.mass_scale)
        self.data = self.model.createData()
        self.n = int(self.model.nv)
        self.friction = np.asarray(model.damping, dtype=float) * self.config.friction_scale
        self.effort_limit = np.asarray(model.effortLimit, dtype=float)
        self.q_low = np.asarray(model.lowerPositionLimit, dtype=float)
        self.q_high = np.asarray(model.upperPositionLimit, dtype=float)
        res = self.config.encoder_resolution
        if res is not None and len(res) != self.n:
            raise ConfigError(f'encoder_resolution has {len(res)} values, expected {self.n}')
        self.resolution = None if res is None else np.asarray(res, dtype=float)
        self._shape = (self.n,)
        self._zero = np.zeros(self.n)
        self._effort_low = -self.effort_limit
        self._effort_low_list = self._effort_low.tolist()
        self._effort_high_list = self.effort_limit.tolist()
        self._q_low_list, self._q_high_list = self.q_low.tolist(), self.q_high.tolist()
        n = self.n
        # Two buffers Y (swapped each sub-step) with the rows q, v, a1, a2, a3, a4, tau,
        # each with its flat view and the flat view of its rows q, v.
        self._buffers = tuple((Y, Y.reshape(-1), Y[:2].reshape(-1))
                              for Y in (np.zeros((7, n)), np.zeros((7, n))))
        self._point = np.zeros(3 * n)  # a stage's q_s | v_s | tau - F v_s
        q, v, a1, a2, a3, a4, tau = np.eye(7)  # weights of one row of Y
        zero = np.zeros(7)
        eye, minus_f = np.eye(n), -np.diag(self.friction)

        def over_y(*weights: np.ndarray) -> np.ndarray:
            """The map from flat Y to stacked vectors, one a weight over the rows of Y."""
            return np.vstack([np.kron(w, eye) for w in weights])

        def stage(q_w: np.ndarray, v_w: np.ndarray, tau_w: np.ndarray) -> np.ndarray:
            """(3n x 7n): flat Y -> (q_s, v_s, tau - F v_s) for the weights of q_s, v_s, tau."""
            return np.vstack([over_y(q_w, v_w), np.kron(tau_w, eye) + np.kron(v_w, minus_f)])

        # The stage points 1: (q, v); 2: (q + h/2 v, v + h/2 a1);
        # 3: (q + h/2 v + h^2/4 a1, v + h/2 a2); 4: (q + h v + h^2/2 a2, v + h a3).
        # W0, W1, W2: per stage, the h^0, h^1, h^2 weights of (q_s, v_s, tau).
        W0 = [(q, v, tau)] * 4
        W1 = [(zero, zero, zero), (v / 2, a1 / 2, zero), (v / 2, a2 / 2, zero), (v, a3, zero)]
        W2 = [(zero, zero, zero), (zero, zero, zero), (a1 / 4, zero, zero), (a2 / 2, zero, zero)]
        S0, S1, S2 = (np.array([stage(*w) for w in W]) for W in (W0, W1, W2))
        # The update: (q + h v + h^2/6 (a1 + a2 + a3), v + h/6 (a1 + 2 a2 + 2 a3 + a4)).
        U0, U1, U2 = over_y(q, v), over_y(v, (a1 + 2 * a2 + 2 * a3 + a4) / 6), over_y(
            (a1 + a2 + a3) / 6, zero)
        # All five maps live in one flat buffer; a new h rewrites only the entries that
        # depend on it: T = T0 + h T1 + h^2 T2 there.
        T0, T1, T2 = (np.concatenate([S.ravel(), U.ravel()]) for S, U in
                      ((S0, U0), (S1, U1), (S2, U2)))
        self._table = T0.copy()
        self._h_index = np.flatnonzero((T1 != 0.0) | (T2 != 0.0))
        self._h_terms = tuple(T[self._h_index] for T in (T0, T1, T2))
        S = self._table[:S0.size].reshape(S0.shape)
        self._stages = (S[0], S[1], S[2], S[3], self._table[S0.size:].reshape(U0.shape))
        self._tableau_h = math.nan

    def saturate(self, tau: object) -> np.ndarray:
        """Return ``tau`` checked finite and clamped to the effort limits [N, N.m] (a copy)."""
        clamped = self._clamped(tau)
        return clamped.copy() if clamped is tau else clamped

    def _clamped(self, tau: object) -> np.ndarray:
        """:meth:`saturate`, but ``tau`` itself when it is a float vector within the limits.

        The float comparisons are false for NaN, so a non-finite value takes the checked
        path, which raises ConfigError.
        """
        if type(tau) is np.ndarray and tau.dtype is _F8 and tau.shape == self._shape:
            values = tau.tolist()
            if (all(map(operator.le, self._effort_low_list, values))
                    and all(map(operator.le, values, self._effort_high_list))):
                return tau
        tau = finite_array('tau', tau, self.n)
        return np.minimum(np.maximum(tau, self._effort_low), self.effort_limit)

    def step(self, state: PlantState, tau: object, dt: float) -> PlantState:
        """Advance ``state`` by ``dt`` [s] under the held effort ``tau``.

        Classical RK4 on each sub-step of length h. For q_ddot = a(q, q_dot) every stage
        point and the update are linear in (q, q_dot, a1, a2, a3, a4, tau), the rows of a
        buffer Y, and so is the stage's torque tau - F q_dot_s; each stage is then one
        matrix-vector product with Y and one ABA:

            stage 2: (q + h/2 q_dot,            q_dot + h/2 a1)
            stage 3: (q + h/2 q_dot + h^2/4 a1, q_dot + h/2 a2)
            stage 4: (q + h q_dot + h^2/2 a2,   q_dot + h a3)
            update:  (q + h q_dot + h^2/6 (a1 + a2 + a3),  q_dot + h/6 (a1 + 2 a2 + 2 a3 + a4))
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt = {dt} must be finite and > 0')
        tau = self._clamped(tau)
        steps = max(1, math.ceil(dt / self.config.max_step - 1e-9))
        c1, c2, c3, c4, update = self._tableau(dt / steps)
        point, n = self._point, self.n
        q_s, v_s, u_s = point[:n], point[n:2 * n], point[2 * n:]
        aba, model, data, dot = pin.aba, self.model, self.data, np.dot
        hard_stops = self.config.hard_stops
        current, following = self._buffers
        current[0][0], current[0][1], current[0][6] = state.q, state.v, tau
        following[0][6] = tau
        for _ in range(steps):
            Y, flat, _ = current
            Y_next, _, head_next = following
            dot(c1, flat, out=point)
            Y[2] = aba(model, data, q_s, v_s, u_s)
            dot(c2, flat, out=point)
            Y[3] = aba(model, data, q_s, v_s, u_s)
            dot(c3, flat, out=point)
            Y[4] = aba(model, data, q_s, v_s, u_s)
            dot(c4, flat, out=point)
            Y[5] = aba(model, data, q_s, v_s, u_s)
            dot(update, flat, out=head_next)  # the new q, v
            if hard_stops and not self._within(Y_next[0]):
                Y_next[0], Y_next[1] = self._hard_stop(Y_next[0], Y_next[1])
            current, following = following, current
        q, v = current[0][:2].copy()
        return PlantState(q, v)

    def _tableau(self, h: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stage 1-4 (3n x 7n) and update (2n x 7n) maps of :meth:`step` for ``h``.

        Polynomials in the sub-step h [s]; the last h is kept (lockstep and the offline
        loop use one h; real time a new one a tick).
        """
        if h != self._tableau_h:
            t0, t1, t2 = self._h_terms
            self._table[self._h_index] = t0 + h * t1 + (h * h) * t2
            self._tableau_h = h
        return self._stages

    def _within(self, q: np.ndarray) -> bool:
        """Whether q is inside its limits (compared as floats: cheaper than a reduction)."""
        values = q.tolist()
        return (all(map(operator.le, self._q_low_list, values))
                and all(map(operator.le, values, self._q_high_list)))

    def _hard_stop(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clamp q to the limits and kill the velocity into a stop (inelastic impact)."""
        low, high = q < self.q_low, q > self.q_high
        v = v.copy()
        v[low] = np.maximum(v[low], 0.0)
        v[high] = np.minimum(v[high], 0.0)
        return np.clip(q, self.q_low, self.q_high), v

    def measure(self, state: PlantState, rng: np.random.Generator | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Return what the encoders report: quantized, noisy q and v."""
        q, v = state.q.copy(), state.v.copy()
        cfg = self.config
        if rng is not None and cfg.position_noise > 0.0:
            q = q + rng.normal(0.0, cfg.position_noise, self.n)
        if rng is not None and cfg.velocity_noise > 0.0:
            v = v + rng.normal(0.0, cfg.velocity_noise, self.n)
        if self.resolution is not None:
            q = np.round(q / self.resolution) * self.resolution
        return q, v

    def energy(self, state: PlantState) -> float:
        """Kinetic plus potential energy [J] of ``state`` (gravity potential, zero at z=0)."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, state.q, state.v)
        potential = pin.computePotentialEnergy(self.model, self.data, state.q)
        return float(kinetic + potential)
