"""anat_mcu_emulator over a real pty, spoken to with pyserial as the bridge will."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from anat_hw_bridge import protocol as p

from mcu_endpoints import ANAT, Host, endpoint, gravity, joint1, torque_counts


def test_lockstep_one_tick_per_command_over_a_pty(tmp_path):
    """Lockstep: the start's STATE after IDENT, then one STATE per COMMAND, in order."""
    with endpoint('emulator', tmp_path, 'lockstep', '--ideal') as (proc, link):
        host = Host(link)
        ident = host.handshake()
        assert ident.period_us == 1000 and len(ident.joints) == ANAT.nq
        first = [m for m in host.read(5.0, p.State) if isinstance(m, p.State)]
        assert first and first[0].tick == 0
        q0 = joint1(first[0], ident)
        tau = torque_counts(ident, gravity(ANAT.neutral()))
        ticks = []
        for k in range(200):
            host.send(p.Command(p.ENABLE, tau))
            got = [m for m in host.read(5.0, p.State) if isinstance(m, p.State)]
            assert len(got) == 1, (k, got)
            ticks.append((got[0].tick, got[0].command_seq))
            assert got[0].status & p.ST_ENABLED
        assert ticks == [(k + 1, (k + 1) & 0xFF) for k in range(200)]  # seq 0 was HELLO
        # Gravity compensated: joint 1 stays within 1 mm over 0.2 s.
        assert abs(joint1(got[0], ident) - q0) < 1e-3
        # A garbled frame is answered with a NAK, and the next good one still works.
        host.port.write(b'\x05\x10\xff\xff\xff\x00')
        host.send(p.Command(p.ENABLE, tau))
        got = host.read(5.0, p.State)
        assert any(isinstance(m, p.Nak) for m in got)
        assert [m.tick for m in got if isinstance(m, p.State)] == [201]
    assert proc.returncode == 0 and not link.exists()


def test_realtime_paces_its_output_at_the_baud_rate(tmp_path):
    """1 kHz ticks at 115200 baud: a 53-byte STATE takes 4.6 ms, so at most 217 a second.

    The count is bounded from above by the wire (it does not depend on how fast this
    machine is); the emulator says how many it dropped.
    """
    with endpoint('emulator', tmp_path, 'realtime', '--baud', '115200') as (proc, link):
        host = Host(link)  # a pty ignores the baud rate: the emulator paces itself
        host.handshake()
        host.read(0.3, None)
        got = host.read(1.0, None)
    states = [m for m in got if isinstance(m, p.State)]
    limit = 115200 / (10 * p.wire_size(p.STATE, ANAT.nq))
    assert 0 < len(states) <= 1.05 * limit, (len(states), limit)
    ticks = [s.tick for s in states]
    assert ticks == sorted(ticks) and ticks[-1] - ticks[0] > 2 * len(states)  # ticks dropped


def test_realtime_watchdog_holds_when_the_host_stops(tmp_path):
    """Commands for 0.5 s, then silence: the watchdog's FAULT 4 and hold within 1 mm."""
    with endpoint('emulator', tmp_path, 'realtime', '--period-us', '2000') as (proc, link):
        host = Host(link)
        ident = host.handshake()
        tau = torque_counts(ident, gravity(ANAT.neutral()))
        deadline = time.monotonic() + 0.5
        last: p.State | None = None
        while time.monotonic() < deadline:
            host.send(p.Command(p.ENABLE, tau))
            states = [m for m in host.read(0.004, None) if isinstance(m, p.State)]
            last = states[-1] if states else last
        assert last is not None and last.status & p.ST_ENABLED
        q_loss = joint1(last, ident)
        got = host.read(1.0, None)
        faults = [m for m in got if isinstance(m, p.Fault)]
        assert faults == [p.Fault(p.FAULT_WATCHDOG, 0xFF, 0)], faults
        states = [m for m in got if isinstance(m, p.State)]
        assert states[-1].status & p.ST_WATCHDOG and not states[-1].status & p.ST_ENABLED
        assert abs(joint1(states[-1], ident) - q_loss) < 1e-3
        os.kill(proc.pid, signal.SIGINT)
        proc.wait(timeout=10.0)
    assert proc.returncode == 0


def test_lockstep_over_a_pyserial_socket_url(tmp_path):
    """--tcp: the same frames on socket://127.0.0.1:PORT; a second host after the first."""
    import socket as socket_

    with socket_.socket() as probe:  # a free port on the loopback
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    log = open(tmp_path / 'emulator.log', 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'anat_hw_bridge.mcu_emulator', '--mode',
                             'lockstep', '--tcp', str(port)], stdout=log,
                            stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30.0
        while 'socket://' not in (tmp_path / 'emulator.log').read_text():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        for host_number in range(2):
            host = Host(f'socket://127.0.0.1:{port}')
            ident = host.handshake()
            tau = torque_counts(ident, gravity(ANAT.neutral()))
            first = [m for m in host.read(5.0, p.State) if isinstance(m, p.State)]
            assert first, host_number
            for _ in range(20):
                host.send(p.Command(p.ENABLE, tau))
                got = [m for m in host.read(5.0, p.State) if isinstance(m, p.State)]
                assert len(got) == 1
            assert got[0].tick == first[-1].tick + 20
            host.port.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10.0)
        log.close()
    assert proc.returncode == 0
