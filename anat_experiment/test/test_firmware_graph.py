"""The experiment through the C firmware under simavr.

controller -> bridge -> pty -> hub ATmega16 -> SPI -> five joint ATmega16s -> PWM ->
motors -> encoders -> back.
"""

from __future__ import annotations

import json
import os
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import yaml

from anat_description.model import load_model
from anat_hw_bridge.actuator import Actuator, anat_drives
from anat_hw_bridge.firmware_sim import (
    F_CPU,
    TRACE_COLUMNS,
    command_loss,
    command_loss_failures,
    harness_figures,
    read_trace,
)

from ros_helpers import (
    HERE,
    experiment,
    kill,
    new_domain_id,
    node_args,
    processes_mentioning,
    started,
    stop,
    wait_for,
)


def _stall_the_bridge(out: Path, seconds: float, stalled: list[float]) -> None:
    """SIGSTOP the run's bridge process for ``seconds`` of wall clock, 2 s into its trace.

    The process is the one whose command line names the bridge node and the run's
    folder. SIGCONT always follows. Appends the MCU time [s] the trace had reached.
    """
    trace = out / 'firmware_trace.csv'
    deadline = time.monotonic() + 300.0
    while time.monotonic() < deadline:
        lines = trace.read_text().splitlines() if trace.exists() else []
        reached = int(lines[-2].split(',')[0]) / F_CPU if len(lines) > 1 else 0.0  # whole
        pids = [pid for pid, args in processes_mentioning(str(out))
                if 'graph_cli' in args and 'anat_serial_bridge' in args]
        if reached >= 2.0 and pids:
            os.kill(pids[0], signal.SIGSTOP)
            try:
                time.sleep(seconds)
            finally:
                os.kill(pids[0], signal.SIGCONT)
            stalled.append(reached)
            return
        time.sleep(0.2)


def test_lockstep_through_the_firmware_tracks_the_rectangle_the_same_twice(tmp_path):
    """``anat_experiment --plant firmware``, lockstep, the default rectangle, twice.

    Within the paper's 0.075 rad on every joint (measured: 0.041 rad on joint 5, 4.6e-4 m
    on joint 1; the emulator's realistic chain: 0.039 rad and 4.0e-5 m: the firmware
    applies a command two ticks after the state it answers, where the emulator in
    lockstep applies it at once). Every tick came; at every physics step of the run the
    firmware's encoder count is the plant's; the harness replayed every edge; the bag and
    the figures are there as with the other plants. A second run at the same time, on
    another domain, the two sharing the machine (each interleaved with the other as it
    happens), and with its bridge's process stopped (SIGSTOP) for 3 s mid-motion, as a
    loaded machine may stall one, gives the same errors and, over the experiment, the
    same trace of every joint MCU, step for step (the runs end where each graph
    stopped): lockstep time waits for a live host however long it takes.
    """
    outs = [tmp_path / f'run{k}' for k in range(2)]
    stalled: list[float] = []
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = [pool.submit(experiment, out, new_domain_id(), '--mode', 'lockstep',
                               '--plant', 'firmware', bag=k == 0, timeout=600.0)
                   for k, out in enumerate(outs)]
        pool.submit(_stall_the_bridge, outs[1], 3.0, stalled)
    runs = []
    for out, future in zip(outs, futures, strict=True):
        run, metrics = future.result()
        assert run.returncode == 0, run.stdout + run.stderr
        runs.append((out, metrics, read_trace(out / 'firmware_trace.csv')))
    out, metrics, (t, cols) = runs[0]
    assert stalled and 2.0 <= stalled[0] < metrics['duration_s'], stalled  # mid-motion
    assert metrics['plant'] == 'firmware' and metrics['control_rate_hz'] == 1000.0
    assert max(metrics['max_abs_joint_error_rad']) < 0.075, metrics
    assert metrics['ticks'] == metrics['expected_ticks']
    fw, replayed, plant = (cols[:, :, TRACE_COLUMNS.index(name)] for name in
                           ('firmware_count', 'replayed_count', 'plant_count'))
    assert np.array_equal(fw, replayed)
    assert np.array_equal(replayed[1:], plant[:-1])  # each step replays the last's count
    figures = harness_figures((out / 'logs' / 'anat_firmware_sim.log').read_text())
    assert sum(figures['encoder_overruns']) == 0, figures
    assert (out / 'bag' / 'metadata.yaml').exists() and (out / 'report.md').exists()
    _, again, (t_again, cols_again) = runs[1]
    for key in ('max_abs_joint_error_rad', 'rms_joint_error_rad', 'max_workspace_error_m',
                'rms_workspace_error_m', 'ticks'):
        assert again[key] == metrics[key], (key, again[key], metrics[key])
    steps = min(len(t), len(t_again))
    assert t[steps - 1] > metrics['duration_s'], (steps, metrics['duration_s'])
    assert np.array_equal(t[:steps], t_again[:steps])
    assert np.array_equal(cols[:steps], cols_again[:steps])


def test_killing_the_bridge_mid_run_every_joint_holds_within_its_timeout(tmp_path):
    """kill -9 the bridge node mid-run: every joint MCU holds within its timeout.

    The firmware under simavr in lockstep, the bridge node on its pty, and a stand-in
    controller answering each joint_states with joint 1's weight (62.8 N) and no torque
    on the modules. After 400 answered states the bridge is killed: the harness takes the
    host for gone as its pty closes and lets time run on at the wall clock's pace; the
    hub's watchdog trips after 100 ms of MCU time and every joint takes its command-loss
    reaction (``hold``) within 3 ms more; joint 1 moves less than 1 mm.
    """
    domain = new_domain_id()
    link, trace = tmp_path / 'mcu', tmp_path / 'trace.csv'
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/**/anat_serial_bridge': {'ros__parameters': {
        'port': str(link), 'mode': 'lockstep'}}}))
    anat = load_model()
    weight = [62.784, 0.0, 0.0, 0.0, 0.0]  # [N, N.m] joint 1 carries the trunk
    with ExitStack() as stack:
        firmware = stack.enter_context(started(
            ['-m', 'anat_hw_bridge.firmware_sim', '--mode', 'lockstep', '--link', str(link),
             '--trace', str(trace)], domain, tmp_path / 'firmware.log'))
        wait_for(link.exists, 60.0, 'the firmware simulation to link its pty')
        answering = tmp_path / 'answer.log'
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'answer', json.dumps(weight),
                                     '400'], domain, answering))
        bridge = stack.enter_context(started(node_args(
            'anat_hw_bridge.serial_bridge_node', '--params-file', str(params)), domain,
            tmp_path / 'bridge.log'))
        wait_for(lambda: 'answering' in answering.read_text(), 180.0,
                 'the bridge to carry 400 answered states')
        kill(bridge)
        # Gone as its pty closed, then MCU time at the wall clock's pace (or slower, on a
        # loaded machine): wait for 0.6 s of it in the trace (a row each 250 us step).
        rows_at_kill = len(trace.read_text().splitlines())
        wait_for(lambda: len(trace.read_text().splitlines()) >= rows_at_kill + 2400, 120.0,
                 '0.6 s of MCU time after the bridge was killed')
        stop(firmware)  # it prints its figures as it ends
    figures = harness_figures((tmp_path / 'firmware.log').read_text())
    assert figures['host_gone_s'] > 0.4, figures
    loss = command_loss(trace, figures['host_gone_s'],
                        Actuator(anat_drives(anat.prismatic())).counts_per_unit)
    print('after the bridge was killed:', loss)
    assert not command_loss_failures(loss), (command_loss_failures(loss), loss)
