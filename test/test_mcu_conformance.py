"""PROTOCOL.md's conformance suite: one suite, two endpoints.

Every test runs against the emulated microcontroller (``anat_mcu_emulator``) and against
the C firmware under simavr (``anat_firmware_sim``: the hub and five joint ATmega16s),
over a real pty, spoken to with pyserial as the bridge does. Where the two differ, the
firmware is the reference. The one difference the suite allows: a COMMAND reaches the
hub during the next tick's SPI pass and goes to the joints with the pass after, so the
firmware's STATE echoes the command of two STATEs before (the emulator in lockstep
applies a command in the tick it triggers).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from cobs import cobs

from anat_hw_bridge import protocol as p

from mcu_endpoints import (
    ANAT,
    ENDPOINTS,
    Host,
    endpoint,
    gravity,
    joint1,
    states,
    torque_counts,
)

pytestmark = pytest.mark.parametrize('kind', ENDPOINTS)


def started(kind: str, link) -> tuple[Host, p.Ident, p.State, tuple[int, ...]]:
    """A host after the handshake: its IDENT, the first STATE, the gravity torques."""
    host = Host(link)
    ident = host.handshake()
    first = states(host.read(30.0))
    assert first, 'no STATE after the handshake'
    q = np.array([j.count / (s.counts_per_unit / (1.0 if s.prismatic else 2.0 * np.pi))
                  for j, s in zip(first[-1].joints, ident.joints, strict=True)])
    return host, ident, first[-1], torque_counts(ident, gravity(q))


def test_handshake_and_the_refusals_before_it(kind, tmp_path):
    """Before HELLO a COMMAND gets NAK 5; HELLO of version 2 NAK 4; HELLO of 1 the IDENT."""
    with endpoint(kind, tmp_path) as (_, link):
        host = Host(link)
        seq = host.send(p.Command(p.ENABLE, (0,) * ANAT.nq))
        got = host.read(30.0, p.Nak)
        assert p.Nak(p.NAK_NOT_READY, seq, p.COMMAND) in got, got
        seq = host.send(p.Hello(2))
        got = host.read(30.0, p.Nak)
        assert p.Nak(p.NAK_VERSION, seq, p.HELLO) in got, got
        ident = host.handshake()
        assert ident.version == p.PROTOCOL_VERSION and ident.period_us == 1000
        assert [j.prismatic for j in ident.joints] == list(ANAT.prismatic())
        assert all(j.counts_per_unit == 409600 for j in ident.joints)
        assert states(host.read(30.0)), 'no STATE after IDENT'


def test_one_state_per_command_and_a_heartbeat_repeats_it(kind, tmp_path):
    """Lockstep: one STATE per COMMAND, its tick one on; a HEARTBEAT: the same STATE again.

    The STATE echoes the seq of the command applied (this one; on the firmware one of
    the two before); the drive applies the torques (ENABLED), and with gravity compensated
    joint 1 stays within 1 mm.
    """
    with endpoint(kind, tmp_path) as (_, link):
        host, ident, first, tau = started(kind, link)
        last, sent = first, []
        for k in range(60):
            sent.append(host.send(p.Command(p.ENABLE, tau)))
            got = states(host.read())
            assert len(got) == 1, (k, got)
            assert got[0].tick == last.tick + 1, (k, got[0].tick, last.tick)
            assert got[0].command_seq in sent[-3:] or k < 2, (k, got[0].command_seq, sent)
            last = got[0]
        assert last.status & p.ST_ENABLED and not last.status & p.ST_WATCHDOG
        assert abs(joint1(last, ident) - joint1(first, ident)) < 1e-3
        host.send(p.Heartbeat())
        again = states(host.read())
        assert len(again) == 1 and again[0].tick == last.tick
        assert again[0].joints == last.joints


def test_bad_frames_are_refused_with_their_reason_and_the_link_goes_on(kind, tmp_path):
    """Bad frames get NAKs with their reasons, and the link goes on.

    A bad CRC: NAK 1; a wrong length: NAK 2; an unknown type: NAK 3; a run with no
    delimiter over a frame's length is dropped. The good COMMANDs after them still tick.
    """
    with endpoint(kind, tmp_path) as (_, link):
        host, _, first, tau = started(kind, link)
        good = p.encode(p.Command(p.ENABLE, tau), 200)
        corrupt = bytearray(p.encode(p.Command(p.ENABLE, tau), 201))
        corrupt[5] ^= 0x40
        payload = bytes([p.COMMAND, 203, p.ENABLE]) + bytes(4 * ANAT.nq - 4)  # 4 B short
        short = cobs.encode(payload + p.crc16(payload).to_bytes(2, 'little')) + b'\x00'
        unknown_payload = bytes([0x55, 204, 1, 2, 3])
        unknown = cobs.encode(unknown_payload + p.crc16(unknown_payload).to_bytes(2, 'little')
                              ) + b'\x00'
        tick = first.tick
        for bad, nak in ((bytes(corrupt), p.Nak(p.NAK_CRC, 0, 0)),
                         (short, p.Nak(p.NAK_LENGTH, 203, p.COMMAND)),
                         (unknown, p.Nak(p.NAK_TYPE, 204, 0x55))):
            host.port.write(bad + good)  # one write: the same lockstep tick
            got = host.read(30.0)
            assert [s.tick for s in states(got)] == [tick + 1], (bad[:8], got)
            # The refusal comes with this STATE or, on the firmware, whose UART is busy
            # with the STATE when the frame has come in, right after it.
            host.port.write(good)
            got += host.read(30.0)
            assert [s.tick for s in states(got)] == [tick + 1, tick + 2], (bad[:8], got)
            naks = [m for m in got if isinstance(m, p.Nak)]
            assert naks == [nak], (bad[:8], got)
            tick += 2
        # 300 bytes without a delimiter: dropped without a NAK (a resync). They take 3 ms on
        # the firmware's 1 Mbaud UART, so ticks pass meanwhile; then one STATE a COMMAND.
        host.port.write(b'\x01' * 300 + b'\x00' + good)
        got = host.read(30.0)
        for _ in range(5):
            host.port.write(good)
            got += host.read(30.0)
        assert not [m for m in got if isinstance(m, p.Nak)], got
        ticks = [s.tick for s in states(got)]
        assert ticks[-1] > tick and ticks[-3:] == [ticks[-1] - 2, ticks[-1] - 1, ticks[-1]]
        assert states(got)[-1].status & p.ST_ENABLED


def test_an_estop_latches_until_a_reset(kind, tmp_path):
    """ESTOP: the drive holds (joint 1 within 1 mm), ENABLE is refused until RESET bit 0."""
    with endpoint(kind, tmp_path) as (_, link):
        host, ident, first, tau = started(kind, link)

        def run(flags: int, n: int) -> p.State:
            for _ in range(n):
                host.send(p.Command(flags, tau))
                got = states(host.read())
                assert got
            return got[-1]

        assert run(p.ENABLE, 5).status & p.ST_ENABLED
        stopped = run(p.ENABLE | p.ESTOP, 3)
        assert stopped.status & p.ST_ESTOP and not stopped.status & p.ST_ENABLED
        held = run(p.ENABLE, 200)
        assert held.status & p.ST_ESTOP and not held.status & p.ST_ENABLED
        assert abs(joint1(held, ident) - joint1(first, ident)) < 1e-3
        host.send(p.Reset(p.RESET_ESTOP))
        host.read()
        resumed = run(p.ENABLE, 3)
        assert resumed.status & p.ST_ENABLED and not resumed.status & p.ST_ESTOP


def test_a_new_host_handshakes_again(kind, tmp_path):
    """The host hangs up and another opens the port: HELLO, IDENT, and ticks go on."""
    with endpoint(kind, tmp_path) as (_, link):
        host, _, first, tau = started(kind, link)
        for _ in range(5):
            host.send(p.Command(p.ENABLE, tau))
            last = states(host.read())[-1]
        host.close()
        time.sleep(0.3)
        again, ident, state, tau = started(kind, link)
        assert ident.version == p.PROTOCOL_VERSION and state.tick >= last.tick
        again.send(p.Command(p.ENABLE, tau))
        assert states(again.read())[-1].tick == state.tick + 1


def test_realtime_watchdog_holds_when_the_host_stops(kind, tmp_path):
    """Real time: commands, then silence. FAULT 4, WATCHDOG, and joint 1 held within 1 mm.

    The firmware's simulation may run slower than the wall clock on a loaded machine;
    its time is the MCU ticks the STATEs carry, so the test reads until they show it.
    """
    with endpoint(kind, tmp_path, 'realtime') as (_, link):
        host = Host(link)
        ident = host.handshake()
        got = states(host.read(30.0))
        tau = None
        last = got[-1]
        start = last.tick
        while last.tick - start < 300:  # 0.3 s of MCU time, answering every STATE
            if tau is None:
                q = np.array([j.count / (s.counts_per_unit / (1.0 if s.prismatic else
                                                               2.0 * np.pi))
                              for j, s in zip(last.joints, ident.joints, strict=True)])
                tau = torque_counts(ident, gravity(q))
            host.send(p.Command(p.ENABLE, tau))
            got = states(host.read(5.0))
            last = got[-1] if got else last
        assert last.status & p.ST_ENABLED
        q_loss, loss = joint1(last, ident), last.tick
        seen: list[p.Message] = []
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            seen += host.read(0.5, None)
            ticks = [s.tick for s in states(seen)]
            if ticks and ticks[-1] - loss > 400:
                break
        faults = [m for m in seen if isinstance(m, p.Fault)]
        assert p.Fault(p.FAULT_WATCHDOG, 0xFF, 0) in faults, faults
        held = [s for s in states(seen) if s.status & p.ST_WATCHDOG]
        assert held and not held[-1].status & p.ST_ENABLED
        # Within the timeout (100 ms) and a tick of the last command.
        assert held[0].tick - loss <= 102, (held[0].tick, loss)
        assert max(abs(joint1(s, ident) - q_loss) for s in held) < 1e-3
