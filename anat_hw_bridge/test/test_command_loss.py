"""The drive's command-loss reactions: a hold that carries joint 1, and zero that drops it."""

from __future__ import annotations

import numpy as np
import pytest

from anat_description.errors import ConfigError
from anat_description.hold import GravityHold, HoldConfig
from anat_description.model import load_model
from anat_hw_bridge.command_loss import check_reaction, hold_over
from anat_hw_bridge.plant import Plant, PlantConfig, PlantState

DT = 1e-3  # [s]


def moving_state(anat) -> PlantState:
    """A bent posture in mid-stroke, every joint moving (commands stop mid-lap)."""
    q = anat.neutral() + np.array([0.0, 0.5, -0.6, 0.7, -0.5, 0.0, 0.0][:anat.nq])
    v = np.array([0.05, 0.5, -0.5, 0.8, 1.0, 0.3, -0.3][:anat.nq])
    return PlantState(q, v)


def run(plant: Plant, state: PlantState, torque, seconds: float) -> list[PlantState]:
    """Step ``plant`` under ``torque(q, v)`` for ``seconds``; every state."""
    states = [state]
    for _ in range(round(seconds / DT)):
        state = plant.step(state, torque(state.q, state.v), DT)
        states.append(state)
    return states


@pytest.mark.parametrize('mass_scale', [1.0, 1.2])
@pytest.mark.parametrize('locked', [None, {}], ids=['5 joints', '7 joints'])
def test_hold_carries_joint1_and_comes_to_rest(mass_scale, locked):
    """From motion, the hold keeps joint 1 within 1 mm and stops every joint.

    The plant may be 20 % heavier than the drive's model: the PD takes up the rest.
    """
    anat = load_model(locked=locked)
    plant = Plant(anat.model, PlantConfig(mass_scale=mass_scale))
    hold = GravityHold(anat.model)
    start = moving_state(anat)
    hold.engage(start.q)
    states = run(plant, start, hold.torque, 3.0)
    sag = max(abs(s.q[0] - start.q[0]) for s in states)
    assert sag < 1e-3, sag
    assert np.abs(states[-1].v).max() < 1e-2  # at rest: the PD is stable at 1 ms
    assert np.abs(states[-1].q[1:] - start.q[1:]).max() < 0.1


def test_hold_feed_forward_is_gravity_unless_given():
    """Engaged without a torque, the feed-forward is the model's gravity (joint 1: ~63 N)."""
    anat = load_model()
    hold = GravityHold(anat.model)
    hold.engage(anat.neutral())
    assert hold.feed_forward[0] == pytest.approx(6.4 * 9.81, rel=1e-6)
    given = np.arange(anat.nq, dtype=float)
    hold.engage(anat.neutral(), given)
    np.testing.assert_array_equal(hold.feed_forward, given)
    assert np.all(np.abs(hold.torque(anat.neutral() - 1.0, np.full(anat.nq, 50.0)))
                  <= anat.model.effortLimit)


def test_zero_torque_lets_joint1_fall():
    """Why zero is not the default: joint 1 drops more than 50 mm within 0.2 s."""
    anat = load_model()
    plant = Plant(anat.model)
    start = moving_state(anat)
    states = run(plant, start, lambda q, v: np.zeros(anat.nq), 0.2)
    assert start.q[0] - states[-1].q[0] > 0.05


def test_bad_reaction_and_gains_are_refused():
    """An unknown reaction or a non-positive gain setting names itself."""
    assert check_reaction('hold') == 'hold'
    with pytest.raises(ConfigError, match='on_command_loss'):
        check_reaction('coast')
    with pytest.raises(ConfigError, match='hold_bandwidth'):
        HoldConfig(bandwidth=0.0)
    with pytest.raises(ConfigError, match='hold_damping_ratio'):
        HoldConfig(damping_ratio=-1.0)


def test_hold_over_a_stalled_tick_stays_stable():
    """A 0.5 s stall of the host's tick: the drive's PD still carries joint 1.

    Run once a millisecond over the gap it holds; the same PD held over each 100 ms
    would not.
    """
    anat = load_model()
    plant = Plant(anat.model)
    hold = GravityHold(anat.model)
    start = moving_state(anat)
    hold.engage(start.q)

    def measure(state):
        return state.q, state.v

    state, tau = hold_over(plant, hold, start, 500_000_000, 1_000_000, measure)
    assert abs(state.q[0] - start.q[0]) < 1e-3 and np.all(np.isfinite(tau))
    held = start
    for _ in range(5):  # five ticks of 100 ms each, the PD held over each
        held = plant.step(held, hold.torque(held.q, held.v), 0.1)
    assert abs(held.q[0] - start.q[0]) > 1e-2 or np.abs(held.v).max() > 1.0


def test_hold_at_a_slow_host_rate_runs_the_drive_at_its_own():
    """A plant ticking at 100 Hz: the drive's hold still samples its PD every 1 ms.

    At 10 ms a sample the default hold (50 rad/s) throws the light modules (27 rad/s
    within 2 s, seen as a test's robot thrown at 3 rad/s); at the drive's own 1 kHz it
    holds within 1 mm / 1 mrad, slower than 0.2 rad/s.
    """
    anat = load_model()
    plant = Plant(anat.model)
    hold = GravityHold(anat.model)
    q = np.array([0.218, 1.473, -0.554, -1.326, -0.991])
    state = PlantState(q.copy(), np.array([0.0, 0.1, 0.1, 0.05, 0.0]))
    hold.engage(q)
    peak = 0.0
    for _ in range(200):  # 2 s of 10 ms ticks
        state, tau = hold_over(plant, hold, state, 10_000_000, 10_000_000,
                               lambda s: (s.q, s.v))
        peak = max(peak, float(np.abs(state.v).max()))
    assert peak < 0.2 and np.abs(state.q - q).max() < 1e-3 and np.all(np.isfinite(tau))
