"""Fault injection on the real-time graph: one process per node, real DDS, kill -9.

A probe process follows the plant's true state and /diagnostics, each sample stamped
with its arrival on CLOCK_MONOTONIC (shared by every process of the machine), so the
test lines them up with the moment it killed a node.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from anat_bringup.graph import CONTROLLER, IK, NODES, PLANT, plan_graph
from anat_description.model import load_model

from ros_helpers import (
    HERE,
    joint1_after,
    kill,
    margin,
    new_domain_id,
    node_args,
    probe,
    samples,
    started,
    starving,
    status_since,
    wait_for,
    wait_probe_ready,
    wait_samples,
)

#: [Hz] one process per node. These tests check the reactions to faults, which must hold
#: however slow the host is, not the loop's timing: make bench does.
RATE = 250.0
COMMAND_TIMEOUT = 0.1  # [s] the plant's default
SETTLED = 0.25  # [s] after a kill: the timeout, the transport and a margin
AFTER_S = 0.9  # [s] of the plant's states after SETTLED that show the drive's reaction
#: [s] of the plant's states after the controller reports its hold (it reports at once):
#: the hold's controlled stop of the moving robot, before joint 1 is held.
HOLD_SETTLE_S = 0.5
#: [s] a SIGSTOP of the controller: longer than every timeout of the loop (the plant's
#: command_timeout 0.1 s, the controller's state_timeout 0.05 s and reference_timeout).
STALL_S = 2.0
#: [s] a restarted controller hears joint_states and joint_reference within this, every
#: time (the profile of anat_ros_util.discovery announces each participant every 0.25 s).
HEARD_WITHIN = 1.0
#: [s] the same with HOGS busy processes beside the graph: an endpoint-discovery message
#: the starved receiver dropped (it arrived before it knew the sender) is sent again at
#: the sender's next heartbeat, which Fast DDS 2.14 fixes at 1 s (EDPSimple.cpp,
#: edp_heartbeat_period): one announcement, one such repair and a margin.
HEARD_WITHIN_STARVED = 0.25 + 1.0 + 0.75
#: [s] the controller's state_timeout (its default): a lost state is reported at the first
#: tick after it, or at the latest with the next 1 Hz report.
STATE_TIMEOUT = 0.05
#: The largest change from one command to the next (the controller's max_torque_step)
#: when the safe state is entered or left, or a restarted controller takes over: 2 % of
#: each joint's effort limit (5 N on joint 1; tracking itself moves it by about 0.4 N).
STEP_BOUND = 0.02
EFFORT_LIMIT = load_model().model.effortLimit


#: Laps of 4 s: the motion outlasts each test several times over (50 for the tests that
#: kill a node again and again and for the battery, 15 for one fault). The IK checks
#: the whole plan before the first point, and a restarted IK the rest of it: 20 000
#: points of 200 s take it seconds, so the plan is no longer than its test needs.
LONG_LAPS = 50
SHORT_LAPS = 15


def graph_files(tmp_path: Path, reaction: str, rate: float, laps: int) -> list[str]:
    """The ROS arguments of every node: ``laps`` short laps, the plant's reaction."""
    laps_file = tmp_path / 'laps.yaml'
    laps_file.write_text(yaml.safe_dump({
        '/**/anat_rectangle_trajectory': {'ros__parameters': {'lap_duration': 4.0,
                                                              'start_delay': 2.0}},
        '/**/anat_mock_plant': {'ros__parameters': {'on_command_loss': reaction}}}))
    plan = plan_graph('realtime', rate=rate, laps=laps, params_file=laps_file)
    generated = tmp_path / 'graph.yaml'
    generated.write_text(yaml.safe_dump(plan.parameter_file()))
    return ['--params-file', str(laps_file), '--params-file', str(generated)]


def start_tracking(stack: ExitStack, args: list[str], domain: int, follow: Path, log: Path
                   ) -> tuple[subprocess.Popen, float]:
    """Start a node and wait until the controller tracks; its process and its start time.

    One start, one overall timeout: 60 s covers the IK's first check of a 200 s plan.
    """
    started_at = time.monotonic()
    proc = stack.enter_context(started(args, domain, log.with_suffix('.log')))
    wait_for(lambda: status_since(follow, CONTROLLER, started_at, 'hierarchical control'),
             60.0, f'{log.stem} to track')
    return proc, started_at


def heard_after(follow: Path, since: float) -> dict[str, float]:
    """How long the controller started after ``since`` took to hear each loop topic [s].

    From its first report in /diagnostics that has heard both (it reports when its loop
    changes state, and once a second): on its own steady clock, from its start.
    """
    keys = [f'{topic}_heard_after_s' for topic in ('joint_states', 'joint_reference')]

    def report() -> dict[str, Any] | None:
        return next((s for s in samples(follow) if 'name' in s and s['rx'] > since
                     and CONTROLLER in s['name']
                     and all(s['values'].get(k, 'none') != 'none' for k in keys)), None)
    wait_for(lambda: report() is not None, 10.0, 'a report of the restarted controller '
             'that has heard joint_states and joint_reference')
    values = report()['values']  # type: ignore[index]
    return {topic: float(values[k]) for topic, k in zip(('joint_states', 'joint_reference'),
                                                        keys, strict=True)}


@pytest.mark.parametrize('reaction, kills, starved', [
    pytest.param('hold', 20, False, id='hold-20-quiet'),
    pytest.param('hold', 3, True, id='hold-3-starved'),
    pytest.param('zero', 1, False, id='zero-1-quiet')])
def test_killed_controller_leaves_the_robot_to_the_drive(tmp_path, reaction, kills, starved):
    """kill -9 the controller mid-lap: with 'hold' joint 1 stays within 1 mm, 20 times.

    Each time the controller is restarted; it hears joint_states and joint_reference
    within HEARD_WITHIN of its start (HEARD_WITHIN_STARVED starved), takes over from
    the drive's hold without a torque step above STEP_BOUND (it blends from the
    measured state onto the reference that moved on meanwhile) and tracks again before
    the next kill. With 'zero' joint 1 falls, which is why it is not the default. At
    the end the plant is killed: the controller reports the lost state as an ERROR in
    /diagnostics. ``starved``: with HOGS busy processes beside the graph (rule 3), the
    same assertions.
    """
    domain = new_domain_id()
    rate = RATE
    ros_args = graph_files(tmp_path, reaction, rate, LONG_LAPS)
    follow = tmp_path / 'follow.jsonl'
    modules = {node.name: node.module for node in NODES}
    controller_args = node_args(modules[CONTROLLER], *ros_args)
    heard: list[dict[str, float]] = []
    heard_within = HEARD_WITHIN_STARVED if starved else HEARD_WITHIN
    with ExitStack() as stack:
        if starved:
            stack.enter_context(starving())
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                    domain, tmp_path / 'probe.log'))
        wait_probe_ready(follow)
        others = {name: stack.enter_context(started(node_args(module, *ros_args), domain,
                                                    tmp_path / f'{name}.log'))
                  for name, module in modules.items() if name != CONTROLLER}
        for k in range(kills):
            controller, started_at = start_tracking(stack, controller_args, domain, follow,
                                                    tmp_path / f'controller_{k}')
            if k > 0:  # a restart into the running graph
                heard.append(heard_after(follow, started_at))
                margin('heard the loop after a restart', max(heard[-1].values()), heard_within)
                assert max(heard[-1].values()) < heard_within, (k, heard[-1])
            wait_samples(follow, time.monotonic(), int(0.5 * rate), 'the lap (mid-lap)')
            if k > 0:  # the restarted controller took over from the drive's hold
                bound = STEP_BOUND * EFFORT_LIMIT + 1e-9
                handover = takeover_step(follow, started_at)
                margin('takeover step', handover, bound)
                assert np.all(handover <= bound), (k, handover)
                # From its first report of tracking on: its tracking commands are
                # step-bounded. (Before it, a safe hold it entered while the robot
                # moved changes its torque as fast as its PD stops the robot, 15 N a
                # period at 0.2 m/s: the hold's ramp is bounded, its feedback is not.)
                tracked = min(s['rx'] for s in samples(follow) if 'name' in s
                              and s['rx'] > started_at and CONTROLLER in s['name']
                              and 'hierarchical control' in s['message'])
                steps = effort_steps(follow, tracked, time.monotonic(), rate)
                margin('command step while tracking', steps, bound)
                assert np.all(steps <= bound), (k, steps)
            # Joint 1 off its lower stop (0.22-0.30 m on this lap): with 'zero' a stall of
            # the loop before the kill lets it fall onto the stop, where it cannot fall
            # further and the kill would show nothing.
            wait_for(lambda: min(joint1_after(follow, time.monotonic() - 0.3, time.monotonic())
                                 or [0.0]) > 0.1, 30.0, f'joint 1 off its lower stop (kill {k})')
            t_kill = kill(controller)
            before = joint1_after(follow, t_kill - 0.1, t_kill)
            after = [s['q'][0] for s in wait_samples(follow, t_kill + SETTLED,
                                                     int(AFTER_S * rate),
                                                     f'the true state after kill {k}')]
            assert before, f'no true states before kill {k}'
            if reaction == 'hold':
                margin("joint 1 in the drive's hold", max(after) - min(after), 1e-3)
                assert max(after) - min(after) < 1e-3, (k, min(after), max(after))
                wait_for(lambda since=t_kill: status_since(  # reported as it engages
                    follow, PLANT, since, "on_command_loss 'hold' engaged"), 3.0,
                    f'the plant to report its hold (kill {k})')
            else:
                assert before[-1] - min(after) > 0.02, (before[-1], min(after))
        if reaction == 'hold':
            start_tracking(stack, controller_args, domain, follow,
                           tmp_path / 'controller_last')
            t_kill = kill(others[PLANT])
            wait_for(lambda: status_since(follow, CONTROLLER, t_kill, 'joint_states lost',
                                          level=2), STATE_TIMEOUT + 1.0,
                     'the controller to report')
    print('each start heard joint_states, joint_reference after [s]:',
          [(round(h['joint_states'], 3), round(h['joint_reference'], 3)) for h in heard])


def effort_steps(path: Path, since: float, until: float, rate: float) -> np.ndarray:
    """Per joint, the largest change from one effort_command to the next, per period.

    Each command answers one state (its stamp); on a loaded machine the probe misses
    some, so the change between two it saw is divided by the periods between their
    stamps. (The applied torque may step by several of these when commands bunch up
    behind a stall of the loop: the plant applies the newest.)

    When the drive took over in between (its hold, after late or missing commands), the
    torque acting was the drive's, not the previous command: a command within the bound
    of the effort applied in the state it answers (if the probe saw it) steps no more
    than that from what acted.
    """
    got = samples(path)
    applied = {round(s['s'], 6): s['e'][:5] for s in got if 'e' in s}
    seen = [s for s in got if 'c' in s and since <= s['rx'] <= until]
    efforts = np.array([s['c'][:5] for s in seen])
    periods = np.maximum(1.0, np.round(np.diff([s['s'] for s in seen]) * rate))
    steps = np.abs(np.diff(efforts, axis=0)) / periods[:, None]
    unseen = [np.inf] * 5  # the probe missed that state: the step between commands
    acting = np.array([applied.get(round(s['s'], 6), unseen) for s in seen[1:]])
    return np.minimum(steps, np.abs(efforts[1:] - acting)).max(axis=0)


def held_again(path: Path, since: float) -> float:
    """When the controller next reported a safe hold after tracking again after ``since``.

    The monotonic arrival of its first report of a hold after its first report of
    tracking; infinity if there is none yet.
    """
    reports = [s for s in samples(path) if 'name' in s and CONTROLLER in s['name']
               and s['rx'] > since]
    tracked = next((s['rx'] for s in reports if 'hierarchical control' in s['message']),
                   None)
    if tracked is None:
        return math.inf
    return next((s['rx'] for s in reports if s['rx'] > tracked
                 and 'safe hold' in s['message']), math.inf)


def takeover_step(path: Path, since: float, acting_since: float | None = None) -> np.ndarray:
    """Per joint, how far the first command after ``since`` is from the torque acting.

    The torque acting as the controller knew it (applied in the state the command
    answers, if the probe saw it) or as the drive applied it when the command arrived
    (the newest state before it), whichever is nearer: the drive's own hold moves on
    while a command is on its way (a restarted controller answered 6 periods late,
    once), and while it catches up the state it answers is that old. The acting torque
    is looked for in the states received after ``acting_since`` (default ``since``): a
    controller resumed from SIGSTOP answers what it had received before the probe sees
    a new state.
    """
    got = samples(path)
    first = next(s for s in got if 'c' in s and s['rx'] > since)
    start = since if acting_since is None else acting_since
    applied = [s for s in got if 'e' in s and start < s['rx'] < first['rx']]
    assert applied, 'no applied torque seen before the first command'
    answered = [s for s in applied if abs(s['s'] - first['s']) < 1e-6] or applied
    command = np.array(first['c'][:5])
    return np.minimum(np.abs(command - np.array(answered[-1]['e'][:5])),
                      np.abs(command - np.array(applied[-1]['e'][:5])))


def start_graph(stack: ExitStack, tmp_path: Path, domain: int, follow: Path, rate: float,
                laps: int = SHORT_LAPS) -> dict[str, subprocess.Popen]:
    """The follow probe, then every node (drive reaction 'hold'), until the controller tracks.

    Returns each node's process by name.
    """
    ros_args = graph_files(tmp_path, 'hold', rate, laps)
    stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                domain, tmp_path / 'probe.log'))
    wait_probe_ready(follow)
    t0 = time.monotonic()
    procs = {node.name: stack.enter_context(started(node_args(node.module, *ros_args), domain,
                                                    tmp_path / f'{node.name}.log'))
             for node in NODES}
    wait_for(lambda: status_since(follow, CONTROLLER, t0, 'hierarchical control'), 90.0,
             'the controller to track')
    return procs


def estop(domain: int, on: bool) -> float:
    """Call the controller's e-stop service; the monotonic time of its answer."""
    result = probe(domain, 'estop', 'true' if on else 'false')
    assert result.returncode == 0, result.stderr
    answer = json.loads(result.stdout.strip().splitlines()[-1])
    assert answer.get('success'), answer
    return float(answer['t'])


def test_emergency_stop_holds_and_reset_resumes_without_a_torque_step(tmp_path, host):
    """E-stop mid-lap: the safe hold carries joint 1; reset: tracking resumes smoothly.

    The safe state is latched (an ERROR in /diagnostics) until the explicit reset;
    after it the applied torque changes by no more than it does while tracking.
    """
    domain = new_domain_id()
    rate = RATE
    follow = tmp_path / 'follow.jsonl'
    with ExitStack() as stack:
        start_graph(stack, tmp_path, domain, follow, rate)
        window = wait_samples(follow, time.monotonic(), int(rate), 'tracking', key='c')
        tracking = effort_steps(follow, window[0]['rx'], window[-1]['rx'], rate)
        t_stop = estop(domain, True)
        wait_for(lambda: status_since(follow, CONTROLLER, t_stop, 'emergency stop latched',
                                      level=2), 3.0, 'the e-stop report')
        held = [s['q'][0] for s in wait_samples(follow, t_stop + 0.3, int(rate),
                                                'the e-stop hold')]
        t_reset = estop(domain, False)
        wait_for(lambda: status_since(follow, CONTROLLER, t_reset, 'hierarchical control'),
                 5.0, 'tracking after the reset')
        window = wait_samples(follow, t_reset, int(rate), 'tracking after the reset', key='c')
        resumed = effort_steps(follow, t_reset - 0.05, window[-1]['rx'], rate)
        stopping = effort_steps(follow, t_stop - 0.05, t_stop + 0.3, rate)
    assert held
    bound = STEP_BOUND * EFFORT_LIMIT + 1e-9
    margin('joint 1 in the e-stop hold', max(held) - min(held), 1e-3)
    margin('command step into the e-stop', stopping, bound)
    margin('command step after the reset', resumed, bound)
    assert max(held) - min(held) < 1e-3
    assert np.all(stopping <= bound), (stopping, bound)
    assert np.all(resumed <= bound), (resumed, bound, tracking)


def test_a_stalled_controller_takes_over_from_the_drives_hold_without_a_step(tmp_path, host):
    """SIGSTOP the controller mid-lap for STALL_S, longer than every timeout; SIGCONT it.

    Meanwhile the drive holds (joint 1 within 1 mm); resumed, the controller's
    commands start from the torque the drive reports applying, not from its own last
    command of half a second ago, and no command after it steps by more than the bound
    (its safe state's stop and its resume blend included) until it tracks again, nor
    while it tracks. (A safe hold it enters later, a starved IK's lookahead running
    out, changes its torque as fast as its PD stops the robot: not step-bounded once
    it holds, by design, and not this test's.)
    """
    domain = new_domain_id()
    rate = RATE
    follow = tmp_path / 'follow.jsonl'
    with ExitStack() as stack:
        controller = start_graph(stack, tmp_path, domain, follow, rate)[CONTROLLER]
        wait_samples(follow, time.monotonic(), int(rate), 'tracking', key='c')
        t_stop = time.monotonic()
        os.killpg(controller.pid, signal.SIGSTOP)
        try:
            wait_for(lambda: status_since(follow, PLANT, t_stop,
                                          "on_command_loss 'hold' engaged"), 3.0,
                     'the plant to report its hold')
            # The drive's states over the whole stall: STALL_S of them after the stop.
            wait_samples(follow, t_stop, int(STALL_S * rate), 'the stall')
        finally:
            os.killpg(controller.pid, signal.SIGCONT)
        t_cont = time.monotonic()
        wait_for(lambda: status_since(follow, CONTROLLER, t_cont, 'hierarchical control'),
                 10.0, 'tracking after the stall')
        window = wait_samples(follow, t_cont, int(rate), 'tracking after the stall', key='c')
        held = joint1_after(follow, t_stop + SETTLED, t_cont)
        handover = takeover_step(follow, t_cont, acting_since=t_stop)
        steps = effort_steps(follow, t_cont, min(window[-1]['rx'], held_again(follow, t_cont)),
                             rate)
    assert held
    bound = STEP_BOUND * EFFORT_LIMIT + 1e-9
    margin("joint 1 in the drive's hold (stall)", max(held) - min(held), 1e-3)
    margin('takeover step after the stall', handover, bound)
    margin('command step after the stall', steps, bound)
    assert max(held) - min(held) < 1e-3, (min(held), max(held))
    assert np.all(handover <= bound), (handover, bound)
    assert np.all(steps <= bound), (steps, bound)


def test_bad_input_battery_is_refused_counted_reported_and_safe(tmp_path, host):
    """Every case of ros_probe.BATTERY against the running graph, one after the other.

    Bad joint_states, joint_reference, effort_command and workspace_reference messages
    (NaN, inf, names twice, unknown or missing, wrong lengths, stamps far from the
    receiver's clock, references beyond the URDF limits or before their stamp). Each is
    refused and counted by the node it targets, which reports again after it (alive)
    with a WARN naming the refusal; every effort commanded and applied meanwhile is
    finite and within the effort limits, and no joint is thrown (each stays within its
    velocity limit): the good inputs kept flowing, the bad ones changed nothing.
    """
    domain = new_domain_id()
    rate = RATE
    out = tmp_path / 'battery.json'
    with ExitStack() as stack:
        start_graph(stack, tmp_path, domain, tmp_path / 'follow.jsonl', rate, LONG_LAPS)
        result = probe(domain, 'battery', str(out), timeout=240.0)
        assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    cases = data['cases']
    assert len(cases) >= 30
    limit = np.asarray(EFFORT_LIMIT) + 1e-9
    for case in cases:
        name = case['case']
        assert case['after'] is not None, f'{name}: {case["target"]} did not report after it'
        assert int(case['after']) > int(case['before'] or 0), case
        assert any(level >= 1 and 'refused' in text for level, text in case['reports']), \
            case
        for key in ('commanded', 'applied'):
            efforts = np.array([e[:5] for e in case[key]], dtype=float).reshape(-1, 5)
            assert np.all(np.isfinite(efforts)), (name, key)
            assert np.all(np.abs(efforts) <= limit), (name, key, np.abs(efforts).max(axis=0))
        assert case['commanded'], f'{name}: no command seen meanwhile'
        assert case['applied'], f'{name}: no state of the drive seen meanwhile'
    assert data['errors'], 'no tracking error heard during the battery'
    # No joint was thrown: every joint within its URDF velocity limit (a fall of joint 1
    # passes 1 m/s within 0.1 s). The lap peaks at 0.8 rad/s; a re-entry blend after a
    # hold may add up to half the limit (joint 1 reached 0.24 m/s once).
    # (The tracking error is not the measure here: a stall of a loaded machine's IK
    # process, 1.7 s once, runs its lookahead out, and the controller holds while the
    # plan moves on.)
    # (Every case saw the drive's states, above: these include all of them.)
    velocities = np.abs(np.array(data['velocities'], dtype=float))
    assert velocities[:, 0].max() < 0.5 and velocities[:, 1:5].max() < 2.0, \
        velocities.max(axis=0)
    print('largest tracking error [m, rad]:',
          np.abs(np.array(data['errors'])).max(axis=0).round(4).tolist())
    for node in ('anat_controller', 'anat_mock_plant', 'anat_ik'):
        assert data['last'][node]['after_cases'], (node, data['last'][node])


@pytest.mark.parametrize('kills, starved', [pytest.param(10, False, id='10-quiet'),
                                             pytest.param(2, True, id='2-starved')])
def test_killed_ik_is_a_reported_hold_and_a_killed_plant_is_reported_ten_times(
        tmp_path, kills, starved):
    """kill -9 the IK ten times, then the plant ten times: holds and reports every time.

    The IK mid-lap: once its lookahead runs out the controller holds (joint 1 within 1
    mm) and reports the lost reference; a restarted IK checks the rest of the plan and
    tracking resumes. Then the plant, ten times (``kills``; twice each with HOGS busy
    processes beside the graph, ``starved``): each time the controller
    reports the lost state as an ERROR within its timeout and a second, and commands
    nothing; a restarted plant is tracked again.
    """
    domain = new_domain_id()
    rate = RATE
    ros_args = graph_files(tmp_path, 'hold', rate, LONG_LAPS)
    follow = tmp_path / 'follow.jsonl'
    modules = {node.name: node.module for node in NODES}
    with ExitStack() as stack:
        if starved:
            stack.enter_context(starving())
        stack.enter_context(started([str(HERE / 'ros_probe.py'), 'follow', str(follow)],
                                    domain, tmp_path / 'probe.log'))
        wait_probe_ready(follow)
        procs = {name: stack.enter_context(started(node_args(module, *ros_args), domain,
                                                   tmp_path / f'{name}.log'))
                 for name, module in modules.items() if name not in (IK, PLANT)}
        ik_args, plant_args = (node_args(modules[n], *ros_args) for n in (IK, PLANT))
        procs[IK] = stack.enter_context(started(ik_args, domain, tmp_path / 'ik_0.log'))
        plant, _ = start_tracking(stack, plant_args, domain, follow, tmp_path / 'plant_0')
        for k in range(kills):
            wait_samples(follow, time.monotonic(), int(0.5 * rate), 'the lap', key='c')
            t_kill = kill(procs[IK])
            wait_for(lambda since=t_kill: status_since(follow, CONTROLLER, since,
                                                      'joint_reference lost', level=1),
                     5.0, f'the controller to report the hold (IK kill {k})')
            # The hold stops the robot first (the report comes as it starts): joint 1 is
            # held from HOLD_SETTLE_S of states on, for 0.5 s of them.
            got = wait_samples(follow, time.monotonic(), int((HOLD_SETTLE_S + 0.5) * rate),
                               f'the hold (IK kill {k})')
            held = [s['q'][0] for s in got[int(HOLD_SETTLE_S * rate):]]
            margin("joint 1 in the controller's hold (IK killed)", max(held) - min(held), 1e-3)
            assert max(held) - min(held) < 1e-3, (k, min(held), max(held))
            procs[IK], _ = start_tracking(stack, ik_args, domain, follow,
                                          tmp_path / f'ik_{k + 1}')
        delays: list[float] = []
        for k in range(kills):
            t_kill = kill(plant)
            # A report the controller published after the kill (by its source time: the
            # probe may still receive an older one late).
            wait_for(lambda since=t_kill: any(
                'name' in s and s['src'] > since and CONTROLLER in s['name']
                and 'joint_states lost' in s['message'] for s in samples(follow)),
                5.0, f'the controller to report the lost plant (kill {k})')
            # When the nodes published, not when the probe heard it: on a loaded machine
            # the probe's receive thread once heard a whole second of them at once.
            report = min(s['src'] for s in samples(follow) if 'name' in s
                         and s['src'] > t_kill and CONTROLLER in s['name']
                         and 'joint_states lost' in s['message'])
            delays.append(report - t_kill)
            # Any command published after the report has arrived by the time the probe
            # hears something sent later still (the other nodes' reports).
            wait_for(lambda since=report: any(s.get('src', 0.0) > since + 0.2
                                              for s in samples(follow)),
                     10.0, f'the probe to hear past the report (kill {k})')
            commands = [s['src'] for s in samples(follow) if 'c' in s and s['src'] > t_kill]
            assert all(c < report for c in commands), \
                f'commands published after the lost state was reported (kill {k}): ' \
                f'{[c - t_kill for c in commands]}, report {report - t_kill}'
            # The state in flight as the plant died is answered; one command may leave
            # late if the controller is preempted between its callback and its publish.
            late = [c - t_kill for c in commands if c > t_kill + 0.1]
            assert len(late) <= 1, f'commands published after the plant died (kill {k}): {late}'
            plant, _ = start_tracking(stack, plant_args, domain, follow,
                                      tmp_path / f'plant_{k + 1}')
    print(f'lost-state reports after the plant kills [s]: {np.round(delays, 3).tolist()}')
    # Reported at the first tick after the state timeout, or at the latest with the
    # next 1 Hz report, each time.
    margin('lost state reported', max(delays), STATE_TIMEOUT + 1.0)
    assert max(delays) < STATE_TIMEOUT + 1.0, delays
