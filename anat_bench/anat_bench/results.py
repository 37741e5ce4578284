"""The benchmark's report: the machine, and results.md from results.json."""

from __future__ import annotations

import os
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from anat_bench.cores import CHAIN30_FLOOR_US, IK_FLOOR_US, LAW_RATIO_FLOOR, PLANT_RATIO_FLOOR
from anat_bench.graph_runs import (
    LOCKSTEP_FLOOR,
    ON_TIME_FLOOR,
    P99_FLOOR_MS,
    RECORDED_LOCKSTEP_FLOOR,
    TRACKING_FLOOR_RAD,
)
from anat_bench.link_runs import WIRE_FLOOR


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    model = platform.processor()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for dist in ('pin', 'ros-jazzy-rclpy', 'numpy'):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = 'unknown'
    return {'cpu_model': model, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'versions': versions, 'date': time.strftime('%Y-%m-%d %H:%M:%S %Z')}


def _us(row: dict[str, float]) -> str:
    return f"{row['us']:.1f} ({row['min_us']:.1f}-{row['max_us']:.1f})"


def _met(ok: bool | None) -> str:
    return 'n/a' if ok is None else ('met' if ok else '**not met**')


def markdown(results: dict[str, Any]) -> str:
    """results.md: the tables and the floors."""
    m = results['machine']
    lines = ['# ANAT benchmark', '',
             f"{m['cpu_model']}, {m['cores']} cores, Python {m['python']}, "
             f"{', '.join(f'{k} {v}' for k, v in m['versions'].items())}; {m['date']}.",
             f"{'quick variant; ' if results['quick'] else ''}medians of repeats, "
             'spread (min-max of the repeat medians) in parentheses; ratios are medians of '
             'the ratios within each repeat (the rows are timed interleaved).', '']
    floors: list[tuple[str, str, bool | None]] = []
    cores = results.get('cores')
    if cores:
        lines += ['## 1. Per-tick cost of the cores [us]', '',
                  '| core | 5 joints | 7 joints |', '| --- | ---: | ---: |']
        for name in cores['anat5']['rows']:
            lines.append(f"| {name} | {_us(cores['anat5']['rows'][name])} | "
                         f"{_us(cores['anat7']['rows'][name])} |")
        lines += ['']
        for key in ('anat5', 'anat7'):
            c = cores[key]
            lines.append(f"- {c['joints']} joints: law / (n x rnea) = {c['law_ratio']:.2f}; "
                         f"plant step / (4 stages x {c['plant_substeps']} sub-steps x aba) = "
                         f"{c['plant_ratio']:.2f}")
        lines += ['', '| chain | rnea [us] | law, inputs checked [us] | law / (n x rnea) |',
                  '| ---: | ---: | ---: | ---: |']
        for c in cores['chains']:
            lines.append(f"| {c['joints']} | {_us(c['rnea'])} | {_us(c['law'])} | "
                         f"{c['law_ratio']:.2f} |")
        lines.append('')
        a5 = cores['anat5']
        floors += [
            ('law <= 2 x (n x rnea), 5 joints', f"{a5['law_ratio']:.2f}",
             a5['law_ratio'] <= LAW_RATIO_FLOOR),
            ('IK step <= 15 us, 5 joints', f"{a5['rows']['ik.step']['us']:.1f} us",
             a5['rows']['ik.step']['us'] <= IK_FLOOR_US),
            ('plant step <= 2 x (4 x sub-steps x aba), 5 joints', f"{a5['plant_ratio']:.2f}",
             a5['plant_ratio'] <= PLANT_RATIO_FLOOR),
            ('law on 30 joints < 250 us', f"{cores['chains'][-1]['law']['us']:.0f} us",
             cores['chains'][-1]['law']['us'] < CHAIN30_FLOOR_US),
            ('law <= 2 x (n x rnea), chains 10/20/30',
             ' / '.join(f"{c['law_ratio']:.2f}" for c in cores['chains']),
             all(c['law_ratio'] <= LAW_RATIO_FLOOR for c in cores['chains']))]
    ping = results.get('pingpong')
    if ping:
        lines += ['## 2. The middleware alone: 1 kHz JointState ping-pong', '',
                  '| layout | executor | answered on time | round trip p50 / p99 / max [ms] |',
                  '| --- | --- | ---: | ---: |']
        for p in ping:
            if 'error' in p:
                lines.append(f"| ? | ? | error: {p['error'][:60]} | |")
                continue
            lines.append(f"| {p['layout']} | {p['executor']} | "
                         f"{100 * p['on_time_fraction']:.1f} % | {p['rtt_p50_ms']:.2f} / "
                         f"{p['rtt_p99_ms']:.2f} / {p['rtt_max_ms']:.1f} |")
        lines.append('')
    loop = results.get('loop')
    if loop:
        rate = next((f.get('rate_hz', 1000.0) for f in results['loop'].values()), 1000.0)
        lines += [f'## 3. The closed loop at {rate:g} Hz in real time (anat_experiment, '
                  'EventsExecutor)',
                  '', 'As the plant saw it: a period is on time when the command answering '
                  "its state arrives before the next state goes out; latency is that "
                  "arrival minus the state's send, on the plant's clock.", '',
                  '| layout | periods on time | latency p50 / p99 / max [ms] | '
                  'ticks recorded | CPU per process [cores] | max joint error [rad] |',
                  '| --- | ---: | ---: | ---: | --- | ---: |']
        for layout, f in loop.items():
            if 'error' in f or 'on_time_fraction' not in f:
                lines.append(f"| {layout} | error: {str(f.get('error', f))[:80]} | | | | |")
                continue
            cpu = ', '.join(f'{k} {v:.2f}' for k, v in f['cpu'].items())
            lines.append(f"| {layout} | {100 * f['on_time_fraction']:.2f} % | "
                         f"{f['command_latency_p50_ms']:.2f} / {f['command_latency_p99_ms']:.2f}"
                         f" / {f['command_latency_max_ms']:.1f} | {f['ticks_recorded']:.0f} / "
                         f"{f['ticks_expected']:.0f} | {cpu} | {f['max_joint_error_rad']:.2e} |")
        lines.append('')
        c = loop.get('composed', {})
        ok = 'on_time_fraction' in c
        floors += [('composed: >= 99.5 % of periods on time',
                    f"{100 * c['on_time_fraction']:.2f} %" if ok else 'error',
                    c['on_time_fraction'] >= ON_TIME_FLOOR if ok else False),
                   ('composed: latency p99 < 1 ms',
                    f"{c['command_latency_p99_ms']:.2f} ms" if ok else 'error',
                    c['command_latency_p99_ms'] < P99_FLOOR_MS if ok else False),
                   ("composed: every joint within the paper's 0.075 rad",
                    f"{c['max_joint_error_rad']:.2e} rad" if ok else 'error',
                    c['max_joint_error_rad'] < TRACKING_FLOOR_RAD if ok else False)]
        pp = [p for p in ping or [] if p.get('layout') == 'processes' and 'error' not in p]
        proc = loop.get('processes', {})
        if pp and 'on_time_fraction' in proc:
            best = max(p['on_time_fraction'] for p in pp)
            floors.append(('processes: on time >= the two-process ping-pong',
                           f"{100 * proc['on_time_fraction']:.2f} % vs {100 * best:.1f} %",
                           proc['on_time_fraction'] >= best))
    rates = results.get('rates')
    if rates:
        lines += ['## 4. Highest rate with under 1 % of the periods missed', '',
                  '| layout | highest rate [Hz] | on time by rate |', '| --- | ---: | --- |']
        for layout, r in rates.items():
            sweep = ', '.join(f"{k} Hz: {'-' if v is None else f'{100 * v:.1f} %'}"
                              for k, v in r['on_time_by_rate'].items())
            lines.append(f"| {layout} | {r['highest_rate_hz'] or '< lowest'} | {sweep} |")
        lines.append('')
    lock = results.get('lockstep')
    if lock:
        lines += ['## 5. Lockstep: simulated seconds per wall-clock second', '',
                  '| layout | real-time factor | CPU per process [cores] |',
                  '| --- | ---: | --- |']
        for layout, f in lock.items():
            if 'error' in f:
                lines.append(f"| {layout} | error | {f['error'][:80]} |")
                continue
            cpu = ', '.join(f'{k} {v:.2f}' for k, v in f['cpu'].items())
            lines.append(f"| {layout} | {f['real_time_factor']:.2f} | {cpu} |")
        lines.append('')
        c = lock.get('composed', {})
        floors.append(('lockstep composed >= 1.0 x real time',
                       f"{c['real_time_factor']:.2f}" if 'real_time_factor' in c else 'error',
                       c.get('real_time_factor', 0.0) >= LOCKSTEP_FLOOR))
        r = lock.get('composed_recorded', {})
        floors.append(('lockstep composed, bag recorded (make run) >= 1.5 x real time',
                       f"{r['real_time_factor']:.2f}" if 'real_time_factor' in r else 'error',
                       r.get('real_time_factor', 0.0) >= RECORDED_LOCKSTEP_FLOOR))
    serial_results: dict[str, Any] = results.get('serial') or {}
    link = serial_results.get('link')
    if link:
        lines += ['## 6. The serial link (anat_mcu_emulator on a pty, a host streaming)', '',
                  'The emulator paces its STATE frames at the baud rate (10 bits a byte) and '
                  'ticks faster than the wire, so the UART is the limit; the host answers '
                  'each STATE with a COMMAND at once. Round trip: a COMMAND sent -> the '
                  'first STATE that echoes its seq (it waits for a tick and a frame).', '',
                  '| baud | joints | STATE / COMMAND [B] | STATE frames/s | wire limit/s | '
                  'of the wire | round trip p50 / p99 [ms] |',
                  '| ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
        for r in link:
            if 'error' in r:
                lines.append(f"| ? | | | error: {r['error']} | | | |")
                continue
            lines.append(f"| {r['baud']} | {r['joints']} | {r['state_bytes']} / "
                         f"{r['command_bytes']} | {r['states_per_s']:.0f} | "
                         f"{r['wire_limit_per_s']:.0f} | {100 * r['fraction_of_wire']:.1f} % | "
                         f"{r['round_trip_p50_ms']:.2f} / {r['round_trip_p99_ms']:.2f} |")
            floors.append((f"link at {r['baud']} baud >= 90 % of the wire limit",
                           f"{100 * r['fraction_of_wire']:.1f} %",
                           r['fraction_of_wire'] >= WIRE_FLOOR))
        lines += ['', 'The closed loop through it (`anat_experiment --plant emulator '
                  '--actuators ideal`, real time, 1 Mbaud, the bridge composed with the '
                  'controller, the emulator in its own process): a cycle is complete when '
                  "the state's command went out before the next state came.", '',
                  '| rate [Hz] | cycles complete | round trip p50 / p99 [ms] | dropped states | '
                  'CPU per process [cores] | max joint error [rad] |',
                  '| ---: | ---: | ---: | ---: | --- | ---: |']
        for rate, f in serial_results['closed_loop'].items():
            if 'on_time_fraction' not in f:
                lines.append(f"| {rate} | error: {str(f.get('error', f))[:80]} | | | | |")
                continue
            cpu = ', '.join(f'{k} {v:.2f}' for k, v in f['cpu'].items())
            lines.append(f"| {rate} | {100 * f['on_time_fraction']:.2f} % | "
                         f"{f['round_trip_p50_ms']:.2f} / {f['round_trip_p99_ms']:.2f} | "
                         f"{f['dropped_states']:.0f} | {cpu} | "
                         f"{f['max_joint_error_rad']:.2e} |")
        f500 = serial_results['closed_loop'].get('500', {})
        ok = 'on_time_fraction' in f500
        floors.append(('through the bridge at 500 Hz: >= 99 % of the cycles complete',
                       f"{100 * f500['on_time_fraction']:.2f} %" if ok else 'error',
                       f500['on_time_fraction'] >= 0.99 if ok else False))
        lines.append('')
    firmware = results.get('firmware')
    if firmware:
        lines += ['## 7. The C firmware under simavr (anat_firmware_sim, a host streaming)', '',
                  'The hub and five joint ATmega16s at 16 MHz, cycle for cycle, with the plant '
                  'at 4 kHz; the host answers each STATE with a COMMAND at once. Load: the '
                  "cycles a core was not asleep, at the firmware's 1 kHz tick. Lag: how far "
                  'the simulation fell behind the wall clock (real time only).', '',
                  '| mode | MCU cycles per wall second | simulated / wall | STATEs per wall '
                  'second | hub load | joint load (max) | lag mean / max [ms] |',
                  '| --- | ---: | ---: | ---: | ---: | ---: | ---: |']
        for mode, r in firmware.items():
            if 'error' in r:
                lines.append(f"| {mode} | error: {r['error'][:80]} | | | | | |")
                continue
            lines.append(f"| {mode} | {r['mcu_cycles_per_s'] / 1e6:.0f} M | "
                         f"{r['real_time_factor']:.2f} | {r['states_per_s']:.0f} | "
                         f"{100 * r['hub_load']:.0f} % | {100 * r['joint_load']:.0f} % | "
                         f"{r['lag_mean_ms']:.1f} / {r['lag_max_ms']:.1f} |")
        lines.append('')
        lockstep = firmware.get('lockstep', {})
        if 'hub_parts' in lockstep:
            parts, top = lockstep['hub_parts'], lockstep['hub_profile']
            lines += ["The hub's load by part (lockstep, from the harness's profile: "
                      'firmware_sim.HUB_PARTS; the study measured 74 % for its protocol '
                      'alone): ' + ', '.join(f'{name} {100 * f:.1f} %'
                                             for name, f in parts.items()) + '. Its largest '
                      'symbols: ' + ', '.join(f'{name} {100 * f:.1f} %'
                                              for name, f in top.items()) + '.', '']
    if floors:
        lines += ['## Floors', '', '| floor | this run | |', '| --- | ---: | --- |']
        lines += [f'| {name} | {value} | {_met(ok)} |' for name, value, ok in floors]
        lines.append('')
    return '\n'.join(lines)


