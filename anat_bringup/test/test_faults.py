"""Fault injection on the real-time graph: one process per node, real DDS, kill -9.

A probe process follows the plant's true state and /diagnostics, each sample stamped
with its arrival on CLOCK_MONOTONIC (shared by every process of the machine), so the
test lines them up with the moment it killed a node.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from anat_bringup.graph import CONTROLLER, NODES, PLANT, plan_graph
from anat_description.model import load_model

from ros_helpers import HERE, new_domain_id, node_args, probe, started

RATE = 500.0  # [Hz] light enough for a loaded CI machine, one process per node
COMMAND_TIMEOUT = 0.1  # [s] the plant's default
SETTLED = 0.25  # [s] after a kill: the timeout, the transport and a margin
#: The largest change from one command to the next (the controller's max_torque_step)
#: when the safe state is entered or left, or a restarted controller takes over: 2 % of
#: each joint's effort limit (5 N on joint 1; tracking itself moves it by about 0.4 N).
STEP_BOUND = 0.02
EFFORT_LIMIT = load_model().model.effortLimit


def graph_files(tmp_path: Path, reaction: str) -> list[str]:
    """The ROS arguments of every node: a long run of short laps, the plant's reaction."""
    laps = tmp_path / 'laps.yaml'
    laps.write_text(yaml.safe_dump({
        '/**/anat_rectangle_trajectory': {'ros__parameters': {'lap_duration': 4.0,
                                                              'start_delay': 0.5}},
        '/**/anat_mock_plant': {'ros__parameters': {'on_command_loss': reaction}}}))
    plan = plan_graph('realtime', rate=RATE, laps=50, params_file=laps)
    generated = tmp_path / 'graph.yaml'
    generated.write_text(yaml.safe_dump(plan.parameter_file()))
    return ['--params-file', str(laps), '--params-file', str(generated)]


def samples(path: Path) -> list[dict[str, Any]]:
    """The probe's lines so far (a last line still being written is left out)."""
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')


def status_since(path: Path, node: str, since: float, text: str,
                 level: int | None = None) -> bool:
    """Whether ``node`` reported a status containing ``text`` (at ``level``) after ``since``."""
    return any(s['t'] > since and node in s['name'] and text in s['message']
               and (level is None or s['level'] == level)
               for s in samples(path) if 'name' in s)


def joint1_after(path: Path, since: float, until: float) -> list[float]:
    """The true position of joint 1 [m] between the two monotonic times."""
    return [s['q'][0] for s in samples(path) if 'q' in s and since <= s['t'] <= until]


def kill(proc: subprocess.Popen) -> float:
    """kill -9 the process group; the monotonic time of the kill."""
    t = time.monotonic()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10.0)
    return t


def start_tracking(stack: ExitStack, args: list[str], domain: int, follow: Path, log: Path,
                   deaf: list[str]) -> tuple[subprocess.Popen, float]:
    """Start a controller and wait until it tracks; its process and its start time.

    A controller that has heard no joint_states 30 s after its start (it says 'waiting
    for joint_states') is killed and started again, once, and noted in ``deaf``: on
    Fast DDS, after several kill -9 in a row, a restarted node sometimes never receives
    the plant's topic (over shared memory and over UDPv4 alike). The safety the test
    checks does not depend on it: the drive holds meanwhile.
    """
    for attempt in range(2):
        started_at = time.monotonic()
        proc = stack.enter_context(started(args, domain, log.with_suffix(f'.{attempt}.log')))
        try:
            wait_for(lambda since=started_at: status_since(
                follow, CONTROLLER, since, 'hierarchical control'), 30.0, f'{log.stem} to track')
            return proc, started_at
        except AssertionError:
            heard = not status_since(follow, CONTROLLER, started_at, 'waiting for joint_states')
            deaf.append(f'{log.stem}: {"no report" if heard else "heard no joint_states"}')
            kill(proc)
    raise AssertionError(f'{log.stem} did not track in two starts: {deaf}')


@pytest.mark.parametrize('reaction, kills', [('hold', 10), ('zero', 1)])
def test_killed_controller_leaves_the_robot_to_the_drive(tmp_path, reaction, kills):
    """kill -9 the controller mid-lap: with 'hold' joint 1 stays within 1 mm, ten times.

    Each time the controller is restarted; it takes over from the drive's hold without a
    torque step above STEP_BOUND (it blends from the measured state onto the reference
    that moved on meanwhile) and tracks again before the next kill. With 'zero' joint 1
    falls, which is why it is not the default. At the end the plant is killed: the
    controller reports the lost state as an ERROR in /diagnostics.
    """
    domain = new_domain_id()
    ros_args = graph_files(tmp_path, reaction)
    follow = tmp_path / 'follow.jsonl'
    modules = {node.name: node.module for node in NODES}
    controller_args = node_args(modules[CONTROLLER], *ros_args)
    deaf: list[str] = []
    with ExitStack() as stack:
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                    domain, tmp_path / 'probe.log'))
        time.sleep(1.5)  # the probe is up before the nodes announce themselves
        others = {name: stack.enter_context(started(node_args(module, *ros_args), domain,
                                                    tmp_path / f'{name}.log'))
                  for name, module in modules.items() if name != CONTROLLER}
        for k in range(kills):
            controller, started_at = start_tracking(stack, controller_args, domain, follow,
                                                    tmp_path / f'controller_{k}', deaf)
            wait_for(lambda: bool(joint1_after(follow, time.monotonic() - 0.3, time.monotonic())),
                     20.0, 'the true state to reach the probe')
            time.sleep(0.5)  # mid-lap
            if k > 0:  # the restarted controller took over from the drive's hold
                bound = STEP_BOUND * EFFORT_LIMIT + 1e-9
                handover = takeover_step(follow, started_at)
                assert np.all(handover <= bound), (k, handover)
                steps = effort_steps(follow, started_at, time.monotonic())
                assert np.all(steps <= bound), (k, steps)
            t_kill = kill(controller)
            time.sleep(1.2)
            before = joint1_after(follow, t_kill - 0.1, t_kill)
            after = joint1_after(follow, t_kill + SETTLED, t_kill + 1.2)
            assert before and after, f'no true states around kill {k}'
            if reaction == 'hold':
                assert max(after) - min(after) < 1e-3, (k, min(after), max(after))
                wait_for(lambda since=t_kill: status_since(  # diagnostics come at 1 Hz
                    follow, PLANT, since, "on_command_loss 'hold' engaged"), 3.0,
                    f'the plant to report its hold (kill {k})')
            else:
                assert before[-1] - min(after) > 0.02, (before[-1], min(after))
        if reaction == 'hold':
            start_tracking(stack, controller_args, domain, follow,
                           tmp_path / 'controller_last', deaf)
            t_kill = kill(others[PLANT])
            wait_for(lambda: status_since(follow, CONTROLLER, t_kill, 'joint_states lost',
                                          level=2), 3.0, 'the controller to report')
    print(f'restarts that heard nothing and were started again: {len(deaf)} {deaf}')
    assert len(deaf) <= 2, deaf


def effort_steps(path: Path, since: float, until: float) -> np.ndarray:
    """Per joint, the largest change from one effort_command to the next.

    (The applied torque may step by several of these when commands bunch up behind a
    stall of the loop: the plant applies the newest.)
    """
    efforts = np.array([s['c'][:5] for s in samples(path)
                        if 'c' in s and since <= s['t'] <= until])
    return np.abs(np.diff(efforts, axis=0)).max(axis=0)


def takeover_step(path: Path, since: float) -> np.ndarray:
    """|first command after ``since`` - the torque the plant applied just before it|."""
    got = samples(path)
    first = next(s for s in got if 'c' in s and s['t'] > since)
    applied = [s['e'][:5] for s in got if 'e' in s and since < s['t'] < first['t']]
    assert applied, 'no applied torque seen before the first command'
    return np.abs(np.array(first['c'][:5]) - np.array(applied[-1]))


def estop(domain: int, on: bool) -> float:
    """Call the controller's e-stop service; the monotonic time of its answer."""
    result = probe(domain, 'estop', 'true' if on else 'false')
    assert result.returncode == 0, result.stderr
    answer = json.loads(result.stdout.strip().splitlines()[-1])
    assert answer.get('success'), answer
    return float(answer['t'])


def test_emergency_stop_holds_and_reset_resumes_without_a_torque_step(tmp_path):
    """E-stop mid-lap: the safe hold carries joint 1; reset: tracking resumes smoothly.

    The safe state is latched (an ERROR in /diagnostics) until the explicit reset;
    after it the applied torque changes by no more than it does while tracking.
    """
    domain = new_domain_id()
    ros_args = graph_files(tmp_path, 'hold')
    follow = tmp_path / 'follow.jsonl'
    with ExitStack() as stack:
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                    domain, tmp_path / 'probe.log'))
        time.sleep(1.5)
        t0 = time.monotonic()
        for node in NODES:
            stack.enter_context(started(node_args(node.module, *ros_args), domain,
                                        tmp_path / f'{node.name}.log'))
        wait_for(lambda: status_since(follow, CONTROLLER, t0, 'hierarchical control'), 90.0,
                 'the controller to track')
        time.sleep(1.0)
        tracking = effort_steps(follow, time.monotonic() - 1.0, time.monotonic())
        t_stop = estop(domain, True)
        wait_for(lambda: status_since(follow, CONTROLLER, t_stop, 'emergency stop latched',
                                      level=2), 3.0, 'the e-stop report')
        time.sleep(1.0)
        held = joint1_after(follow, t_stop + 0.3, time.monotonic())
        t_reset = estop(domain, False)
        wait_for(lambda: status_since(follow, CONTROLLER, t_reset, 'hierarchical control'),
                 5.0, 'tracking after the reset')
        time.sleep(1.0)
        resumed = effort_steps(follow, t_reset - 0.05, time.monotonic())
        stopping = effort_steps(follow, t_stop - 0.05, t_stop + 0.3)
    assert held and max(held) - min(held) < 1e-3
    bound = STEP_BOUND * EFFORT_LIMIT + 1e-9
    assert np.all(stopping <= bound), (stopping, bound)
    assert np.all(resumed <= bound), (resumed, bound, tracking)
