"""``anat_benchmark`` (``make bench``): what one tick costs, and what the loop holds.

Writes ``results.json`` and ``results.md`` to ``--out`` (default ``bench/``), from one run:

1. cores: the per-tick cost of the control-loop cores for the 5-joint and the 7-joint
   model, and of the hierarchical law on generated chains of 10, 20 and 30 joints, in
   microseconds and as ratios to one Pinocchio call (``rnea``, ``aba``) in the same run;
2. pingpong: the bare middleware's limit, a 1 kHz JointState ping-pong in one process
   and across two, on both executors;
3. loop: the closed loop in real time at 1 kHz per layout, as the plant saw it
   (periods answered on time, command latency), with the CPU of each process;
4. rates: the highest rate each layout holds with under 1 % of its periods missed;
5. lockstep: simulated seconds per wall-clock second, per layout;
6. serial: the link alone, a host streaming COMMANDs against ``anat_mcu_emulator`` on a
   pty at 115200 baud and 1 Mbaud: STATE frames per second against the wire limit
   computed from the frame sizes, and the command-to-state round trip.

Timings vary run to run on a shared machine: every figure is the median of repeats
with its spread; the cores are timed interleaved, and a ratio is the median over the
repeats of the ratio within each repeat. Not a test: no
threshold here fails anything; the floors are reported as met or not.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from anat_bringup.graph import LAYOUTS
from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator
from anat_control.laws import TorqueOutput, make_law
from anat_description.errors import AnatError
from anat_description.model import AnatModel, load_model
from anat_description.parameters import AnatParameters
from anat_description.urdf_builder import make_urdf
from anat_hw_bridge.firmware_sim import firmware_dir, harness_figures, hub_parts, hub_profile
from anat_hw_bridge.plant import Plant, PlantState
from anat_trajectory.rectangle import Rectangle, RectangleConfig

SECTIONS = ('cores', 'pingpong', 'loop', 'rates', 'lockstep', 'serial', 'firmware')
#: The floors of the issue that asked for this benchmark (as ratios where they are).
LAW_RATIO_FLOOR = 2.0  # law (inputs checked) <= 2 x (n x one rnea)
IK_FLOOR_US = 15.0
PLANT_RATIO_FLOOR = 2.0  # plant step <= 2 x (RK4 stages x sub-steps x one aba)
CHAIN30_FLOOR_US = 250.0
ON_TIME_FLOOR = 0.995  # composed, 1 kHz
P99_FLOOR_MS = 1.0
LOCKSTEP_FLOOR = 1.0  # composed, simulated s per wall s
WIRE_FLOOR = 0.9  # STATE frames per second / the wire's limit
#: The link's runs: (baud, the MCU's tick [us]), a tick faster than the wire at both, so
#: that the UART, not the tick, is the limit measured.
SERIAL_RUNS = ((115200, 1000), (1_000_000, 250))


# Cores --------------------------------------------------------------------------------
def gains_for(n: int) -> HierarchicalConfig:
    """The paper's gains for the 5-joint ANAT; for other chains joint 1's and joint 4's."""
    if n == len(HierarchicalConfig().kp):
        return HierarchicalConfig()
    return HierarchicalConfig((80.0,) + (25.0,) * (n - 1), (80.0,) + (12.0,) * (n - 1))


def _median_us(fn: Callable[[int], object], count: int) -> float:
    """The median time [us] of ``count`` calls ``fn(k)``, k = 0..count-1."""
    t = np.empty(count)
    for k in range(count):
        start = time.perf_counter_ns()
        fn(k)
        t[k] = (time.perf_counter_ns() - start) * 1e-3
    return float(np.median(t))


def time_rows(fns: dict[str, Callable[[int], object]], count: int, repeats: int
              ) -> tuple[dict[str, dict[str, float]], list[dict[str, float]]]:
    """Each row's median [us] per repeat, the rows interleaved within every repeat.

    Returns per row the median over the repeats and their spread, and the repeats
    themselves: a ratio of two rows is taken within a repeat, so that a moment when the
    machine is busy slows both of its terms.
    """
    for fn in fns.values():
        for k in range(min(200, count)):
            fn(k)
    runs = [{name: _median_us(fn, count) for name, fn in fns.items()} for _ in range(repeats)]
    rows = {name: {'us': float(np.median([r[name] for r in runs])),
                   'min_us': min(r[name] for r in runs),
                   'max_us': max(r[name] for r in runs)} for name in fns}
    return rows, runs


def ratio(runs: list[dict[str, float]], of: str, to: str, factor: float) -> float:
    """The median over the repeats of row ``of`` / (``factor`` x row ``to``)."""
    return float(np.median([r[of] / (factor * r[to]) for r in runs]))


def chain_model(joints: int) -> AnatModel:
    """An ANAT with ``joints`` active joints: the carriage and joints - 1 modules."""
    modules = joints - 1
    params = replace(AnatParameters(), n_modules=modules,
                     module_effort=tuple(np.linspace(20.0, 5.0, modules).tolist()),
                     module_damping=tuple(np.linspace(0.5, 0.2, modules).tolist()))
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as handle:
        handle.write(make_urdf(params))
    try:
        names = params.joint_names
        return load_model(handle.name, {names[-2]: 0.0, names[-1]: 0.0})
    finally:
        os.unlink(handle.name)


class CoreTick:
    """The loop's cores on ``anat`` along the default rectangle, ``count`` ticks of ``dt``.

    ``tick(k)``: one whole tick (the rectangle sample, the IK step, the checked law and
    its output stage, the plant step), with everything allocated beforehand.
    """

    def __init__(self, anat: AnatModel, count: int, dt: float = 1e-3) -> None:
        """The references along ``count`` + 300 ticks, the plant at the first."""
        self.model, self.n, self.dt = anat.model, anat.nq, dt
        self.rect = Rectangle(RectangleConfig(laps=100))
        self.ik = ClikIntegrator(anat)
        self.output = TorqueOutput(make_law('hierarchical', self.model, gains_for(self.n)),
                                   self.model)
        self.plant = Plant(self.model)
        s0 = self.rect.sample(0.0)
        self.refs = [self.ik.start(s0.x, s0.x_dot, s0.x_ddot)]
        self.samples = [self.rect.sample(k * dt) for k in range(count + 300)]
        for s in self.samples[1:]:
            self.refs.append(self.ik.step(self.refs[-1], s.x, s.x_dot, s.x_ddot, dt))
        self.state = PlantState(self.refs[0].q.copy(), self.refs[0].v.copy())

    def tick(self, k: int) -> None:
        """Tick ``k`` (0 <= k < count + 300)."""
        s = self.rect.sample(k * self.dt)
        r = self.ik.step(self.refs[k], s.x, s.x_dot, s.x_ddot, self.dt)
        command = self.output.compute(self.state.q, self.state.v, r.q, r.v, r.a)
        self.plant.step(self.state, command.tau, self.dt)


def tick_wall_us(seconds: float = 1.0, anat: AnatModel | None = None) -> float:
    """The mean wall-clock time of a whole tick of the cores, now, on this machine [us].

    Ticks in a loop for ``seconds`` of wall clock, beside whatever else the machine runs:
    the mean (wall time / ticks), not the median of the benchmark's rows, so that the time
    the process did not get the CPU (other processes, a host that steals the vCPU) counts.
    About 64 us on a quiet 2-core EPYC machine (``bench/results.md``); the real-time tests
    choose their rate from it (``ros_helpers.realtime_rate``).
    """
    cores = CoreTick(anat or load_model(), 1000)
    for k in range(50):
        cores.tick(k)
    ticks, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        k = ticks % 1000
        if k == 0:  # from the start of the references, the plant with them
            cores.state = PlantState(cores.refs[0].q.copy(), cores.refs[0].v.copy())
        cores.tick(k)
        ticks += 1
    return elapsed / ticks * 1e6


def core_rows(anat: AnatModel, count: int, repeats: int, dt: float = 1e-3
              ) -> dict[str, Any]:
    """The loop's cores on ``anat`` along the default rectangle, and the reference calls."""
    cores = CoreTick(anat, count, dt)
    model, n, plant, output = cores.model, cores.n, cores.plant, cores.output
    data, refs, samples, state, ik = (model.createData(), cores.refs, cores.samples,
                                      cores.state, cores.ik)
    q, v, zero = refs[0].q.copy(), refs[0].v.copy(), np.zeros(n)
    tau = output.compute(q, v, refs[1].q, refs[1].v, refs[1].a).tau

    fns: dict[str, Callable[[int], object]] = {
        'rnea': lambda k: pin.rnea(model, data, q, v, zero),
        'aba': lambda k: pin.aba(model, data, q, v, tau),
        'rectangle.sample': lambda k: cores.rect.sample(k * dt),
        'ik.step': lambda k: ik.step(refs[k], samples[k].x, samples[k].x_dot,
                                     samples[k].x_ddot, dt),
        'law, inputs checked': lambda k: output.raw(state.q, state.v, refs[k].q, refs[k].v,
                                                   refs[k].a),
        'torque output (law + clamp)': lambda k: output.compute(
            state.q, state.v, refs[k].q, refs[k].v, refs[k].a),
        'plant.step': lambda k: plant.step(state, tau, dt),
        'whole tick': cores.tick,
    }
    rows, runs = time_rows(fns, count, repeats)
    substeps = max(1, int(np.ceil(dt / plant.config.max_step - 1e-9)))
    return {
        'joints': n, 'rows': rows, 'plant_substeps': substeps,
        'law_ratio': ratio(runs, 'law, inputs checked', 'rnea', n),
        'plant_ratio': ratio(runs, 'plant.step', 'aba', 4 * substeps),
    }


def chain_rows(joints: int, count: int, repeats: int) -> dict[str, Any]:
    """The hierarchical law on a generated chain of ``joints`` joints, against its rnea."""
    anat = chain_model(joints)
    model, data, n = anat.model, anat.model.createData(), anat.nq
    rng = np.random.default_rng(joints)
    q_d = anat.neutral() + 0.1 * rng.normal(size=n)
    v_d, a_d = rng.normal(size=n), rng.normal(size=n)
    q, v = q_d + 0.01, v_d + 0.1
    output = TorqueOutput(make_law('hierarchical', model, gains_for(n)), model)
    rows, runs = time_rows({'rnea': lambda k: pin.rnea(model, data, q, v, a_d),
                            'law': lambda k: output.raw(q, v, q_d, v_d, a_d)}, count, repeats)
    return {'joints': n, 'rnea': rows['rnea'], 'law': rows['law'],
            'law_ratio': ratio(runs, 'law', 'rnea', n)}


def run_cores(quick: bool) -> dict[str, Any]:
    """Section 1."""
    count, repeats = (300, 2) if quick else (1000, 9)
    return {'anat5': core_rows(load_model(), count, repeats),
            'anat7': core_rows(load_model(locked={}), count, repeats),
            'chains': [chain_rows(j, count // 2 if j > 10 else count, repeats)
                       for j in (10, 20, 30)]}


# ROS runs -------------------------------------------------------------------------------
class Domains:
    """A fresh ROS_DOMAIN_ID per run, so that runs never see each other."""

    def __init__(self) -> None:
        """Start from a pid-based offset."""
        self.next = 110 + os.getpid() % 60

    def env(self) -> dict[str, str]:
        """The environment of one run: localhost only, its own domain."""
        self.next = 110 + (self.next - 109) % 120
        return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'ROS_DOMAIN_ID': str(self.next), 'PYTHONUNBUFFERED': '1'}


def run_json(args: list[str], env: dict[str, str], timeout: float) -> dict[str, Any]:
    """Run ``python -m args`` and return the JSON it printed last; {'error'} on failure."""
    try:
        result = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                                timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {'error': f'timed out after {timeout:g} s'}
    lines = [line for line in result.stdout.splitlines() if line.startswith('{')]
    if result.returncode != 0 or not lines:
        return {'error': (result.stderr or result.stdout)[-500:]}
    return json.loads(lines[-1])


def run_pingpong(quick: bool, domains: Domains) -> list[dict[str, Any]]:
    """Section 2."""
    seconds = 1.5 if quick else 5.0
    out = []
    for layout in ('composed', 'processes'):
        for executor in ('events', 'single'):
            out.append(run_json(['anat_bringup.pingpong_cli', '--layout', layout,
                                 '--executor', executor, '--seconds', str(seconds)],
                                domains.env(), 60.0 + seconds))
    return out


def lap_file(folder: Path, lap: float) -> Path:
    """A parameter file with a shorter lap and start delay."""
    path = folder / f'lap_{lap:g}.yaml'
    path.write_text(yaml.safe_dump({'/**/anat_rectangle_trajectory': {'ros__parameters': {
        'lap_duration': lap, 'start_delay': 0.5}}}), encoding='utf-8')
    return path


def experiment(folder: Path, domains: Domains, mode: str, layout: str, rate: float,
               lap: float, *extra: str) -> dict[str, Any]:
    """One ``anat_experiment`` run (``extra``: more options); its metrics.json, or {'error'}.

    Without a bag (``--no-bag``): the figures are those of the loop alone, as before the
    recorder existed; a recorder in real time takes a share of the same two cores.
    """
    out = folder / '_'.join((mode, layout, f'{rate:g}', *(e.strip('-') for e in extra)))
    args = ['anat_bringup.experiment_cli', '--mode', mode, '--layout', layout, '--rate',
            str(rate), '--laps', '1', '--params', str(lap_file(folder, lap)), '--out', str(out),
            '--no-bag', *extra]
    env = domains.env()
    try:
        result = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                                timeout=120.0 + 5 * lap, env=env)
    except subprocess.TimeoutExpired:
        return {'error': 'timed out'}
    metrics = out / 'metrics.json'
    if result.returncode != 0 or not metrics.exists():
        return {'error': result.stderr[-500:]}
    return json.loads(metrics.read_text(encoding='utf-8'))


def loop_figures(metrics: dict[str, Any]) -> dict[str, Any]:
    """The loop part of a real-time run's metrics."""
    if 'error' in metrics:
        return metrics
    return {**metrics.get('loop', {}), 'ticks_recorded': metrics['ticks'],
            'ticks_expected': metrics['expected_ticks'], 'cpu': metrics['cpu_fraction'],
            'max_joint_error_rad': max(metrics['max_abs_joint_error_rad'])}


#: The quick variant's closed loop runs at this rate [Hz], not 1 kHz: it is a smoke test
#: of the machinery on whatever machine runs it, and one process per node at 1 kHz
#: starves the reference pipeline of a slow 2-core machine (the controller then holds
#: the whole run and there is no tracking to measure).
QUICK_LOOP_RATE = 250.0


def run_loop(quick: bool, folder: Path, domains: Domains) -> dict[str, Any]:
    """Section 3 (at QUICK_LOOP_RATE in the quick variant)."""
    lap, rate = (2.0, QUICK_LOOP_RATE) if quick else (8.0, 1000.0)
    return {layout: {**loop_figures(experiment(folder, domains, 'realtime', layout, rate,
                                               lap)), 'rate_hz': rate}
            for layout in LAYOUTS}


def run_rates(quick: bool, folder: Path, domains: Domains) -> dict[str, Any]:
    """Section 4: the highest rate of a sweep with < 1 % of the periods missed."""
    rates = (500.0, 1000.0) if quick else (500.0, 750.0, 1000.0, 1250.0, 1500.0, 2000.0)
    out: dict[str, Any] = {}
    for layout in LAYOUTS:
        sweep = {}
        for rate in rates:
            figures = loop_figures(experiment(folder, domains, 'realtime', layout, rate, 2.0))
            sweep[f'{rate:g}'] = figures.get('on_time_fraction')
        held = [float(r) for r, f in sweep.items() if f is not None and f >= 0.99]
        out[layout] = {'on_time_by_rate': sweep, 'highest_rate_hz': max(held, default=None)}
    return out


def run_lockstep(quick: bool, folder: Path, domains: Domains) -> dict[str, Any]:
    """Section 5."""
    lap = 2.0 if quick else 8.0
    out = {}
    for layout in LAYOUTS:
        metrics = experiment(folder, domains, 'lockstep', layout, 1000.0, lap)
        out[layout] = metrics if 'error' in metrics else {
            'real_time_factor': metrics['real_time_factor'], 'cpu': metrics['cpu_fraction'],
            'ticks': metrics['ticks'], 'expected_ticks': metrics['expected_ticks']}
    return out


# Report -------------------------------------------------------------------------------
def stop_process(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """SIGTERM, then SIGKILL after ``timeout`` [s]; waits for it."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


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
    QUICK_LOOP_RATE and 500 Hz; on a loaded CI machine, 7 x slower than quiet, 500 Hz
    never tracked and 1 kHz did not finish).
    """
    lap = 2.0 if quick else 8.0
    rates = (QUICK_LOOP_RATE, 500.0) if quick else (500.0, 1000.0)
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
    seconds = 2.0 if quick else 10.0
    return {mode: firmware_run(folder, mode, seconds) for mode in ('lockstep', 'realtime')}


def link_runs(quick: bool, folder: Path) -> list[dict[str, Any]]:
    """The link at each of SERIAL_RUNS, medians over repeats."""
    out = []
    for baud, period in SERIAL_RUNS:
        runs = [serial_run(folder, baud, period, 1.0 if quick else 3.0)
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
                    c['command_latency_p99_ms'] < P99_FLOOR_MS if ok else False)]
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


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_benchmark``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--out', type=Path, default=Path('bench'),
                        help='folder for results.json and results.md (default bench/)')
    parser.add_argument('--quick', action='store_true',
                        help='fewer calls and shorter runs: a smoke test, not figures')
    parser.add_argument('--sections', default=','.join(SECTIONS),
                        help=f'comma-separated subset of {",".join(SECTIONS)}')
    args = parser.parse_args(argv)
    sections = [s for s in args.sections.split(',') if s]
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        parser.error(f'unknown sections {sorted(unknown)}; choose from {list(SECTIONS)}')
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {'machine': machine(), 'quick': args.quick}
    domains = Domains()
    with tempfile.TemporaryDirectory(prefix='anat_bench_') as tmp:
        folder = Path(tmp)
        steps: dict[str, Callable[[], Any]] = {
            'cores': lambda: run_cores(args.quick),
            'pingpong': lambda: run_pingpong(args.quick, domains),
            'loop': lambda: run_loop(args.quick, folder, domains),
            'rates': lambda: run_rates(args.quick, folder, domains),
            'lockstep': lambda: run_lockstep(args.quick, folder, domains),
            'serial': lambda: run_serial(args.quick, folder, domains),
            'firmware': lambda: run_firmware(args.quick, folder),
        }
        for name in SECTIONS:
            if name in sections:
                start = time.monotonic()
                print(f'anat_benchmark: {name} ...', file=sys.stderr, flush=True)
                results[name] = steps[name]()
                print(f'anat_benchmark: {name} done in {time.monotonic() - start:.0f} s',
                      file=sys.stderr, flush=True)
    (args.out / 'results.json').write_text(json.dumps(results, indent=2) + '\n',
                                           encoding='utf-8')
    text = markdown(results)
    (args.out / 'results.md').write_text(text, encoding='utf-8')
    print(text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
