"""The actuator chain of the paper's set-up, one joint: torque command -> PWM -> motor -> torque.

Section IV of the paper: the microcontroller turns each torque into a PWM duty cycle for
an H-bridge, measures the actuator's current and counts the encoder. The paper gives no
numbers; every one below is an assumption (a 24 V supply, a small brushed DC motor, a
100:1 gear on the modules, a 10 mm lead screw on the carriage, a 1024-line encoder read
x4, a 10-bit ADC), kept here in one place for the emulated microcontroller.

The drive is a current-regulating H-bridge (as an LMD18245, or a DRV8874 in current
regulation): the microcontroller's PWM, RC-filtered, is the bridge's current reference,
and its chopper holds that current whatever the back-EMF, as long as the supply allows.
A voltage-mode bridge with the back-EMF compensated from the encoder cannot be a torque
source on these gears: the motor's electrical damping (k_t G)^2 / R is 21 N.m.s/rad on a
module, so one encoder count a millisecond of velocity error (15 mrad/s) is 0.3 N.m, 60
times what the lightest module needs; the C firmware under simavr, whose plant sees the
true velocity, tracked joints 3-5 0.25 rad off that way (the emulator had hidden it by
feeding the bridge the encoder's velocity).

The firmware's side (:meth:`Actuator.duty`): the commanded joint torque tau -> current
reference i = tau / (k_t G) -> duty i / i_max, clamped to [-1, 1] and quantized to the
timer's resolution (12 bits at 4 kHz). The drive's side (:meth:`Actuator.drive`): the
current is the reference, clamped to what the supply can push against the back-EMF,
|R i + k_e G q_dot| <= V_s (the electrical time constant L / R, well under a control
period, is neglected), and the joint torque is k_t G i. With ``ideal`` the chain is
exact: the torque applied is the torque commanded. Pure (no rclpy, no clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from anat_description.validation import require_positive


@dataclass(frozen=True)
class MotorDrive:
    """One joint's motor, gear, driver and sensors; units in the field comments.

    ``gear`` is motor radians per joint unit: the gear ratio of a revolute joint, or
    2 pi / lead [rad/m] of the carriage's lead screw.
    """

    supply_voltage: float = 24.0  # [V] V_s of the H-bridge
    resistance: float = 1.2  # [ohm] R of the winding
    torque_constant: float = 0.05  # [N.m/A] k_t, also the back-EMF constant k_e [V.s/rad]
    gear: float = 100.0  # [motor rad per joint rad, or per m]
    current_limit: float = 10.0  # [A] the driver's limit: a duty of 1 asks for it
    pwm_levels: int = 4000  # Timer1 TOP + 1: 4 kHz PWM from 16 MHz, 12 bits
    adc_bits: int = 10  # the current sensor's ADC
    current_noise: float = 0.02  # [A] standard deviation of the current reading
    encoder_counts: int = 4096  # counts per motor revolution (1024 lines, x4)

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        for name in ('supply_voltage', 'resistance', 'torque_constant', 'gear',
                     'current_limit', 'pwm_levels', 'adc_bits', 'encoder_counts'):
            require_positive(name, getattr(self, name))
        require_positive('current_noise', self.current_noise, allow_zero=True)

    @property
    def counts_per_unit(self) -> float:
        """Encoder counts per joint radian (or metre)."""
        return self.encoder_counts * self.gear / (2.0 * math.pi)

    @property
    def current_lsb(self) -> float:
        """[A] per ADC count over +/- the current limit."""
        return 2.0 * self.current_limit / (1 << self.adc_bits)


#: The carriage (joint 1): a 10 mm lead screw, so 250 N take 0.4 N.m and 8 A.
CARRIAGE = MotorDrive(gear=2.0 * math.pi / 0.010)
#: A module joint: a 100:1 gear, so 20 N.m take 0.2 N.m and 4 A at the motor.
MODULE = MotorDrive()


class Actuator:
    """The chain for n joints, vectorised; ``ideal`` makes it exact."""

    def __init__(self, drives: tuple[MotorDrive, ...], ideal: bool = False) -> None:
        """One MotorDrive per joint, joint 1 first."""
        self.drives, self.ideal = drives, ideal
        self.gear = np.array([d.gear for d in drives])
        self.k_t = np.array([d.torque_constant for d in drives])
        self.resistance = np.array([d.resistance for d in drives])
        self.supply = np.array([d.supply_voltage for d in drives])
        self.levels = np.array([d.pwm_levels for d in drives], dtype=float)
        self.current_limit = np.array([d.current_limit for d in drives])
        self.current_lsb = np.array([d.current_lsb for d in drives])
        self.noise = np.array([d.current_noise for d in drives])
        self.counts_per_unit = np.array([d.counts_per_unit for d in drives])

    def duty(self, tau: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The firmware: the duty cycle in [-1, 1] that asks the bridge for torque ``tau``.

        ``tau`` [N, N.m] per joint: the current reference tau / (k_t G) over the driver's
        current limit, quantized to 1 / pwm_levels. (``v`` [m/s, rad/s] is not needed: the
        bridge's chopper takes up the back-EMF.)
        """
        current = np.asarray(tau, dtype=float) / (self.k_t * self.gear)
        duty = np.clip(current / self.current_limit, -1.0, 1.0)
        return np.round(duty * self.levels) / self.levels

    def torque(self, tau: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The drive: (joint torque [N, N.m], motor current [A]) for command ``tau`` at ``v``."""
        if self.ideal:
            return np.array(tau, dtype=float), tau / (self.k_t * self.gear)
        return self.drive(self.duty(tau, v), v)

    def drive(self, duty: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The current-regulating H-bridge and the motor: (torque [N, N.m], current [A]).

        ``duty`` in [-1, 1] per joint (the microcontroller's PWM) sets the current
        reference, duty x the current limit; the bridge's chopper holds it while the
        supply allows, |R i + k_e G v| <= V_s, with ``v`` [m/s, rad/s] the joint's true
        velocity (its back-EMF).
        """
        reference = np.asarray(duty, dtype=float) * self.current_limit
        back_emf = self.k_t * self.gear * np.asarray(v, dtype=float)
        current = np.clip(reference, (-self.supply - back_emf) / self.resistance,
                          (self.supply - back_emf) / self.resistance)
        return self.k_t * self.gear * current, current

    def adc_counts(self, current: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """The current sensor's 10-bit ADC count: 2.5 V at 0 A, +/- the limit over 0..5 V.

        Silicon's conversion, floor(V 1024 / V_ref); with ``rng`` the reading's noise.
        """
        noisy = (current if rng is None
                 else current + rng.normal(0.0, 1.0, current.shape) * self.noise)
        full = np.array([1 << d.adc_bits for d in self.drives])
        return np.clip(np.floor(full / 2 + noisy / self.current_lsb), 0, full - 1).astype(int)

    def current_reading(self, current: np.ndarray, rng: np.random.Generator | None
                        ) -> np.ndarray:
        """The ADC's reading of ``current`` [A], in current LSBs (ideal: exact, no noise)."""
        if self.ideal or rng is None:
            return np.round(current / self.current_lsb)
        noisy = current + rng.normal(0.0, 1.0, current.shape) * self.noise
        full = (1 << (self.drives[0].adc_bits - 1)) - 1
        return np.clip(np.round(noisy / self.current_lsb), -full - 1, full)

    def counts(self, q: np.ndarray) -> np.ndarray:
        """The encoder counts of position ``q`` [m, rad] (the count at q = 0 is 0)."""
        return np.floor(q * self.counts_per_unit + 0.5)


def anat_drives(prismatic: np.ndarray) -> tuple[MotorDrive, ...]:
    """The assumed drive of each active joint: CARRIAGE for prismatic ones, else MODULE."""
    return tuple(CARRIAGE if p else MODULE for p in prismatic)
