"""Sections 6 and 7 of the benchmark: the serial link and the firmware under simavr.

The link against the emulated MCU on a pty, the firmware's load, and the closed loop
through the bridge.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from anat_bench.graph_runs import (
    QUICK_LAP,
    QUICK_LOOP_RATE,
    Domains,
    experiment,
    loop_figures,
    stop_process,
)
from anat_description.errors import AnatError
from anat_hw_bridge.firmware_sim import firmware_dir, harness_figures, hub_parts, hub_profile

WIRE_FLOOR = 0.9  # STATE frames per second / the wire's limit
#: The link's runs: (baud, the MCU's tick [us]), a tick faster than the wire at both, so
#: that the UART, not the tick, is the limit measured.
SERIAL_RUNS = ((115200, 1000), (1_000_000, 250))



def serial_run(folder: Path, baud: int, period_us: int, seconds: float) -> dict[str, Any]:
    """Stream against the emulator at ``baud``: a COMMAND answers each STATE at once."""
    import serial

    from anat_hw_bridge import protocol as p

    link = folder / f'mcu_{baud}'
    log = (folder / f'emulator_{baud}.log').open('wb')
    proc = subprocess.Popen([sys.executable, '-m', 'anat_hw_bridge.mcu_emulator', '--link',
                             str(link), '--baud', str(baud), '--period-us', str(period_us)],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30.0
        while not link.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                return {'error': 'the emulator did not start'}
            time.sleep(0.05)
        port = serial.serial_for_url(str(link), baudrate=baud, timeout=0.01)
        decoder = p.FrameDecoder(None)
        port.write(p.encode(p.Hello(), 0))
        seq, states = 1, 0
        sent: dict[int, float] = {}
        trips: list[float] = []
        zero: tuple[int, ...] = ()
        start = None
        while start is None or time.monotonic() - start < seconds:
            if time.monotonic() > deadline + seconds + 10.0:
                return {'error': 'no IDENT or no STATE'}
            for msg, _ in decoder.feed(port.read(max(1, port.in_waiting))):
                now = time.monotonic()
                if isinstance(msg, p.Ident):
                    zero = (0,) * len(msg.joints)
                elif isinstance(msg, p.State) and zero:
                    if start is None:
                        start = now
                    else:
                        states += 1
                    t = sent.pop(msg.command_seq, None)
                    if t is not None:
                        trips.append(now - t)
                    port.write(p.encode(p.Command(0, zero), seq))  # no ENABLE: it holds
                    sent[seq] = now
                    seq = (seq + 1) & 0xFF
        elapsed = time.monotonic() - start
        port.close()
        n = len(zero)
        limit = baud / (10.0 * p.wire_size(p.STATE, n))
        rate = states / elapsed
        return {'baud': baud, 'period_us': period_us, 'joints': n,
                'state_bytes': p.wire_size(p.STATE, n),
                'command_bytes': p.wire_size(p.COMMAND, n), 'states_per_s': rate,
                'wire_limit_per_s': limit, 'fraction_of_wire': rate / limit,
                'round_trip_p50_ms': 1e3 * float(np.percentile(trips, 50)),
                'round_trip_p99_ms': 1e3 * float(np.percentile(trips, 99)),
                'crc_errors': decoder.counts.crc_errors}
    finally:
        stop_process(proc)
        log.close()


def run_serial(quick: bool, folder: Path, domains: Domains) -> dict[str, Any]:
    """Section 6: the link alone, then the closed loop through it.

    The link at each of SERIAL_RUNS (medians over repeats); the loop through the bridge
    and the emulator (ideal chain) in real time at 500 and 1000 Hz (the quick variant: at
    QUICK_LOOP_RATE alone, a rate a loaded machine holds).
    """
    lap = QUICK_LAP if quick else 8.0
    rates = (QUICK_LOOP_RATE,) if quick else (500.0, 1000.0)
    loops = {f'{rate:g}': loop_figures(experiment(
        folder, domains, 'realtime', 'composed', rate, lap, '--plant', 'emulator',
        '--actuators', 'ideal')) for rate in rates}
    return {'link': link_runs(quick, folder), 'closed_loop': loops}


def firmware_run(folder: Path, mode: str, seconds: float) -> dict[str, Any]:
    """The C firmware under simavr with a host streaming, for ``seconds`` of wall clock.

    One COMMAND (ENABLE, joint 1's gravity) answers each STATE at once. Returns the
    harness's figures (cycles, each core's load, the real-time lag) and the STATEs per
    second.
    """
    import serial

    from anat_hw_bridge import protocol as p

    link = folder / f'firmware_{mode}'
    log_path = folder / f'firmware_{mode}.log'
    profile = folder / f'firmware_{mode}.profile'
    log = log_path.open('wb')
    proc = subprocess.Popen([sys.executable, '-m', 'anat_hw_bridge.firmware_sim', '--mode',
                             mode, '--link', str(link), '--profile', str(profile)],
                            stdout=log, stderr=subprocess.STDOUT)
    states = 0
    try:
        deadline = time.monotonic() + 30.0
        while not link.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                return {'error': 'the firmware simulation did not start: '
                        + log_path.read_text()[-300:]}
            time.sleep(0.05)
        port = serial.serial_for_url(str(link), baudrate=1_000_000, timeout=0.01)
        decoder = p.FrameDecoder(None)
        port.write(p.encode(p.Hello(), 0))
        seq, command = 1, None
        start = time.monotonic()
        while time.monotonic() - start < seconds:
            for msg, _ in decoder.feed(port.read(max(1, port.in_waiting))):
                if isinstance(msg, p.Ident):
                    command = p.Command(p.ENABLE, (62_784_000,) + (0,) * (len(msg.joints) - 1))
                elif isinstance(msg, p.State) and command is not None:
                    states += 1
                    port.write(p.encode(command, seq))
                    seq = (seq + 1) & 0xFF
        elapsed = time.monotonic() - start
        port.close()
    finally:
        stop_process(proc)
        log.close()
    try:
        figures = harness_figures(log_path.read_text())
        hub = hub_profile(firmware_dir(None) / 'hub.elf', profile)
    except (ValueError, OSError, AnatError) as exc:
        tail = '\n'.join(line for line in log_path.read_text(errors='replace').splitlines()
                         if not line.startswith('TIMER:'))[-600:]
        return {'error': f'{exc} (anat_firmware_sim exited with {proc.returncode}; the end '
                f'of its log:\n{tail})'}
    cores = len(figures['load'])
    return {'mode': mode, 'cores': cores, 'states_per_s': states / elapsed,
            'simulated_s': figures['seconds'], 'wall_s': figures['wall_s'],
            'real_time_factor': figures['seconds'] / figures['wall_s'],
            'mcu_cycles_per_s': figures['cycles'] * cores / figures['wall_s'],
            'hub_load': figures['load'][0], 'joint_load': max(figures['load'][1:]),
            'lag_mean_ms': 1e3 * figures['lag_mean_s'], 'lag_max_ms': 1e3 * figures['lag_max_s'],
            'stack_bytes': figures['stack_bytes'], 'hub_parts': hub_parts(hub),
            'hub_profile': dict(list(hub.items())[:8])}


def run_firmware(quick: bool, folder: Path) -> dict[str, Any]:
    """Section 7: the firmware under simavr, lockstep and real time, a host streaming."""
    seconds = 0.5 if quick else 10.0
    return {mode: firmware_run(folder, mode, seconds) for mode in ('lockstep', 'realtime')}


def link_runs(quick: bool, folder: Path) -> list[dict[str, Any]]:
    """The link at each of SERIAL_RUNS, medians over repeats."""
    out = []
    for baud, period in SERIAL_RUNS:
        runs = [serial_run(folder, baud, period, 0.5 if quick else 3.0)
                for _ in range(1 if quick else 3)]
        good = [r for r in runs if 'error' not in r]
        if not good:
            out.append(runs[0])
            continue
        row = dict(good[0])
        for key in ('states_per_s', 'fraction_of_wire', 'round_trip_p50_ms',
                    'round_trip_p99_ms'):
            values = [r[key] for r in good]
            row[key] = float(np.median(values))
            row[key + '_spread'] = [float(min(values)), float(max(values))]
        out.append(row)
    return out


