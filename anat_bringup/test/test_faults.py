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

import pytest
import yaml

from anat_bringup.graph import CONTROLLER, NODES, PLANT, plan_graph

from ros_helpers import HERE, new_domain_id, node_args, started

RATE = 500.0  # [Hz] light enough for a loaded CI machine, one process per node
COMMAND_TIMEOUT = 0.1  # [s] the plant's default
SETTLED = 0.25  # [s] after a kill: the timeout, the transport and a margin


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


@pytest.mark.parametrize('reaction, kills', [('hold', 10), ('zero', 1)])
def test_killed_controller_leaves_the_robot_to_the_drive(tmp_path, reaction, kills):
    """kill -9 the controller mid-lap: with 'hold' joint 1 stays within 1 mm, ten times.

    Each time the controller is restarted and tracks again before the next kill. With
    'zero' joint 1 falls, which is why it is not the default. At the end the plant is
    killed: the controller reports the lost state as an ERROR in /diagnostics.
    """
    domain = new_domain_id()
    ros_args = graph_files(tmp_path, reaction)
    follow = tmp_path / 'follow.jsonl'
    modules = {node.name: node.module for node in NODES}
    with ExitStack() as stack:
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                    domain, tmp_path / 'probe.log'))
        time.sleep(1.5)  # the probe is up before the nodes announce themselves
        others = {name: stack.enter_context(started(node_args(module, *ros_args), domain,
                                                    tmp_path / f'{name}.log'))
                  for name, module in modules.items() if name != CONTROLLER}
        for k in range(kills):
            started_at = time.monotonic()
            controller = stack.enter_context(started(
                node_args(modules[CONTROLLER], *ros_args), domain,
                tmp_path / f'controller_{k}.log'))
            wait_for(lambda since=started_at: status_since(follow, CONTROLLER, since,
                                                           'hierarchical control'),
                     90.0, f'the controller to track (start {k})')
            time.sleep(0.5)  # mid-lap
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
            controller = stack.enter_context(started(
                node_args(modules[CONTROLLER], *ros_args), domain,
                tmp_path / 'controller_last.log'))
            started_at = time.monotonic()
            wait_for(lambda: status_since(follow, CONTROLLER, started_at,
                                          'hierarchical control'), 90.0, 'the controller')
            t_kill = kill(others[PLANT])
            wait_for(lambda: status_since(follow, CONTROLLER, t_kill, 'joint_states lost',
                                          level=2), 3.0, 'the controller to report')
