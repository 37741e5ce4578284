"""The host's side of the link (anat_hw_bridge.link): calibration, handshake, conversions."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from anat_description.errors import ConfigError, ProtocolError
from anat_description.model import load_model
from anat_hw_bridge import protocol as p
from anat_hw_bridge.link import Calibration, JointCalibration, LinkCodec, RoundTrip, check_ident
from anat_hw_bridge.mcu import Mcu
from anat_hw_bridge.plant import Plant, PlantState

ANAT = load_model()


def robot(q: np.ndarray | None = None) -> tuple[Mcu, p.Ident]:
    """An ideal MCU with the robot at ``q`` (default mid-range) and its IDENT."""
    q = ANAT.neutral() if q is None else q
    m = Mcu(ANAT, Plant(ANAT.model), PlantState(q, np.zeros(ANAT.nq)), ideal=True)
    (ident, _), = p.FrameDecoder(None).feed(b''.join(m.receive(p.encode(p.Hello(), 0))))
    assert isinstance(ident, p.Ident)
    return m, ident


def test_state_frames_become_model_units_within_one_count():
    """STATE -> q, v within one count and one velocity LSB; effort = the ideal torque."""
    m, ident = robot()
    codec = LinkCodec(ident, Calibration.default(ANAT), ANAT)
    tau = np.array([70.0, 0.5, -0.2, 0.1, 0.05])
    m.receive(p.encode(codec.command(tau, p.ENABLE)[0], 1))
    (state, _), = p.FrameDecoder(ANAT.nq).feed(b''.join(m.tick()))
    q, v, effort = codec.joint_values(state)
    np.testing.assert_allclose(q, m.state.q, atol=1.0 / m.actuator.counts_per_unit.min())
    np.testing.assert_allclose(v, m.state.v, atol=m.config.velocity_lsb
                               / m.actuator.counts_per_unit.min())
    # The ideal drive applies the command; its current, 1 mA LSBs, reads back as effort.
    np.testing.assert_allclose(effort, tau, atol=1e-3 * m.actuator.k_t.max()
                               * m.actuator.gear.max())


def test_commands_are_clamped_counted_and_never_non_finite():
    """Beyond the URDF limit: clamped and counted; NaN: refused; the safe output."""
    _, ident = robot()
    codec = LinkCodec(ident, Calibration.default(ANAT), ANAT)
    limit = np.asarray(ANAT.model.effortLimit)
    command, clamped = codec.command(np.array([1e6, 0.0, -1e6, 0.0, 0.0]), p.ENABLE)
    assert clamped == 2
    assert command.torque[0] * codec.torque_lsb[0] == pytest.approx(limit[0])
    assert command.torque[2] * codec.torque_lsb[2] == pytest.approx(-limit[2])
    with pytest.raises(ProtocolError, match='non-finite'):
        codec.command(np.array([np.nan, 0, 0, 0, 0]), p.ENABLE)
    assert codec.safe() == p.Command(0, (0,) * 5)


def test_calibration_maps_order_direction_and_offset(tmp_path):
    """Joints wired in another order, one reversed, one offset: the model sees its own."""
    m, ident_model_order = robot()
    names = list(ANAT.joint_names)
    wiring = [names[0], names[2], names[1], names[3], names[4]]
    path = tmp_path / 'cal.yaml'
    path.write_text(yaml.safe_dump({'joints': [
        {'name': wiring[0], 'offset': 0.1}, {'name': wiring[1], 'direction': -1},
        {'name': wiring[2]}, {'name': wiring[3]}, {'name': wiring[4]}]}))
    cal = Calibration.from_yaml(path, ANAT)
    codec = LinkCodec(ident_model_order, cal, ANAT)
    state = p.State(0, 0, 0, 0, tuple(p.JointReading(c, 0, 0) for c in (1000, 2000, 3000,
                                                                         0, 0)))
    q, _, _ = codec.joint_values(state)
    per_m = ident_model_order.joints[0].counts_per_unit
    per_rad = ident_model_order.joints[1].counts_per_unit / (2 * np.pi)
    assert q[0] == pytest.approx(1000 / per_m + 0.1)
    assert q[2] == pytest.approx(-2000 / per_rad)  # MCU joint 1 is joint3, reversed
    assert q[1] == pytest.approx(3000 / per_rad)
    command, _ = codec.command(np.array([0.0, 0.5, 0.25, 0.0, 0.0]), p.ENABLE)
    assert command.torque[1] == -250000 and command.torque[2] == 500000  # 1 uN.m LSB


def test_handshake_refusals_say_what_disagrees(tmp_path):
    """Version, joint count, joint kind, counts per unit, calibration file: refused."""
    _, ident = robot()
    cal = Calibration.default(ANAT)
    with pytest.raises(ProtocolError, match='version 2'):
        check_ident(p.Ident(2, ident.firmware_id, 1000, ident.joints), cal, ANAT)
    with pytest.raises(ProtocolError, match='drives 4 joints'):
        check_ident(p.Ident(1, ident.firmware_id, 1000, ident.joints[:4]), cal, ANAT)
    swapped = (ident.joints[1], ident.joints[0], *ident.joints[2:])
    with pytest.raises(ProtocolError, match='revolute, but it is mapped onto joint1'):
        check_ident(p.Ident(1, ident.firmware_id, 1000, swapped), cal, ANAT)
    wrong = Calibration((JointCalibration('joint1', counts_per_unit=200000.0),
                         *cal.joints[1:]))
    with pytest.raises(ProtocolError, match='200000 counts per metre, the MCU 409600'):
        check_ident(ident, wrong, ANAT)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'joints': [{'name': 'joint9'}]}))
    with pytest.raises(ConfigError, match="'joint9' is not an active joint"):
        Calibration.from_yaml(bad, ANAT)
    bad.write_text(yaml.safe_dump({'joints': [{'name': 'joint1', 'direction': 2}]}))
    with pytest.raises(ConfigError, match='direction = 2'):
        Calibration.from_yaml(bad, ANAT)


def test_round_trip_counts_the_first_echo_only():
    """A STATE echoing a command seq gives one round trip, from that command's send."""
    trip = RoundTrip()
    trip.command_sent(5, 1.000)
    trip.state_received(4, 1.0002)  # an older command's echo: not this one
    trip.state_received(5, 1.0012)
    trip.state_received(5, 1.0022)  # the same echo again: not a new round trip
    p50, p99 = trip.percentiles()
    assert p50 == pytest.approx(0.0012) and p99 == pytest.approx(0.0012)
