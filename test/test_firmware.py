"""The C firmware (firmware/): its build, its budgets, its codec, and its run under simavr.

``make test`` builds firmware/build first (``make firmware``: gcc-avr, avr-libc and
libsimavr-dev, installed by ``make toolchain``); a missing build fails here with the way
to make it, it is never skipped.
"""

from __future__ import annotations

import hashlib
import random
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from anat_hw_bridge import protocol as p
from anat_hw_bridge.actuator import Actuator, anat_drives
from anat_hw_bridge.firmware_sim import (
    TRACE_COLUMNS,
    command_loss,
    command_loss_failures,
    firmware_dir,
    read_trace,
)
from anat_hw_bridge.firmware_table import TABLE_PATH, table_text

from mcu_endpoints import ANAT, Host, endpoint, harness_figures, states, torque_counts

#: One worker runs this module's tests: they share its module fixtures.
pytestmark = pytest.mark.xdist_group('firmware')

ROOT = Path(__file__).resolve().parents[1]
FLASH, SRAM = 16 * 1024, 1024  # [bytes] the ATmega16's
#: [bytes] SRAM left free at the deepest stack a run reached, at least.
RAM_MARGIN = 64


@pytest.fixture(scope='module')
def build() -> Path:
    """firmware/build, as ``make firmware`` leaves it."""
    return firmware_dir(None)


def test_the_drive_table_is_generated_from_the_model():
    """drive_table.h is what the model and the assumed drives give (make it again if not)."""
    assert (ROOT / TABLE_PATH).read_text() == table_text(), (
        'run: python -m anat_hw_bridge.firmware_table')


def sections(elf: Path) -> dict[str, int]:
    """avr-size -A: section -> bytes."""
    out = subprocess.run([shutil.which('avr-size') or 'avr-size', '-A', str(elf)],
                         check=True, capture_output=True, text=True).stdout
    return {m.group(1): int(m.group(2)) for m in re.finditer(r'^(\.\w+)\s+(\d+)', out, re.M)}


def test_the_c_codec_is_the_protocols(build):
    """COBS, CRC-16 and CRC-8 in C give the bytes the Python codec gives.

    The test vectors of PROTOCOL.md and a thousand random payloads, zeros and 0xFF runs
    among them.
    """
    rng = random.Random(7)
    payloads = [b'', b'\x00', b'\x00' * 90, b'\xff' * 90, bytes(range(1, 90))]
    payloads += [bytes(rng.choice((0, 1, 0xFF, rng.randrange(256))) for _ in range(
        rng.randrange(1, 93))) for _ in range(1000)]
    lines = []
    for data in payloads:
        lines += [f'E {data.hex()}', f'C {data.hex()}']
    vectors = [p.encode(p.Hello(), 0), p.encode(p.Heartbeat(), 3), p.encode(p.Reset(1), 9),
               p.encode(p.Nak(p.NAK_CRC, 8, p.COMMAND), 6)]
    lines += [f'D {frame[:-1].hex()}' for frame in vectors]
    lines += ['D 00', 'D 0501']  # not COBS
    out = subprocess.run([str(build / 'proto_check')], input='\n'.join(lines) + '\n',
                         check=True, capture_output=True, text=True).stdout.splitlines()
    import binascii

    from cobs import cobs
    k = 0
    for data in payloads:
        payload = data + p.crc16(data).to_bytes(2, 'little')
        assert out[k] == (cobs.encode(payload) + b'\x00').hex(), data.hex()
        crc8 = 0
        for byte in data:  # CRC-8/SMBUS, bit by bit
            crc8 ^= byte
            for _ in range(8):
                crc8 = ((crc8 << 1) ^ 0x07) & 0xFF if crc8 & 0x80 else (crc8 << 1) & 0xFF
        assert out[k + 1] == f'{binascii.crc_hqx(data, 0xFFFF):04x} {crc8:02x}', data.hex()
        k += 2
    for frame in vectors:
        assert out[k] == f'{cobs.decode(frame[:-1]).hex()} 1'
        k += 1
    assert out[k:] == ['-', '-']


def test_both_firmwares_fit_the_atmega16(build, tmp_path):
    """Flash under 16 KiB; static RAM plus the stack's peak under 1 KiB, RAM_MARGIN spare.

    For the hub and the joints; the stack's peak is a lockstep run of commands and a
    NAK's path, the SRAM painted.
    """
    with endpoint('firmware', tmp_path) as (_, link):
        host = Host(link)
        ident = host.handshake()
        states(host.read())
        tau = torque_counts(ident, np.array([62.784, 0.05, -0.03, 0.02, -0.01]))
        for _ in range(200):
            host.send(p.Command(p.ENABLE, tau))
            assert states(host.read())
        host.send(p.Hello(2))  # a NAK's path too
        host.send(p.Command(p.ENABLE, tau))
        host.read()
    figures = harness_figures(tmp_path / 'firmware.log')
    report = []
    for k, name in enumerate(('hub', 'joint')):
        size = sections(build / f'{name}.elf')
        flash = size['.text'] + size.get('.data', 0)
        static = size.get('.data', 0) + size.get('.bss', 0)
        stack = max(figures['stack_bytes'][1:]) if k else figures['stack_bytes'][0]
        report.append(f'{name}: flash {flash} B ({flash / FLASH:.0%}), RAM {static} B static + '
                      f'{stack} B stack = {static + stack} B ({(static + stack) / SRAM:.0%})')
        assert flash < FLASH, report[-1]
        assert static + stack + RAM_MARGIN <= SRAM, report[-1]
    print('\n'.join(report))


def scripted_run(tmp_path: Path, commands: int = 150) -> tuple[bytes, str, dict]:
    """A lockstep run of ``commands`` COMMANDs of fixed torques, each when its STATE came.

    Returns the bytes received, the trace's text and the harness figures.
    """
    tmp_path.mkdir(parents=True, exist_ok=True)
    trace = tmp_path / 'trace.csv'
    with endpoint('firmware', tmp_path, 'lockstep', '--trace', str(trace)) as (_, link):
        host = Host(link)
        ident = host.handshake()
        states(host.read())
        tau = torque_counts(ident, TORQUES)
        for _ in range(commands):
            host.send(p.Command(p.ENABLE, tau))
            assert len(states(host.read())) == 1
        received = bytes(host.received)
    return received, trace.read_text(), harness_figures(tmp_path / 'firmware.log')


#: [N, N.m] joint 1 against gravity, the modules a little: a duty of 799, 4, -2, 2, -1
#: levels of 4000 (none near a half level).
TORQUES = np.array([62.784, 0.05, -0.0301, 0.0199, -0.0099])


def test_lockstep_is_deterministic_and_the_firmware_follows_the_chain(tmp_path):
    """Lockstep is deterministic; the encoders are the plant's; the PWM is the chain's.

    Two lockstep runs give the same bytes and the same trace; at every physics step
    the firmware's encoder count is the plant's (replayed as x4 edges), and the PWM read
    from the timer registers (OCR1A, COM1A1, DIR) is the commanded torque's duty through
    the documented chain (Actuator.duty: tau / (k_t G i_max), 4000 levels).
    """
    first = scripted_run(tmp_path / 'a')
    second = scripted_run(tmp_path / 'b')
    assert hashlib.sha256(first[0]).hexdigest() == hashlib.sha256(second[0]).hexdigest()
    assert first[1] == second[1]
    n = ANAT.nq
    cols = read_trace(tmp_path / 'a' / 'trace.csv')[1]  # the text compared above
    fw, replayed, plant, ocr, direction, com = (
        cols[:, :, TRACE_COLUMNS.index(name)] for name in
        ('firmware_count', 'replayed_count', 'plant_count', 'ocr1a', 'dir', 'com1a1'))
    assert np.array_equal(fw, replayed)
    assert np.array_equal(replayed[1:], plant[:-1])  # each step replays the last's count
    assert sum(first[2]['encoder_overruns']) == 0
    chain = Actuator(anat_drives(ANAT.prismatic()))
    levels = np.round(chain.duty(TORQUES, np.zeros(n)) * chain.levels).astype(int)
    ocr, direction, com = ocr[-1], direction[-1], com[-1]
    read = np.where(com > 0, (ocr + 1) * np.where(direction > 0, -1, 1), 0).astype(int)
    assert list(read) == list(levels), (read, levels)
    assert list(levels) == [799, 4, -2, 2, -1]


HOST_SCRIPT = """
import sys
sys.path.insert(0, {test_dir!r})
import numpy as np
from anat_hw_bridge import protocol as p
from mcu_endpoints import Host, states, torque_counts
host = Host({link!r})
ident = host.handshake()
states(host.read())
tau = torque_counts(ident, np.array({torques!r}))
sent = 0
while True:
    host.send(p.Command(p.ENABLE, tau))
    if states(host.read()):
        sent += 1
        if sent == 400:
            print('streaming', flush=True)
"""


def test_killing_the_host_mid_run_every_joint_holds_within_its_timeout(tmp_path):
    """The host killed mid-run: every joint holds within its timeout, joint 1 within 1 mm.

    A host streams COMMANDs in lockstep and is killed (SIGKILL): every joint MCU takes
    its command-loss reaction (``hold``) within the hub's 100 ms timeout and the 3 ms
    its commands take to reach the last joint (the pass that follows the one under way
    when the watchdog trips, and the joint's place in it).

    The harness takes the host for gone when its end of the pty closes (as the process
    dies) and lets time run on at the wall clock's pace, as a robot's does; the trace
    shows each joint's status per step.
    """
    trace = tmp_path / 'trace.csv'
    script = tmp_path / 'host.py'
    script.write_text(HOST_SCRIPT.format(test_dir=str(Path(__file__).parent),
                                         link=str(tmp_path / 'mcu'),
                                         torques=TORQUES.tolist()))
    with endpoint('firmware', tmp_path, 'lockstep', '--trace', str(trace)) as (_, link):
        log = open(tmp_path / 'host.log', 'w')
        host = subprocess.Popen([sys.executable, str(script)], stdout=log,
                                stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 120.0
            while 'streaming' not in (tmp_path / 'host.log').read_text():
                assert host.poll() is None and time.monotonic() < deadline, (
                    tmp_path / 'host.log').read_text()
                time.sleep(0.05)
        finally:
            host.kill()
            host.wait()
            log.close()
        # Gone as its pty closed, then MCU time at the wall clock's pace (or slower, on a
        # loaded machine): wait for 0.6 s of it in the trace (a row each 250 us step).
        rows_at_kill = len(trace.read_text().splitlines())
        deadline = time.monotonic() + 120.0
        while (len(trace.read_text().splitlines()) < rows_at_kill + 2400
               and time.monotonic() < deadline):
            time.sleep(0.5)
    figures = harness_figures(tmp_path / 'firmware.log')
    assert figures['host_gone_s'] > 0.4, figures  # 400 lockstep ticks and more came first
    loss = command_loss(trace, figures['host_gone_s'],
                        Actuator(anat_drives(ANAT.prismatic())).counts_per_unit)
    assert not command_loss_failures(loss), (command_loss_failures(loss), loss)
