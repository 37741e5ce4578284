"""FollowJointTrajectory from an action client in another process, as JTC's clients use it.

The loop (mock plant and controller, as processes) without the rectangle: the
controller's ``anat_controller/follow_joint_trajectory`` moves the robot.
"""

from __future__ import annotations

import json
import threading
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from anat_bringup.graph import CONTROLLER, PLANT, node_named, plan_graph
from anat_description.model import load_model

from ros_helpers import (
    experiment,
    leftover_processes,
    margin,
    new_domain_id,
    node_args,
    probe,
    started,
)

JOINTS = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']
#: The controller's max_torque_step: 2 % of each effort limit per control period.
STEP_BOUND = 0.02
EFFORT_LIMIT = np.asarray(load_model().model.effortLimit)
#: The goal tolerance the 3-point goal asks for [m, rad].
GOAL_TOLERANCE = [0.001, 0.01, 0.01, 0.01, 0.01]
OFFSETS = [[0.012, 0.02, -0.02, 0.03, 0.0], [0.024, -0.03, 0.05, -0.01, -0.04],
           [0.004, -0.01, 0.03, 0.02, 0.01]]


def three_points(q0: np.ndarray, t0: float = 1.0) -> dict[str, Any]:
    """A 3-point goal about ``q0``, one point a second from ``t0``, to rest within 1 mm."""
    return {'joint_names': JOINTS,
            'points': [{'t': t0 + k, 'positions': (q0 + np.array(o)).tolist()}
                       for k, o in enumerate(OFFSETS)],
            'goal_tolerance': [[n, t, 0.0] for n, t in zip(JOINTS, GOAL_TOLERANCE,
                                                          strict=True)],
            'goal_time_tolerance': 2.0}


def run_goals(tmp_path: Path, mode: str, goals: list[dict[str, Any]], linger: float = 0.0
              ) -> tuple[dict[str, Any], np.ndarray]:
    """Start plant and controller in ``mode``, send ``goals``; the probe's output, q0."""
    plan = plan_graph(mode)
    params = tmp_path / 'graph.yaml'
    params.write_text(yaml.safe_dump(plan.parameter_file()))
    plan_file = tmp_path / 'goals.json'
    plan_file.write_text(json.dumps({'goals': goals, 'timeout': 90.0, 'linger': linger}))
    domain = new_domain_id()
    with ExitStack() as stack:
        for name in (PLANT, CONTROLLER):
            stack.enter_context(started(node_args(node_named(name).module, '--params-file',
                                                  str(params)), domain,
                                        tmp_path / f'{name}.log'))
        result = probe(domain, 'fjt', str(plan_file), str(tmp_path / 'out.json'),
                       timeout=150.0)
        assert result.returncode == 0, result.stdout + result.stderr
    assert not leftover_processes(str(params))
    return json.loads((tmp_path / 'out.json').read_text()), np.array(plan.q_start)


def states_between(out: dict[str, Any], since: float, until: float) -> np.ndarray:
    """Rows (stamp [s], q_1..q_5, effort_1..effort_5) of the states received in between."""
    return np.array([[s / 1e9, *q[:5], *e[:5]] for s, rx, q, e in out['states']
                     if since <= rx <= until])


def max_steps(rows: np.ndarray, rate: float) -> np.ndarray:
    """Per joint, the largest effort change between two states, per control period."""
    periods = np.maximum(1.0, np.round(np.diff(rows[:, 0]) * rate))
    return (np.abs(np.diff(rows[:, 6:11], axis=0)) / periods[:, None]).max(axis=0)


def test_a_goal_in_lockstep_succeeds_and_repeats_exactly(tmp_path):
    """Lockstep: the 3-point goal succeeds within its goal tolerance, the same twice.

    Feedback came; the state at every stamp of the two runs is the same to the bit, and
    the robot rests at the last point within the goal tolerance.
    """
    runs = []
    for k in range(2):
        folder = tmp_path / f'run{k}'
        folder.mkdir()
        out, q0 = run_goals(folder, 'lockstep', [three_points(q0_of('lockstep'))], linger=1.0)
        (goal,) = out['goals']
        assert goal['status'] == 'STATUS_SUCCEEDED' and goal['error_code'] == 0, goal
        assert goal['feedback'] > 0 and goal['joint_names'] == JOINTS
        runs.append({s: q for s, _, q, _ in out['states']})
        last = np.array(out['states'][-1][2][:5])
        target = q0 + np.array(OFFSETS[-1])
        assert np.all(np.abs(last - target) <= GOAL_TOLERANCE), last - target
    common = sorted(set(runs[0]) & set(runs[1]))
    assert len(common) > 3000  # the 4 s of the goal at 1 kHz, and more
    assert all(runs[0][s] == runs[1][s] for s in common)


def q0_of(mode: str) -> np.ndarray:
    """The plant's start configuration in ``mode`` (the rectangle's start corner)."""
    return np.array(plan_graph(mode).q_start)


def test_follow_joint_trajectory_in_real_time(tmp_path, host):
    """Real time at 1 kHz, quiet or starved: refusals, success, preemption, cancel.

    An unknown joint ends ABORTED with INVALID_JOINTS and a point beyond a limit with
    INVALID_GOAL, both before any motion (the robot does not move); the 3-point goal
    succeeds, the robot within its goal tolerance on joint_states; a goal preempted by
    another ends ABORTED with INVALID_GOAL, and the other, canceled mid-motion, ends
    CANCELED with SUCCESSFUL: the robot stops and holds (joint 1 within 1 mm of where
    it stopped, 1 s later). No command step exceeds max_torque_step from the first goal
    to the end, preemption and cancel included.
    """
    q0 = q0_of('realtime')
    unknown = {'joint_names': ['joint1', 'elbow'],
               'points': [{'t': 1.0, 'positions': [q0[0], 0.0]}]}
    beyond = {'joint_names': ['joint1'], 'points': [{'t': 1.0, 'positions': [q0[0] + 5.0]}]}
    away = {'joint_names': JOINTS, 'after_end': True,
            'points': [{'t': 4.0, 'positions': (q0 + [0.03, 0.1, -0.1, 0.1, 0.1]).tolist()}]}
    back = {'joint_names': JOINTS, 'after': 1.0, 'cancel_after': 1.5,
            'points': [{'t': 4.0, 'positions': (q0 + [-0.02, -0.1, 0.1, -0.1, -0.1]).tolist()}]}
    out, _ = run_goals(tmp_path, 'realtime',
                       [unknown, beyond, {**three_points(q0), 'after_end': True, 'after': 0.5},
                        away, back],
                       linger=2.5)
    first, second, third, preempted, canceled = out['goals']
    assert (first['status'], first['error_code']) == ('STATUS_ABORTED', -2), first
    assert "unknown joint 'elbow'" in first['error_string']
    assert (second['status'], second['error_code']) == ('STATUS_ABORTED', -1), second
    assert 'joint1 position' in second['error_string']
    still = states_between(out, first['t_sent'], third['t_sent'])
    assert len(still) > 10
    assert np.abs(still[:, 1:6] - still[0, 1:6]).max() < 1e-4  # nothing moved
    assert (third['status'], third['error_code']) == ('STATUS_SUCCEEDED', 0), third
    assert third['feedback'] > 10
    rest = states_between(out, third['t_result'], third['t_result'] + 0.2)
    target = q0 + np.array(OFFSETS[-1])
    assert len(rest) and np.all(np.abs(rest[:, 1:6] - target) <= GOAL_TOLERANCE)
    assert (preempted['status'], preempted['error_code']) == ('STATUS_ABORTED', -1)
    assert 'preempted' in preempted['error_string']
    assert (canceled['status'], canceled['error_code']) == ('STATUS_CANCELED', 0), canceled
    stopped = canceled['t_result'] + 1.0
    held = states_between(out, stopped, stopped + 1.0)
    assert len(held) > 100
    margin('joint 1 held after a cancel', np.ptp(held[:, 1]), 1e-3)
    assert np.ptp(held[:, 1]) < 1e-3
    steps = max_steps(states_between(out, third['t_sent'], stopped + 1.0), 1000.0)
    margin('command step through goals, preemption and cancel', steps,
           STEP_BOUND * EFFORT_LIMIT[:5])
    assert np.all(steps <= STEP_BOUND * EFFORT_LIMIT[:5] * (1 + 1e-9)), steps


def test_the_topic_replaces_the_running_goal(tmp_path):
    """Lockstep: a trajectory on ~/joint_trajectory preempts the goal and is followed.

    The goal ends ABORTED with INVALID_GOAL ("preempted"); the robot comes to rest at the
    topic trajectory's last point.
    """
    q0 = q0_of('lockstep')
    target = q0 + np.array([0.01, -0.05, 0.05, -0.05, 0.05])
    goal = {'joint_names': JOINTS,
            'points': [{'t': 6.0, 'positions': (q0 + [0.03, 0.1, -0.1, 0.1, 0.1]).tolist()}]}
    topic = {'joint_names': JOINTS, 'topic': True, 'after': 0.3,
             'points': [{'t': 3.0, 'positions': target.tolist()}]}
    out, _ = run_goals(tmp_path, 'lockstep', [goal, topic], linger=3.0)
    first = out['goals'][0]
    assert (first['status'], first['error_code']) == ('STATUS_ABORTED', -1), first
    assert 'preempted' in first['error_string']
    last = np.array(out['states'][-1][2][:5])
    assert np.all(np.abs(last - target) < [1e-3, 1e-2, 1e-2, 1e-2, 1e-2]), last - target


def test_a_goal_is_refused_while_the_rectangle_runs(tmp_path):
    """anat_experiment's rectangle drives the robot: a goal then ends ABORTED, INVALID_GOAL.

    The run is not disturbed: it finishes with every joint within the paper's bound.
    """
    domain = new_domain_id()
    params = tmp_path / 'short.yaml'
    params.write_text(json.dumps({'/**/anat_rectangle_trajectory': {'ros__parameters': {
        'lap_duration': 2.0, 'start_delay': 0.5}}}))
    q0 = q0_of('lockstep')
    plan_file = tmp_path / 'goals.json'
    plan_file.write_text(json.dumps({'timeout': 90.0, 'goals': [
        {**three_points(q0), 'when_reference': True}]}))
    box: dict[str, Any] = {}
    client = threading.Thread(target=lambda: box.update(result=probe(
        domain, 'fjt', str(plan_file), str(tmp_path / 'out.json'), timeout=120.0)))
    client.start()
    # The motion waits for the client (--wait-for-listeners), so its goal comes mid-lap.
    run, metrics = experiment(tmp_path / 'run', domain, '--mode', 'lockstep', '--params',
                              str(params), '--laps', '1', '--wait-for-listeners', '1')
    client.join()
    assert run.returncode == 0, run.stderr
    assert box['result'].returncode == 0, box['result'].stderr
    (goal,) = json.loads((tmp_path / 'out.json').read_text())['goals']
    assert (goal['status'], goal['error_code']) == ('STATUS_ABORTED', -1), goal
    assert 'joint_reference stream' in goal['error_string']
    assert max(metrics['max_abs_joint_error_rad']) < 0.075


def test_tolerance_violations_abort_with_their_codes_and_hold(tmp_path):
    """Lockstep: PATH_TOLERANCE_VIOLATED, then GOAL_TOLERANCE_VIOLATED after goal_time.

    A path tolerance no tracking meets aborts the goal during its motion; a goal
    tolerance no rest meets aborts it goal_time_tolerance after its last point. Each
    time the robot then holds where it is (it stays within 1 mm on joint 1).
    """
    q0 = q0_of('lockstep')
    tight = [[n, 1e-9, 0.0] for n in JOINTS]
    path = {**three_points(q0), 'path_tolerance': tight}
    goal = {**three_points(q0), 'after_end': True, 'goal_tolerance': tight,
            'goal_time_tolerance': 0.2}
    out, _ = run_goals(tmp_path, 'lockstep', [path, goal], linger=1.0)
    first, second = out['goals']
    assert (first['status'], first['error_code']) == ('STATUS_ABORTED', -4), first
    assert 'path tolerance violated' in first['error_string']
    assert (second['status'], second['error_code']) == ('STATUS_ABORTED', -5), second
    assert 'goal_time_tolerance 0.2 s' in second['error_string']
    after = states_between(out, second['t_result'] + 0.5, second['t_result'] + 1.0)
    assert len(after) > 10 and np.ptp(after[:, 1]) < 1e-3
