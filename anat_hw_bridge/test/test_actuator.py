"""The emulated actuator chain: torque -> PWM -> H-bridge and motor -> torque, and sensors."""

from __future__ import annotations

import numpy as np
import pytest

from anat_description.errors import ConfigError
from anat_hw_bridge.actuator import CARRIAGE, MODULE, Actuator, MotorDrive, anat_drives


@pytest.fixture()
def chain(anat):
    """The chain of the 5-joint ANAT: the carriage, then four modules."""
    return Actuator(anat_drives(anat.prismatic()))


def test_the_ideal_chain_is_exact(anat):
    """With ``ideal`` the torque applied is the torque commanded, bit for bit."""
    ideal = Actuator(anat_drives(anat.prismatic()), ideal=True)
    tau = np.array([63.0, 1.5, -0.7, 0.2, 0.05])
    torque, _ = ideal.torque(tau, np.array([0.3, 1.9, -2.0, 0.5, 0.0]))
    assert np.array_equal(torque, tau)


def test_the_bridge_regulates_the_commanded_current_to_a_pwm_step(chain):
    """At rest and at speed, the torque is the command to half a PWM step's worth.

    The current-regulating bridge takes up the back-EMF: the velocity does not enter.
    """
    tau = np.array([63.0, 10.0, -5.0, 2.0, 1.0])
    step = chain.current_limit / chain.levels * chain.k_t * chain.gear
    for v in (np.zeros(5), np.array([0.3, 1.5, -1.5, 1.0, -1.0])):
        torque, current = chain.torque(tau, v)
        assert np.all(np.abs(torque - tau) <= 0.5 * step + 1e-12), (v, torque - tau)
        np.testing.assert_allclose(current, torque / (chain.k_t * chain.gear))
    # A module's step: 10 A / 4000 through 5 N.m/A, 12.5 mN.m.
    assert step[1] == pytest.approx(0.0125)


def test_the_supply_and_the_current_limit_bound_the_torque(chain):
    """Full effort at full speed: the supply cannot push the current against the back-EMF.

    250 N on the carriage at 0.5 m/s asks for 7.96 A, which needs 25 V of a 24 V supply:
    it gets (24 V - 15.7 V) / 1.2 ohm = 6.9 A, 217 N. A duty of 1 asks for the driver's
    10 A: 314 N at rest.
    """
    tau = np.array([250.0, 20.0, 15.0, 10.0, 5.0])
    fast = np.array([0.5, 0.0, 0.0, 0.0, 0.0])
    k = CARRIAGE.torque_constant * CARRIAGE.gear
    assert chain.duty(tau, fast)[0] == pytest.approx(round(250.0 / k / 10.0 * 4000) / 4000)
    torque, _ = chain.torque(tau, fast)
    assert torque[0] == pytest.approx(k * (24.0 - k * 0.5) / 1.2) and torque[0] < 250.0
    huge, _ = chain.torque(np.array([1000.0, 0.0, 0.0, 0.0, 0.0]), np.zeros(5))
    assert chain.duty(np.array([1000.0, 0, 0, 0, 0]), np.zeros(5))[0] == 1.0
    assert huge[0] == pytest.approx(10.0 * CARRIAGE.torque_constant * CARRIAGE.gear)


def test_sensors_quantize_as_their_resolution_says(chain, rng):
    """Encoder: 4096 counts per motor turn through the gear; ADC: 10 bits over +/- 10 A."""
    q = np.array([0.25, 1.0, -0.5, 0.0, 2.0 * np.pi / MODULE.gear / MODULE.encoder_counts])
    counts = chain.counts(q)
    assert counts[0] == round(0.25 * CARRIAGE.encoder_counts / 0.010)  # 102400
    assert counts[1] == round(4096 * 100 / (2 * np.pi))
    assert counts[4] == 1.0  # one count
    current = np.array([1.0, -2.0, 0.5, 0.0, 9.99])
    exact = chain.current_reading(current, None)
    np.testing.assert_allclose(exact * chain.current_lsb, current, atol=0.5 * 20 / 1024)
    noisy = np.array([chain.current_reading(current, rng) for _ in range(2000)])
    assert np.all(noisy <= 511) and np.all(noisy >= -512)
    std = noisy[:, 0].std() * chain.current_lsb[0]
    assert 0.01 < std < 0.04  # the 0.02 A noise, through 20 mA steps


def test_bad_drive_parameters_are_refused_by_name():
    """A non-positive resistance or a negative noise: ConfigError naming the field."""
    with pytest.raises(ConfigError, match='resistance'):
        MotorDrive(resistance=0.0)
    with pytest.raises(ConfigError, match='current_noise'):
        MotorDrive(current_noise=-1.0)
