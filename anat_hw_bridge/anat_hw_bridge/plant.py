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

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        require_positive('max_step', self.max_step)
        require_positive('mass_scale', self.mass_scale)
        require_positive('friction_scale', self.friction_scale, allow_zero=True)
        require_positive('position_noise', self.position_noise, allow_zero=True)
        require_positive('velocity_noise', self.velocity_noise, allow_zero=True)
        if self.encoder_resolution is not None:
            for i, r in enumerate(self.encoder_resolution):
                require_positive(f'encoder_resolution[{i}]', r)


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
        self._q_low_list, self._q_high_list = self.q_low.tolist(), self.q_high.tolist()
        self._Y = np.zeros((6, self.n))  # rows q, v, a1, a2, a3, a4 of a sub-step
        self._point = np.zeros((2, self.n))  # a stage's (q, v)
        # The tableau T(h) = T0 + h T1 + h^2 T2: stages 2, 3, 4, then the update.
        self._T0, self._T1, self._T2 = (np.zeros((4, 2, 6)) for _ in range(3))
        for k in range(4):
            self._T0[k] = [[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0]]
        self._T1[0, 0, 1] = self._T1[1, 0, 1] = 0.5  # q + h/2 v
        self._T1[2, 0, 1] = self._T1[3, 0, 1] = 1.0  # q + h v
        self._T1[0, 1, 2], self._T1[1, 1, 3], self._T1[2, 1, 4] = 0.5, 0.5, 1.0
        self._T1[3, 1, 2:6] = [1 / 6, 2 / 6, 2 / 6, 1 / 6]
        self._T2[1, 0, 2], self._T2[2, 0, 3] = 0.25, 0.5
        self._T2[3, 0, 2:5] = 1 / 6
        self._T = np.zeros((4, 2, 6))
        self._stages = (self._T[0], self._T[1], self._T[2], self._T[3])
        self._tableau_h = math.nan

    def saturate(self, tau: object) -> np.ndarray:
        """Return ``tau`` checked finite and clamped to the effort limits [N, N.m]."""
        if not (type(tau) is np.ndarray and tau.dtype is _F8 and tau.shape == self._shape
                and math.isfinite(tau.dot(self._zero))):  # NaN * 0, inf * 0: NaN
            tau = finite_array('tau', tau, self.n)
        return np.minimum(np.maximum(tau, self._effort_low), self.effort_limit)

    def step(self, state: PlantState, tau: object, dt: float) -> PlantState:
        """Advance ``state`` by ``dt`` [s] under the held effort ``tau``.

        Classical RK4 on each sub-step of length h. For q_ddot = a(q, q_dot) every stage
        point and the update are linear in (q, q_dot, a1, a2, a3, a4), the rows of one
        buffer Y, so each stage's (q, q_dot) is one small product with Y:

            stage 2: (q + h/2 q_dot,            q_dot + h/2 a1)
            stage 3: (q + h/2 q_dot + h^2/4 a1, q_dot + h/2 a2)
            stage 4: (q + h q_dot + h^2/2 a2,   q_dot + h a3)
            update:  (q + h q_dot + h^2/6 (a1 + a2 + a3),  q_dot + h/6 (a1 + 2 a2 + 2 a3 + a4))
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt = {dt} must be finite and > 0')
        tau = self.saturate(tau)
        steps = max(1, math.ceil(dt / self.config.max_step - 1e-9))
        *stages, update = self._tableau(dt / steps)
        Y, point = self._Y, self._point
        q_s, v_s = point  # views: a stage's (q, v)
        c2, c3, c4 = stages
        aba, model, data, friction = pin.aba, self.model, self.data, self.friction
        hard_stops = self.config.hard_stops
        q, v = state.q, state.v
        for _ in range(steps):
            Y[0], Y[1] = q, v
            Y[2] = aba(model, data, q, v, tau - friction * v)
            np.dot(c2, Y, out=point)
            Y[3] = aba(model, data, q_s, v_s, tau - friction * v_s)
            np.dot(c3, Y, out=point)
            Y[4] = aba(model, data, q_s, v_s, tau - friction * v_s)
            np.dot(c4, Y, out=point)
            Y[5] = aba(model, data, q_s, v_s, tau - friction * v_s)
            q, v = np.dot(update, Y)  # a new array: its rows are the new state
            if hard_stops and not self._within(q):
                q, v = self._hard_stop(q, v)
        return PlantState(q, v)

    def _tableau(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stage 2, 3, 4 and update coefficients of :meth:`step` for sub-step ``h`` [s].

        Each is a 2 x 6 matrix over the rows (q, v, a1..a4), a polynomial in h; the last
        h is kept (lockstep and the offline loop use one h; real time a new one a tick).
        """
        if h != self._tableau_h:
            T = self._T
            np.multiply(self._T1, h, out=T)
            T += self._T0
            T += (h * h) * self._T2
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
