"""The microcontroller core (anat_hw_bridge.mcu): handshake, commands, watchdog, e-stop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_description.errors import ConfigError
from anat_description.model import load_model
from anat_hw_bridge import protocol as p
from anat_hw_bridge.mcu import Mcu, McuConfig
from anat_hw_bridge.plant import Plant, PlantState

ANAT = load_model()


def mcu(ideal: bool = True, **config) -> Mcu:
    """An MCU with the default robot at mid-range, at rest."""
    q0 = ANAT.neutral()
    return Mcu(ANAT, Plant(ANAT.model), PlantState(q0, np.zeros(ANAT.nq)),
               McuConfig(**config), ideal=ideal, rng=np.random.default_rng(1))


def frames(mcu_: Mcu, data: bytes) -> list[tuple[p.Message, int]]:
    """What the MCU answers to ``data``, decoded as the host would."""
    decoder = p.FrameDecoder(ANAT.nq)
    return decoder.feed(b''.join(mcu_.receive(data)))


def handshake(mcu_: Mcu) -> p.Ident:
    """HELLO -> the IDENT it answers."""
    (ident, _), = frames(mcu_, p.encode(p.Hello(), 0))
    assert isinstance(ident, p.Ident)
    return ident


def command(mcu_: Mcu, tau: np.ndarray, flags: int = p.ENABLE, seq: int = 1) -> None:
    """Send a COMMAND of ``tau`` [N, N.m] in the MCU's fixed point."""
    lsb = mcu_.torque_lsb
    mcu_.receive(p.encode(p.Command(flags, tuple(int(round(t)) for t in tau / lsb)), seq))


def states(mcu_: Mcu, ticks: int) -> list[p.Message]:
    """Run ``ticks`` control ticks; the frames they send, decoded."""
    decoder = p.FrameDecoder(ANAT.nq)
    out = []
    for _ in range(ticks):
        out += [m for m, _ in decoder.feed(b''.join(mcu_.tick()))]
    return out


def gravity(q: np.ndarray) -> np.ndarray:
    """The model's gravity torque at ``q`` [N, N.m]."""
    return pin.computeGeneralizedGravity(ANAT.model, ANAT.model.createData(), q).copy()


def test_handshake_announces_the_robot_and_refuses_what_it_must():
    """IDENT describes the robot; a wrong version, an early command, a bad CRC: NAKs."""
    m = mcu()
    # Before the handshake: NAK 5 (and nothing is applied).
    (nak, _), = frames(m, p.encode(p.Command(p.ENABLE, (0,) * 5), 3))
    assert nak == p.Nak(p.NAK_NOT_READY, 3, p.COMMAND)
    (nak, _), = frames(m, p.encode(p.Hello(version=2), 0))
    assert nak == p.Nak(p.NAK_VERSION, 0, p.HELLO)
    ident = handshake(m)
    assert ident.version == p.PROTOCOL_VERSION and ident.period_us == 1000
    assert len(ident.joints) == 5
    assert ident.joints[0].prismatic and not any(j.prismatic for j in ident.joints[1:])
    assert ident.joints[1].counts_per_unit == 409600  # 4096 x 100 per revolution
    assert ident.joints[0].counts_per_unit == 409600  # 4096 per 10 mm lead
    # A corrupted frame: NAK with the CRC reason.
    frame = bytearray(p.encode(p.Command(p.ENABLE, (0,) * 5), 4))
    frame[3] ^= 0x40
    (nak, _), = frames(m, bytes(frame))
    assert isinstance(nak, p.Nak) and nak.reason == p.NAK_CRC


def test_the_drive_holds_the_robot_before_any_command():
    """Power-up: no command yet; the hold (gravity table + PD) keeps joint 1 within 1 mm."""
    m = mcu()
    handshake(m)
    q0 = m.state.q.copy()
    out = states(m, 1000)
    assert all(isinstance(s, p.State) for s in out) and len(out) == 1000
    assert not out[-1].status & p.ST_ENABLED
    assert abs(m.state.q[0] - q0[0]) < 1e-3


def test_ideal_chain_applies_the_commanded_torque_exactly():
    """Ideal: one tick is one plant step with the wire's fixed-point torque."""
    m = mcu(ideal=True)
    handshake(m)
    tau = gravity(m.state.q) + np.array([1.0, 0.2, -0.1, 0.05, 0.0])
    command(m, tau)
    before = m.state
    (state,) = states(m, 1)
    wire_tau = np.round(tau / m.torque_lsb) * m.torque_lsb
    expected = Plant(ANAT.model).step(before, wire_tau, 1e-3)
    np.testing.assert_array_equal(m.state.q, expected.q)
    assert state.status & p.ST_ENABLED and state.command_seq == 1 and state.tick == 1
    counts = np.array([j.count for j in state.joints])
    np.testing.assert_array_equal(counts, m.actuator.counts(expected.q))
    # Current: the torque through k_t and the gear, in 1 mA LSBs.
    current = np.array([j.current for j in state.joints]) * 1e-3
    np.testing.assert_allclose(current * m.actuator.k_t * m.actuator.gear, wire_tau,
                               atol=1e-3 * 0.05 * m.actuator.gear.max())


def test_realistic_velocity_is_the_count_difference_over_the_period():
    """Realistic chain: the reported velocity is the count difference over one period."""
    m = mcu(ideal=False)
    handshake(m)
    command(m, gravity(m.state.q) + np.array([20.0, 0, 0, 0, 0]))
    out = states(m, 20)
    last, previous = out[-1], out[-2]
    for j, (a, b) in enumerate(zip(last.joints, previous.joints, strict=True)):
        rate = (a.count - b.count) / 1e-3
        assert abs(a.velocity * m.config.velocity_lsb - rate) <= m.config.velocity_lsb, j
    assert last.joints[0].velocity > 0  # it rises


@pytest.mark.parametrize('reaction', ['hold', 'zero'])
def test_watchdog_takes_the_command_loss_reaction_within_its_timeout(reaction):
    """Commands at gravity for 0.1 s, then silence: 50 ms later the reaction acts."""
    m = mcu(ideal=reaction == 'zero', on_command_loss=reaction, command_timeout=0.05)
    handshake(m)
    for k in range(100):
        command(m, gravity(m.state.q), seq=k)
        states(m, 1)
    out = states(m, 49)  # 49 ms without a command: still enabled
    assert len(out) == 49 and all(s.status & p.ST_ENABLED for s in out)
    q_loss = m.state.q.copy()
    out = states(m, 1000)
    faults = [s for s in out if isinstance(s, p.Fault)]
    assert faults == [p.Fault(p.FAULT_WATCHDOG, 0xFF, 0)]
    assert isinstance(out[0], p.Fault)  # at 50 ms, the timeout
    last = [s for s in out if isinstance(s, p.State)][-1]
    assert last.status & p.ST_WATCHDOG and not last.status & p.ST_ENABLED
    if reaction == 'hold':
        assert abs(m.state.q[0] - q_loss[0]) < 1e-3
    else:
        assert q_loss[0] - m.state.q[0] > 0.02  # it falls: why 'hold' is the default
        assert not m.tau_applied.any() and not any(j.current for j in last.joints)
    # A valid command with ENABLE releases it.
    command(m, gravity(m.state.q), seq=7)
    (state,) = states(m, 1)
    assert state.status & p.ST_ENABLED and not state.status & p.ST_WATCHDOG


def test_estop_latches_until_reset():
    """ESTOP latches the hold; ENABLE does not release it, RESET does."""
    m = mcu()
    handshake(m)
    command(m, gravity(m.state.q), flags=p.ENABLE | p.ESTOP)
    (state,) = states(m, 1)
    assert state.status & p.ST_ESTOP and not state.status & p.ST_ENABLED
    command(m, gravity(m.state.q) + 5.0, seq=2)  # ENABLE alone does not release it
    (state,) = states(m, 1)
    assert state.status & p.ST_ESTOP and not state.status & p.ST_ENABLED
    q = m.state.q.copy()
    states(m, 500)
    assert abs(m.state.q[0] - q[0]) < 1e-3  # held, against gravity
    m.receive(p.encode(p.Reset(p.RESET_ESTOP), 3))
    command(m, gravity(m.state.q), seq=4)
    (state,) = states(m, 1)
    assert state.status & p.ST_ENABLED and not state.status & p.ST_ESTOP


def test_config_is_checked():
    """Watchdog shorter than two periods, unknown reaction, period too short: refused."""
    with pytest.raises(ConfigError, match='command_timeout'):
        McuConfig(period_us=1000, command_timeout=0.001)
    with pytest.raises(ConfigError, match='on_command_loss'):
        McuConfig(on_command_loss='coast')
    with pytest.raises(ConfigError, match='period_us'):
        McuConfig(period_us=50)


def test_the_emulators_options_default_to_the_firmwares_settings():
    """anat_mcu_emulator's tick, watchdog and reaction default to McuConfig's, one place."""
    from anat_hw_bridge.mcu_emulator import options_parser

    options, firmware = options_parser().parse_args([]), McuConfig()
    assert (options.period_us, options.command_timeout, options.on_command_loss) == (
        firmware.period_us, firmware.command_timeout, firmware.on_command_loss)


def test_the_drives_hold_runs_at_1khz_within_a_slow_tick():
    """An MCU ticking every 10 ms holds a moving robot: its PD runs every 1 ms inside.

    Sampled once a tick, the default hold would throw the ideal chain's light modules to
    27 rad/s within 2 s; run at the drive's own 1 kHz it stops them below 0.2 rad/s and
    within 1 mm / 1 mrad of where it engaged.
    """
    m = mcu(ideal=True, period_us=10_000, command_timeout=0.05)
    q0 = np.array([0.218, 1.473, -0.554, -1.326, -0.991])
    m.state = PlantState(q0.copy(), np.array([0.0, 0.1, 0.1, 0.05, 0.0]))
    m.count = m.actuator.counts(m.state.q)
    peak = 0.0
    for _ in range(200):
        m.tick()
        peak = max(peak, float(np.abs(m.state.v).max()))
    assert m.holding and peak < 0.2, peak
    assert np.abs(m.state.q - q0).max() < 1e-3
