"""The simulated plant: physics identities, limits, mismatch and sensors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_description.errors import ConfigError, InvalidInput
from anat_description.model import load_model
from anat_hw_bridge.plant import CommandDelay, Plant, PlantConfig, PlantState

G = 9.81  # [m/s^2]


def mid_state(anat, v=None) -> PlantState:
    """A bent posture in the middle of the stroke, with velocity ``v`` (default rest)."""
    q = anat.neutral() + np.array([0.0, 0.5, -0.6, 0.7, -0.5])
    return PlantState(q, np.zeros(anat.nq) if v is None else np.asarray(v, dtype=float))


def test_energy_conserved_without_torque_or_friction(anat):
    """With tau = 0 and F = 0, kinetic + potential energy drifts < 1e-11 relative (RK4)."""
    plant = Plant(anat.model, PlantConfig(friction_scale=0.0))
    state = mid_state(anat, [1.2, 0.8, -0.6, 0.9, -0.7])  # joint 1 thrown upwards
    e0 = plant.energy(state)
    kinetic0 = e0 - pin.computePotentialEnergy(plant.model, plant.data, state.q)
    drift = 0.0
    for _ in range(200):  # 0.2 s: joint 1 rises and stays inside its stroke
        state = plant.step(state, np.zeros(5), 1e-3)
        drift = max(drift, abs(plant.energy(state) - e0))
    assert drift < 1e-11 * kinetic0
    assert np.all(state.q < anat.model.upperPositionLimit)


def test_gravity_torque_holds_still(anat):
    """tau = G(q) keeps the robot at rest where it is."""
    plant = Plant(anat.model)
    state = start = mid_state(anat)
    tau = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), start.q)
    for _ in range(1000):
        state = plant.step(state, tau, 1e-3)
    np.testing.assert_allclose(state.q, start.q, atol=1e-12)
    np.testing.assert_allclose(state.v, 0.0, atol=1e-12)


def test_zero_torque_joint1_falls_with_g(anat):
    """tau = 0: joint 1 falls as q1(t) = q1(0) - g t^2 / 2; the planar joints stay."""
    plant = Plant(anat.model, PlantConfig(friction_scale=0.0))
    state = start = mid_state(anat)
    t = 0.2
    for _ in range(200):
        state = plant.step(state, np.zeros(5), 1e-3)
    assert state.q[0] == pytest.approx(start.q[0] - 0.5 * G * t * t, abs=1e-10)
    assert state.v[0] == pytest.approx(-G * t, abs=1e-10)
    np.testing.assert_allclose(state.q[1:], start.q[1:], atol=1e-12)


def test_friction_fall_matches_first_order_solution(anat):
    """With viscous friction F, joint 1's speed is -(m g / F)(1 - exp(-F t / m))."""
    plant = Plant(anat.model)
    state = mid_state(anat)
    mass = sum(inertia.mass for inertia in anat.model.inertias)
    friction = anat.model.damping[0]
    t = 0.2
    for _ in range(200):
        state = plant.step(state, np.zeros(5), 1e-3)
    terminal = mass * G / friction
    assert state.v[0] == pytest.approx(-terminal * (1 - np.exp(-friction * t / mass)),
                                       abs=1e-9)


def test_hard_stop_catches_the_fall(anat):
    """Falling onto the lower stroke limit, joint 1 stops there and stays at rest."""
    plant = Plant(anat.model)
    state = mid_state(anat)
    for _ in range(2000):
        state = plant.step(state, np.zeros(5), 1e-3)
    assert state.q[0] == anat.model.lowerPositionLimit[0]
    assert state.v[0] == 0.0


def textbook_rk4(plant: Plant, state: PlantState, tau: np.ndarray, dt: float) -> PlantState:
    """Classical RK4 written out: four ABA stages a sub-step, friction on each stage."""
    steps = max(1, int(np.ceil(dt / plant.config.max_step - 1e-9)))
    h, q, v = dt / steps, state.q.copy(), state.v.copy()
    tau = np.clip(tau, -plant.effort_limit, plant.effort_limit)

    def a(q_s, v_s):
        return pin.aba(plant.model, plant.data, q_s, v_s, tau - plant.friction * v_s)

    for _ in range(steps):
        k1q, k1v = v, a(q, v)
        k2q, k2v = v + h / 2 * k1v, a(q + h / 2 * k1q, v + h / 2 * k1v)
        k3q, k3v = v + h / 2 * k2v, a(q + h / 2 * k2q, v + h / 2 * k2v)
        k4q, k4v = v + h * k3v, a(q + h * k3q, v + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return PlantState(q, v)


@pytest.mark.parametrize('locked', [None, {}], ids=['5 joints', '7 joints'])
def test_step_is_classical_rk4(locked):
    """The stage maps of Plant.step give the textbook RK4, for any dt, in any order."""
    anat = load_model(locked=locked)
    plant = Plant(anat.model, PlantConfig(hard_stops=False))
    rng = np.random.default_rng(7)
    for dt in (1e-3, 0.9e-3, 4e-3, 1e-4, 1e-3):  # new sub-step lengths, then an old one
        q = anat.neutral() + 0.3 * rng.normal(size=anat.nq)
        v, tau = rng.normal(size=anat.nq), 10 * rng.normal(size=anat.nq)
        got = plant.step(PlantState(q, v), tau, dt)
        want = textbook_rk4(plant, PlantState(q, v), tau, dt)
        np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.v, want.v, rtol=0, atol=1e-10)
        assert not np.shares_memory(got.q, plant._buffers[0][0])  # the caller owns it


def test_saturate_returns_a_copy_within_the_limits(anat):
    """saturate never hands back the caller's array: the caller may change it later."""
    plant = Plant(anat.model)
    tau = np.ones(anat.nq)
    out = plant.saturate(tau)
    assert out is not tau and np.array_equal(out, tau)


def test_effort_saturates_at_urdf_limits(anat):
    """A torque beyond the limit acts exactly like the limit itself."""
    plant = Plant(anat.model)
    limit = anat.model.effortLimit
    a = plant.step(mid_state(anat), 1e6 * np.ones(5), 1e-3)
    b = plant.step(mid_state(anat), limit, 1e-3)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.v, b.v)


def test_mass_mismatch_scales_gravity(anat):
    """mass_scale = 1.2 makes the plant 20 % heavier than the controller's model."""
    plant = Plant(anat.model, PlantConfig(mass_scale=1.2))
    q = mid_state(anat).q
    nominal = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), q)
    heavy = pin.computeGeneralizedGravity(plant.model, plant.model.createData(), q)
    np.testing.assert_allclose(heavy, 1.2 * nominal)
    assert anat.model.inertias[1].mass == pytest.approx(2.5)  # the model is untouched


def test_encoder_quantizes_and_noise_is_seeded(anat):
    """Measured q is a whole number of counts; the noise repeats for the same seed."""
    resolution = (1e-5,) + (2 * np.pi / 4096,) * 4
    plant = Plant(anat.model, PlantConfig(encoder_resolution=resolution,
                                          position_noise=1e-4, velocity_noise=1e-3))
    state = mid_state(anat)
    q1, v1 = plant.measure(state, np.random.default_rng(7))
    q2, v2 = plant.measure(state, np.random.default_rng(7))
    counts = q1 / np.array(resolution)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(v1, v2)
    assert np.max(np.abs(q1 - state.q)) < 1e-3
    assert not np.array_equal(v1, state.v)


def test_bad_torque_and_config_refused(anat):
    """A NaN torque raises InvalidInput; a bad config names its field."""
    plant = Plant(anat.model)
    with pytest.raises(InvalidInput, match=r'tau has non-finite values at indices \[2\]'):
        plant.step(mid_state(anat), [0.0, 0.0, np.nan, 0.0, 0.0], 1e-3)
    with pytest.raises(ConfigError, match=r'mass_scale = 0.0 must be > 0'):
        PlantConfig(mass_scale=0.0)
    with pytest.raises(ConfigError, match=r'dt = -0.001 must be finite and > 0'):
        plant.step(mid_state(anat), np.zeros(5), -1e-3)


def test_command_delay_applies_each_command_the_given_periods_later():
    """command_delay = 2: each command two steps after its own, the first one before.

    The first command acts over the first three steps (as if the drive had held it
    since before); 0 passes each through; outside [0, 100] is refused.
    """
    line = CommandDelay(2)
    applied = [float(line.delayed(np.array([float(k)]))[0]) for k in range(5)]
    assert applied == [0.0, 0.0, 0.0, 1.0, 2.0]
    through = CommandDelay(0)
    tau = np.array([3.0])
    assert through.delayed(tau) is tau
    for bad in (-1, 101):
        with pytest.raises(ConfigError, match='command_delay'):
            PlantConfig(command_delay=bad)
