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
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError
from anat_description.validation import finite_array, require_positive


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


@dataclass(frozen=True)
class PlantState:
    """True joint positions q [m, rad] and velocities v [m/s, rad/s]."""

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

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations of eq. (1): ABA with tau minus the viscous friction F v."""
        return pin.aba(self.model, self.data, q, v, tau - self.friction * v).copy()

    def saturate(self, tau: object) -> np.ndarray:
        """Return ``tau`` checked finite and clamped to the effort limits [N, N.m]."""
        tau = finite_array('tau', tau, self.n)
        return np.clip(tau, -self.effort_limit, self.effort_limit)

    def step(self, state: PlantState, tau: object, dt: float) -> PlantState:
        """Advance ``state`` by ``dt`` [s] under the held effort ``tau``."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt = {dt} must be finite and > 0')
        tau = self.saturate(tau)
        steps = max(1, math.ceil(dt / self.config.max_step - 1e-9))
        h = dt / steps
        q, v = state.q.copy(), state.v.copy()
        for _ in range(steps):
            k1q, k1v = v, self.acceleration(q, v, tau)
            k2q, k2v = v + 0.5 * h * k1v, self.acceleration(q + 0.5 * h * k1q,
                                                            v + 0.5 * h * k1v, tau)
            k3q, k3v = v + 0.5 * h * k2v, self.acceleration(q + 0.5 * h * k2q,
                                                            v + 0.5 * h * k2v, tau)
            k4q, k4v = v + h * k3v, self.acceleration(q + h * k3q, v + h * k3v, tau)
            q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
            v = v + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            if self.config.hard_stops:
                q, v = self._hard_stop(q, v)
        return PlantState(q, v)

    def _hard_stop(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clamp q to the limits and kill the velocity into a stop (inelastic impact)."""
        low, high = q < self.q_low, q > self.q_high
        if not (low.any() or high.any()):
            return q, v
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
