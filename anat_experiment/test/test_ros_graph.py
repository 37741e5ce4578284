"""The ROS 2 graph: real processes on real DDS (localhost only, one domain per test)."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from anat_bringup.graph import plan_graph
from anat_description.model import default_urdf_path, load_model
from anat_description.parameters import AnatParameters
from anat_experiment.simulation import run_offline, simulation_config

from ros_helpers import (
    assert_efforts_safe,
    experiment,
    leftover_processes,
    new_domain_id,
    node_args,
    probe,
    ros_env,
    started,
)

HERE = Path(__file__).resolve().parent
DATA = HERE / 'data'
SCENARIO = HERE.parents[1] / 'anat_bringup' / 'config' / 'mismatch_and_sensors.yaml'
JOINTS = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5']
TRUE_KEYS = ('max_abs_joint_error_true_rad', 'rms_joint_error_true_rad',
             'max_workspace_error_true_m', 'rms_workspace_error_true_m')
SAME_KEYS = ('joints', 'max_abs_joint_error_rad', 'rms_joint_error_rad',
             'max_workspace_error_m', 'rms_workspace_error_m', 'laps', 'mode', 'controller',
             'control_rate_hz', 'duration_s', 'ticks', 'expected_ticks')
#: What the offline loop computes too (its mode is 'offline' and it has no tick count).
OFFLINE_KEYS = tuple(k for k in SAME_KEYS if k not in ('mode', 'ticks', 'expected_ticks'))


#: The start hold of the topic test [s].
HOLD_S = 2.0


def short_lap(tmp_path: Path, name: str, lap: float, start_delay: float = 0.5,
              **rectangle: object) -> Path:
    """A parameter file with a shorter rectangle (and optional other rectangle fields).

    Real-time runs hold longer at the start corner: on a loaded 2-core machine the
    reference chain may need a second to flow after the trajectory starts.
    """
    params = {'lap_duration': lap, 'start_delay': start_delay, **rectangle}
    path = tmp_path / f'{name}.yaml'
    path.write_text(json.dumps({'/**/anat_rectangle_trajectory':
                                {'ros__parameters': params}}))
    return path


def close(a: dict, b: dict, keys: tuple[str, ...], rel: float, abs_: float = 1e-300
          ) -> list[str]:
    """The keys whose values differ by more than ``rel`` and ``abs_`` (numbers, lists)."""
    differ = []
    for key in keys:
        x, y = a[key], b[key]
        if isinstance(x, list) and x and isinstance(x[0], float):
            same = x == pytest.approx(y, rel=rel, abs=abs_)
        elif isinstance(x, float):
            same = x == pytest.approx(y, rel=rel, abs=abs_)
        else:
            same = x == y
        if not same:
            differ.append(f'{key}: {x} != {y}')
    return differ


#: What a lockstep run's metrics.json holds beside the figures that depend on the machine
#: (its speed, its CPU, the domain picked) or on how far ahead of the end the IK ran.
VOLATILE_KEYS = ('domain_id', 'cpu_fraction', 'real_time_factor', 'reference_points')


@pytest.mark.parametrize('laps, bag', [pytest.param(1, True, id='1-bag'),
                                       pytest.param(2, False, id='2-live')])
def test_lockstep_equals_the_golden_metrics_and_offline(tmp_path, laps, bag):
    """Lockstep over the composed graph: its golden metrics to the last bit, and offline's.

    ``data/metrics_<laps>_golden.json`` is the run's metrics.json, the machine's figures
    aside (VOLATILE_KEYS): every tick, error and count is deterministic in lockstep. The
    offline loop runs the same timeline in this process with the same cores: equal to
    1e-12. With the bag (``make run``'s default) the metrics are read back from it,
    without it from the live topics: both give the golden figures.
    """
    domain = new_domain_id()
    result, metrics = experiment(tmp_path / 'run', domain, '--mode', 'lockstep', '--laps',
                                 str(laps), bag=bag)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'joint5' in result.stdout and '0.075' in result.stdout
    assert metrics['mode'] == 'lockstep' and metrics['laps'] == laps
    assert metrics['joints'] == JOINTS
    assert max(metrics['max_abs_joint_error_rad']) < 1e-3
    assert metrics['ticks'] == metrics['expected_ticks']  # every control tick was seen
    assert not leftover_processes(str(tmp_path / 'run'))  # it stopped what it started
    name = 'metrics_1lap_golden.json' if laps == 1 else f'metrics_{laps}laps_golden.json'
    golden = json.loads((DATA / name).read_text())
    measured = {k: v for k, v in metrics.items() if k not in VOLATILE_KEYS}
    assert measured == golden
    # No sensor effects: the true state is the measured one.
    assert metrics['max_abs_joint_error_true_rad'] == metrics['max_abs_joint_error_rad']
    plan = plan_graph('lockstep', laps=laps)
    offline, _ = run_offline(plan.anat, simulation_config(plan))
    assert not close(metrics, offline.to_dict(), OFFLINE_KEYS + TRUE_KEYS, 1e-12)


def scenario_file(tmp_path: Path, lap: float) -> Path:
    """The shipped mismatch-and-sensors scenario with a shorter lap."""
    files = yaml.safe_load((SCENARIO).read_text())
    files['/**/anat_rectangle_trajectory'] = {'ros__parameters': {'lap_duration': lap,
                                                                  'start_delay': 0.5}}
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(files))
    return path


def test_lockstep_with_noise_repeats_exactly_and_agrees_with_offline(tmp_path):
    """Seeded noise, quantization, a 20 % heavier plant: two lockstep runs are identical.

    The first runs composed (the default: one anat_graph process, EventsExecutor) and
    gets its domain only from an exported ROS_DOMAIN_ID; the second runs one process per
    node on the SingleThreadedExecutor, its pace and interleaving another. The offline
    loop on the same parameter file gives the same figures, measured and true. (On a
    loaded host, the same: ``make test-starved`` runs this test beside two busy
    processes.)
    """
    domain = new_domain_id()
    params = scenario_file(tmp_path, 3.0)
    first, m1 = experiment(tmp_path / 'run1', domain, '--mode', 'lockstep', '--params',
                           str(params), exported=True)
    assert first.returncode == 0, first.stdout + first.stderr
    assert m1['domain_id'] == domain and 'isolated' not in first.stderr
    second, m2 = experiment(tmp_path / 'run2', domain, '--mode', 'lockstep', '--params',
                            str(params), '--layout', 'processes', '--executor', 'single')
    assert second.returncode == 0, second.stdout + second.stderr
    assert (m1['layout'], m1['executor'], m2['layout'], m2['executor']) == (
        'composed', 'events', 'processes', 'single')
    for m in (m1, m2):  # every tick recorded, measured and true, so the figures compare
        assert m['ticks'] == m['expected_ticks'] == m['true_samples'], m
    assert {k: m2[k] for k in SAME_KEYS + TRUE_KEYS} == {k: m1[k] for k in SAME_KEYS + TRUE_KEYS}
    # Sensor effects: the measured error is not the true one; both within the paper's.
    assert m1['max_abs_joint_error_rad'] != m1['max_abs_joint_error_true_rad']
    assert max(m1['max_abs_joint_error_true_rad']) < 0.075
    assert 'true state: max |e|' in first.stdout
    plan = plan_graph('lockstep', params_file=params)
    offline, _ = run_offline(plan.anat, simulation_config(plan))
    assert not close(m1, offline.to_dict(), OFFLINE_KEYS + TRUE_KEYS, 1e-9)


def test_exported_domain_id_is_checked(tmp_path):
    """An exported ROS_DOMAIN_ID that Fast DDS cannot use is refused before any start."""
    env = {**ros_env(new_domain_id()), 'ROS_DOMAIN_ID': '300'}
    result = subprocess.run([sys.executable, '-m', 'anat_experiment.experiment_cli', '--out',
                             str(tmp_path / 'run')], capture_output=True, text=True,
                            timeout=60, env=env)
    assert result.returncode == 2, result.stderr
    assert 'ROS_DOMAIN_ID = 300 must be in [0, 232]' in result.stderr


def realtime_run(folder: Path, domain: int, rate: float, *options: str) -> dict:
    """A real-time run with its bag; asserts what holds however slow the host is.

    The run ends by itself: with its figures (exit 0), or, where the reference pipeline
    did not keep up with the loop (a starved host), with the controller's safe hold
    through the whole motion, which the experiment refuses to give figures for (exit 2,
    saying so). Either way its bag is whole (every message its metadata counts reads
    back); every effort commanded and every effort the plant applied was finite and
    within the URDF's effort limits; the loop closed (the plant had commands back); no
    process of the run is left. Its timing and tracking are printed: ``make bench``
    states them, with floors.
    """
    params = short_lap(folder, 'rt', 4.0, start_delay=2.0)
    result, metrics = experiment(folder / 'rt', domain, '--mode', 'realtime', '--params',
                                 str(params), '--rate', f'{rate:g}', *options, bag=True)
    held_through = 'the controller never tracked the reference' in result.stderr
    assert result.returncode == 0 or (result.returncode == 2 and held_through), \
        result.stdout + result.stderr
    print('tracked:', not held_through)
    if metrics:
        assert metrics['control_rate_hz'] == rate and metrics['mode'] == 'realtime'
        loop = metrics['loop']
        print('real-time loop (figures, not bounds):', loop)
        print('largest tracking error [m, rad] (a figure):',
              metrics['max_abs_joint_error_rad'])
        assert loop['states_sent'] > 0 and loop['answered_on_time'] + loop['answered_late'] > 0
    assert_efforts_safe(folder / 'rt' / 'bag')
    assert not leftover_processes(str(folder / 'rt'))
    return metrics


def test_realtime_composed_at_1khz_keeps_the_drive_safe(tmp_path, host):
    """Real time, composed (the default), 1 kHz, SCHED_FIFO where allowed: realtime_run."""
    metrics = realtime_run(tmp_path, new_domain_id(), 1000.0)
    if metrics:
        assert metrics['layout'] == 'composed' and metrics['executor'] == 'events'
        assert set(metrics['cpu_fraction']) == {'anat_loop', 'anat_reference', 'anat_viz',
                                                'anat_record'}


def test_realtime_processes_layout_at_250hz_keeps_the_drive_safe(tmp_path, host):
    """One process per node, the SingleThreadedExecutor, 250 Hz, normal scheduler."""
    metrics = realtime_run(tmp_path, new_domain_id(), 250.0, '--layout', 'processes',
                           '--executor', 'single', '--loop-priority', '0')
    if metrics:
        assert metrics['layout'] == 'processes' and metrics['loop_priority'] == 0
        # four nodes, the state publisher, the markers and the recorder
        assert len(metrics['cpu_fraction']) == 7


def test_two_robots_in_two_namespaces_do_not_cross_talk(tmp_path):
    """Two lockstep graphs in one domain, /anat1 and /anat2, each track their own rectangle.

    Each robot's nodes are remapped onto its own /<ns>/clock; crossed states or commands
    would wreck the 1e-3 tracking of both.
    """
    domain = new_domain_id()
    results: dict[str, tuple] = {}
    params = {'anat1': short_lap(tmp_path, 'a1', 4.0),
              'anat2': short_lap(tmp_path, 'a2', 4.0, center=[0.35, -0.05, 0.2])}

    def one(ns: str) -> None:
        results[ns] = experiment(tmp_path / ns, domain, '--mode', 'lockstep', '--namespace',
                                 ns, '--params', str(params[ns]))

    threads = [threading.Thread(target=one, args=(ns,)) for ns in params]
    for t in threads:
        t.start()
    graph = probe(domain, 'graph', '8', str(tmp_path / 'graph.json'))
    for t in threads:
        t.join()
    for ns, (result, metrics) in results.items():
        assert result.returncode == 0, result.stdout + result.stderr
        assert metrics['namespace'] == f'/{ns}'
        assert max(metrics['max_abs_joint_error_rad']) < 1e-3, (ns, metrics)
        assert metrics['max_workspace_error_m'] < 1e-3, (ns, metrics)
        assert metrics['ticks'] == metrics['expected_ticks'], (ns, metrics)
    assert graph.returncode == 0, graph.stderr
    topics = json.loads((tmp_path / 'graph.json').read_text())
    assert '/joint_states' not in topics and '/effort_command' not in topics
    assert '/clock' not in topics
    for ns in params:
        for topic in ('joint_states', 'effort_command', 'joint_reference',
                      'workspace_reference', 'clock'):
            publishers = topics[f'/{ns}/{topic}']
            assert publishers and all(p.startswith(f'/{ns}|') for p in publishers), topics


def test_every_topic_carries_what_it_says(tmp_path):
    """A separate subscriber sees each topic with its type, names, stamps and content.

    The probe starts first, so that each node's first discovery announcements find it
    (a participant that starts after them may wait for the next periodic one, seconds
    later on a loaded machine); the motion waits for it (``--wait-for-listeners 1``), so
    that it sees the reference streams from their first point; two laps give the loop's
    topics time to flow.
    """
    domain = new_domain_id()
    # A 2 s start hold: the probe, a best-effort reader, once saw none of a 0.5 s one (at
    # 1.7 x real time, 0.3 s of wall clock right after the first command).
    params = short_lap(tmp_path, 'topics', 2.0, start_delay=HOLD_S)
    box: dict[str, Any] = {}
    watcher = threading.Thread(target=lambda: box.update(seen=probe(
        domain, 'record', '20', str(tmp_path / 'seen.json'))))
    watcher.start()  # the run's motion waits for it (--wait-for-listeners)
    run = experiment(tmp_path / 'run', domain, '--mode', 'lockstep', '--params', str(params),
                     '--laps', '2', '--wait-for-listeners', '1')
    watcher.join()
    assert run[0].returncode == 0, run[0].stderr
    seen = box['seen']
    assert seen.returncode == 0, seen.stderr
    data = json.loads((tmp_path / 'seen.json').read_text())
    types, got = data['types'], data['messages']
    assert types['/workspace_reference'] == 'trajectory_msgs/msg/MultiDOFJointTrajectory'
    assert types['/workspace_path'] == 'nav_msgs/msg/Path'
    assert types['/joint_reference'] == 'trajectory_msgs/msg/JointTrajectory'
    assert types['/joint_states'] == 'sensor_msgs/msg/JointState'
    assert types['/effort_command'] == 'sensor_msgs/msg/JointState'
    assert types['/tool_position'] == 'geometry_msgs/msg/PointStamped'
    assert types['/anat_controller/tracking_error'] == 'sensor_msgs/msg/JointState'
    assert types['/anat_mock_plant/true_joint_states'] == 'sensor_msgs/msg/JointState'
    assert types['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    for topic in ('workspace_reference', 'workspace_path', 'joint_reference', 'joint_states',
                  'effort_command', 'tool_position', 'anat_controller/tracking_error',
                  '/diagnostics', '/clock'):
        assert got[topic], f'nothing seen on {topic}'
    check_workspace_reference(got['workspace_reference'])
    check_path(got['workspace_path'][0])
    check_joint_reference(got['joint_reference'])
    check_joint_states(got['joint_states'])
    check_effort_command(got['effort_command'], got['joint_states'])
    check_tool_position(got['tool_position'])
    check_tracking_error(got['anat_controller/tracking_error'],
                         ns(got['workspace_path'][0]['header']['stamp']))
    check_diagnostics(got['/diagnostics'])


def ns(stamp: dict) -> int:
    """A builtin_interfaces Time/Duration as integer nanoseconds."""
    return stamp['sec'] * 1_000_000_000 + stamp['nanosec']


def check_workspace_reference(messages: list[dict]) -> None:
    """Points on the 1 ms grid, increasing, each with position, velocity, acceleration.

    Within a message the points are consecutive; between messages the probe, a depth-10
    reader like ``ros2 topic echo``, may have dropped some on a loaded machine, so there
    the points need only stay on the grid and in order.
    """
    times = []
    for msg in messages:
        assert msg['joint_names'] == ['tool']
        assert msg['header']['frame_id'] == 'base_link'
        inner = []
        for point in msg['points']:
            inner.append(ns(msg['header']['stamp']) + ns(point['time_from_start']))
            assert len(point['transforms']) == len(point['velocities']) == 1
            assert len(point['accelerations']) == 1
            p = point['transforms'][0]['translation']
            assert 0.2 < p['x'] < 0.5 and abs(p['y']) < 0.2 and 0.1 < p['z'] < 0.4
        assert np.all(np.diff(inner) == 1_000_000), 'a message holds consecutive points'
        times += inner
    steps = np.diff(times)
    assert np.all(steps > 0) and np.all(steps % 1_000_000 == 0), 'on the 1 ms grid, in order'
    assert np.mean(steps == 1_000_000) > 0.9  # and mostly without a gap


def check_path(path: dict) -> None:
    """The latched path: poses in base_link, stamped in increasing time order."""
    assert path['header']['frame_id'] == 'base_link'
    stamps = [ns(p['header']['stamp']) for p in path['poses']]
    assert len(stamps) > 10 and bool(np.all(np.diff(stamps) >= 0))
    assert stamps[-1] - stamps[0] == pytest.approx((HOLD_S + 4.0) * 1e9, abs=1e6)  # 2 laps


def check_joint_reference(messages: list[dict]) -> None:
    """q_d, q_dot_d, q_ddot_d per named joint, finite, within the joint limits."""
    model = load_model().model
    for msg in messages:
        assert msg['joint_names'] == JOINTS
        for point in msg['points']:
            q = np.array(point['positions'])
            assert len(point['velocities']) == len(point['accelerations']) == 5
            assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)


def check_joint_states(messages: list[dict]) -> None:
    """All seven joints by name (locked ones at their values), stamps not decreasing."""
    stamps = []
    for msg in messages:
        assert msg['name'] == JOINTS + ['joint6', 'joint7']
        assert len(msg['position']) == len(msg['velocity']) == len(msg['effort']) == 7
        assert msg['position'][5:] == [0.0, 0.0]
        stamps.append(ns(msg['header']['stamp']))
    assert bool(np.all(np.diff(stamps) >= 0))


def check_effort_command(messages: list[dict], states: list[dict]) -> None:
    """Named, stamped with a joint_states stamp (lockstep), within the effort limits."""
    p = AnatParameters()
    limits = np.array([p.prismatic_effort, *p.module_effort])
    state_stamps = {ns(s['header']['stamp']) for s in states}
    matched = 0
    for msg in messages:
        assert msg['name'] == JOINTS and not msg['position']
        tau = np.array(msg['effort'])
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= limits)
        matched += ns(msg['header']['stamp']) in state_stamps
    assert matched > 0
    # At rest on the reference (the start hold, HOLD_S) the command carries the weight:
    # tau_1 = m g. The probe, a best-effort reader of a 1 kHz stream, may have dropped
    # some of the hold's commands, but the motion waited for it, so it saw some.
    weight = 9.81 * sum(i.mass for i in load_model().model.inertias)
    hold = [m for m in messages if ns(m['header']['stamp']) < int(HOLD_S * 1e9)]
    assert hold, 'the probe saw none of the start hold'
    assert all(m['effort'][0] == pytest.approx(weight, rel=1e-3) for m in hold)


def check_tool_position(messages: list[dict]) -> None:
    """The measured tool point in base_link, on the rectangle's plane (x - z = const)."""
    for msg in messages:
        assert msg['header']['frame_id'] == 'base_link'
        p = msg['point']
        assert p['x'] - p['z'] == pytest.approx(0.40 - 0.25, abs=1e-3)


def check_tracking_error(messages: list[dict], begin_ns: int) -> None:
    """Per-joint error q_d - q, its rate and the torque, one message per tick.

    The error is small once the motion has begun (``begin_ns``, the path's stamp):
    this 2 s lap peaks at 1.7e-3 rad on joint 5 (the whole lockstep run, every time);
    which 200 ticks the probe keeps depends on when it matched the writer.
    """
    stamps = []
    for msg in messages:
        assert msg['name'] == JOINTS
        assert len(msg['position']) == len(msg['velocity']) == len(msg['effort']) == 5
        stamps.append(ns(msg['header']['stamp']))
        if stamps[-1] >= begin_ns:
            assert max(abs(e) for e in msg['position']) < 3e-3
    assert np.all(np.diff(stamps) >= 0)


def check_diagnostics(messages: list[dict]) -> None:
    """Every node reports loop rate, jitter, overruns and the freshness of its input."""
    by_name = {}
    for msg in messages:
        for status in msg['status']:
            by_name[status['name']] = {kv['key']: kv['value'] for kv in status['values']}
    freshness = {'/anat_mock_plant': 'command_age_ms', '/anat_controller': 'state_age_ms',
                 '/anat_ik': 'input_age_ms', '/anat_rectangle_trajectory': 'points_sent'}
    for name, key in freshness.items():
        assert name in by_name, sorted(by_name)
        values = by_name[name]
        for common in ('loop_rate_hz', 'period_jitter_ms', 'overruns', key):
            assert common in values, (name, values)
    # Lockstep loops report in simulation time: on the grid, so no overrun.
    assert by_name['/anat_controller']['overruns'] == '0'
    assert float(by_name['/anat_mock_plant']['real_time_factor']) > 0.0


#: [Hz] The least rate a default-QoS subscriber of joint_states gets in real time.
DEFAULT_QOS_RATE_HZ = 100.0


def test_the_world_reads_the_real_time_graph_with_default_profiles(tmp_path):
    """Subscribers in other processes, as most nodes subscribe, see the running robot.

    Real time at 1 kHz. A probe subscribing with rclpy's default profile (reliable,
    depth 10) is matched on joint_states and receives it at DEFAULT_QOS_RATE_HZ or more
    over the stamps it spans, every stamp once and in order, and gets tool_position,
    tracking_error, /tf and the references too; joint_states is published reliable while
    the loop's own subscriptions of it (controller, IK) stay best effort. A late joiner,
    subscribing once /tf flows, gets robot_description byte for byte the URDF the graph
    runs, and /tf_static with the tool's fixed joint.
    """
    domain = new_domain_id()
    params = short_lap(tmp_path, 'world', 2.0, start_delay=1.0)
    box: dict[str, Any] = {}
    probes = [threading.Thread(target=lambda kind=kind: box.update({kind: probe(
        domain, kind, '90', str(tmp_path / f'{kind}.json'), timeout=120.0)}))
        for kind in ('default', 'late')]
    for thread in probes:
        thread.start()  # the run's motion waits for the default probe (--wait-for-listeners)
    run = experiment(tmp_path / 'run', domain, '--mode', 'realtime', '--rate', '1000',
                     '--params', str(params), '--laps', '1', '--wait-for-listeners', '1')
    for thread in probes:
        thread.join()
    assert run[0].returncode == 0, run[0].stderr
    for kind in ('default', 'late'):
        assert box[kind].returncode == 0, box[kind].stderr
    seen = json.loads((tmp_path / 'default.json').read_text())
    stamps = seen['stamps']['joint_states']
    assert len(stamps) > 1 and stamps == sorted(set(stamps)), stamps[:20]
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9)
    print(f'default-QoS joint_states: {len(stamps)} states at {rate:.0f} Hz')
    assert rate >= DEFAULT_QOS_RATE_HZ, rate
    for topic in ('tool_position', 'anat_controller/tracking_error', '/tf',
                  'workspace_reference'):
        assert seen['stamps'][topic], f'nothing on {topic} with the default profile'
    endpoints = seen['endpoints']
    assert endpoints['anat_mock_plant publisher'] == 'RELIABLE', endpoints
    assert endpoints['anat_controller reader'] == 'BEST_EFFORT', endpoints
    assert endpoints['anat_state_publisher reader'] == 'BEST_EFFORT', endpoints
    late = json.loads((tmp_path / 'late.json').read_text())
    assert late['tf_before'] > 0
    assert [d.encode() for d in late['robot_description']] == [
        default_urdf_path().read_bytes()]
    (static,) = late['tf_static']
    assert [(t['header']['frame_id'], t['child_frame_id']) for t in static['transforms']] == [
        ('link7', 'tool')]
    assert not leftover_processes(str(tmp_path / 'run'))


def test_bad_gain_refused_at_start_up(tmp_path):
    """A negative gain or a rate out of range stops the node with a clear message."""
    domain = new_domain_id()
    for ros_args, message in (
            (['-p', 'kp:=[80.0, 35.0, -1.0, 25.0, 20.0]'], 'kp[2] = -1.0 must be > 0'),
            (['-p', 'rate:=0.0'], 'rate'),
            (['-p', 'kp:=[80.0, 35.0]'], 'kp has 2 gains but kd has 5'),
            (['-p', "mode:='fast'"], "mode = 'fast' must be one of")):
        result = subprocess.run(
            [sys.executable, *node_args('anat_control.controller_node', *ros_args)],
            capture_output=True, text=True, timeout=60,
            env=ros_env(domain))
        assert result.returncode == 2, (ros_args, result.stdout, result.stderr)
        assert message in result.stderr, (ros_args, result.stderr)
        assert 'Traceback' not in result.stderr


def test_watchdog_parameters_refused_at_start_up(tmp_path):
    """Timeouts that could never trip, or trip every period, stop the node with a reason.

    The plant's command_timeout of 0 or below two periods, the controller's
    state_timeout below two periods, a soft-limit margin outside [0, 0.5), an IK plan
    headroom of 0: each is refused at start-up, naming the parameter and the rule.
    """
    domain = new_domain_id()
    for module, ros_args, message in (
            ('anat_hw_bridge.mock_plant_node', ['-p', 'command_timeout:=0.0'],
             'command_timeout out of range'),
            ('anat_hw_bridge.mock_plant_node', ['-p', 'rate:=10.0', '-p',
                                                'command_timeout:=0.1'],
             'command_timeout = 0.1 s must be at least two periods'),
            ('anat_control.controller_node', ['-p', 'state_timeout:=0.001'],
             'state_timeout = 0.001 s must be at least two periods'),
            ('anat_control.controller_node', ['-p', 'soft_limit_margin:=0.6'],
             'soft_limit_margin out of range'),
            ('anat_control.ik_node', ['-p', 'plan_headroom:=0.0'],
             'plan_headroom out of range')):
        result = subprocess.run([sys.executable, *node_args(module, *ros_args)],
                                capture_output=True, text=True, timeout=60,
                                env=ros_env(domain))
        assert result.returncode == 2, (ros_args, result.stdout, result.stderr)
        assert message in result.stderr, (ros_args, result.stderr)
        assert 'Traceback' not in result.stderr


def test_urdf_path_parameter_overrides_the_model(tmp_path):
    """A node loads the URDF named by urdf_path: a 6-module ANAT needs 7 gains, not 5."""
    from anat_description.urdf_builder import make_urdf

    params = AnatParameters(n_modules=6, module_effort=(5.0,) * 6, module_damping=(0.1,) * 6)
    urdf = tmp_path / 'anat6.urdf'
    urdf.write_text(make_urdf(params))
    result = subprocess.run(
        [sys.executable, *node_args('anat_control.controller_node', '-p', f'urdf_path:={urdf}',
                                    '-p', "locked_joints:=['joint8', 'joint9']")],
        capture_output=True, text=True, timeout=60, env=ros_env(new_domain_id()))
    assert result.returncode == 2, result.stderr
    assert 'kp and kd have 5 gains, the model has 7 active joints' in result.stderr


def test_live_parameter_set_is_validated(tmp_path):
    """A live set of a bad gain is refused with the reason; a good one takes effect."""
    domain = new_domain_id()
    args = node_args('anat_control.controller_node')
    with started(args, domain, tmp_path / 'controller.log'):
        bad = probe(domain, 'set', '/anat_controller', 'kd', '[80.0, 1.85, 2.0, 0.0, 12.0]')
        good = probe(domain, 'set', '/anat_controller', 'kp', '[90.0, 35.0, 25.0, 25.0, 20.0]')
        short = probe(domain, 'set', '/anat_controller', 'kp', '[1.0]')
    assert json.loads(bad.stdout) == [{'successful': False,
                                       'reason': 'kd[3] = 0.0 must be > 0'}]
    assert json.loads(good.stdout) == [{'successful': True, 'reason': ''}]
    refused = json.loads(short.stdout)[0]
    assert not refused['successful'] and 'kp has 1 gains but kd has 5' in refused['reason']
    assert 'gains now kp = [90.0' in (tmp_path / 'controller.log').read_text()


def test_node_death_is_reported(tmp_path):
    """A node that dies makes anat_experiment exit non-zero, naming it with its log."""
    domain = new_domain_id()
    params = tmp_path / 'bad.yaml'
    params.write_text(json.dumps({'/**/anat_controller': {'ros__parameters': {
        'kp': [80.0, 35.0, 25.0, 25.0, -20.0]}}}))
    result, metrics = experiment(tmp_path / 'run', domain, '--params', str(params),
                                 timeout=120.0)
    assert result.returncode != 0 and not metrics
    assert 'anat_controller' in result.stderr and 'kp[4] = -20.0 must be > 0' in result.stderr


def test_lockstep_plant_waits_for_commands_and_reports_the_timeout(tmp_path):
    """Alone in lockstep, the plant never advances, republishes its step, reports the wait."""
    domain = new_domain_id()
    args = node_args('anat_hw_bridge.mock_plant_node', '-p', 'mode:=lockstep',
                     '-p', 'lockstep_timeout:=0.5')
    log = tmp_path / 'plant.log'
    with started(args, domain, log):
        seen = probe(domain, 'record', '3', str(tmp_path / 'seen.json'))
    got = json.loads((tmp_path / 'seen.json').read_text())['messages']
    assert seen.returncode == 0, seen.stderr
    assert len(got['joint_states']) >= 5  # republished while waiting
    assert {ns(m['header']['stamp']) for m in got['joint_states']} == {0}
    assert {ns(m['clock']) for m in got['/clock']} == {0}
    plant = [s for m in got['/diagnostics'] for s in m['status']
             if s['name'] == '/anat_mock_plant']
    values = {kv['key']: kv['value'] for kv in plant[-1]['values']}
    assert values['timeouts'] == '1' and values['steps'] == '0'
    assert plant[-1]['level'] == [1]  # WARN
    assert 'no effort_command for t = 0.000 s' in log.read_text()


def test_realtime_plant_holds_against_gravity_without_commands(tmp_path):
    """With no command at all, the drive's hold carries joint 1: it does not fall.

    The applied effort is the gravity torque (about 63 N on joint 1, none on the modules,
    whose axes are vertical); the PD has nothing to correct.
    """
    domain = new_domain_id()
    args = node_args('anat_hw_bridge.mock_plant_node', '-p', 'rate:=200.0')
    with started(args, domain, tmp_path / 'plant.log'):
        seen = probe(domain, 'record', '2.5', str(tmp_path / 'seen.json'))
    assert seen.returncode == 0, seen.stderr
    states = json.loads((tmp_path / 'seen.json').read_text())['messages']['joint_states']
    assert len(states) > 50
    mid = 0.5 * (AnatParameters().stroke[0] + AnatParameters().stroke[1])
    assert all(s['position'][0] == pytest.approx(mid, abs=1e-6) for s in states)
    weight = 6.4 * 9.81  # [N] everything joint 1 lifts (anat_description.parameters)
    assert all(s['effort'][0] == pytest.approx(weight, rel=1e-3) for s in states[1:])
    assert all(abs(e) < 1e-6 for s in states[1:] for e in s['effort'][1:])


def test_controller_refuses_bad_reference_points_and_stays_safe(tmp_path):
    """Points beyond the stroke, before their stamp, short, or too fast are refused.

    Against the running controller and plant (real time, one process each): the
    controller stays up, counts each kind in /diagnostics, and every effort it commands
    stays finite and within the URDF limits (it holds: no valid reference arrives).
    """
    domain = new_domain_id()
    plant = node_args('anat_hw_bridge.mock_plant_node', '-p', 'rate:=200.0')
    controller = node_args('anat_control.controller_node', '-p', 'rate:=200.0')
    with started(plant, domain, tmp_path / 'plant.log'), \
            started(controller, domain, tmp_path / 'controller.log') as proc:
        seen = probe(domain, 'inject', '6', str(tmp_path / 'inject.json'))
        assert proc.poll() is None, (tmp_path / 'controller.log').read_text()
    assert seen.returncode == 0, seen.stderr
    data = json.loads((tmp_path / 'inject.json').read_text())
    values = data['diagnostics']
    for kind in ('position_limit', 'negative_time', 'length', 'velocity_limit'):
        assert int(values[f'refused_{kind}']) > 0, values
    limits = load_model().model.effortLimit
    assert data['efforts'], 'the controller commanded nothing'
    for effort in data['efforts']:
        assert np.all(np.isfinite(effort)) and np.all(np.abs(effort) <= limits + 1e-9)


def test_emergency_stop_topic_latches_from_a_plain_publisher(tmp_path):
    """A plain publisher of emergency_stop (reliable, volatile) latches the e-stop.

    As `ros2 topic pub emergency_stop std_msgs/Bool "data: true"` would: the
    controller's latched emergency_stop_active turns true.
    """
    domain = new_domain_id()
    with started(node_args('anat_control.controller_node'), domain,
                 tmp_path / 'controller.log'):
        result = probe(domain, 'estop_topic')
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout.strip().splitlines()[-1])['seen']
    assert seen and seen[0] is False and seen[-1] is True, seen
    assert 'EMERGENCY STOP from the emergency_stop topic' in (
        tmp_path / 'controller.log').read_text()


@pytest.mark.parametrize('mode, rectangle, reason', [
    ('lockstep', {'lap_duration': 1.0}, 'joint2 acceleration'),
    ('realtime', {'center': [0.10, 0.0, 0.25], 'u': [1.0, 0.0, 0.0], 'v': [0.0, 1.0, 0.0],
                  'width': 0.3, 'height': 0.3}, 'joint2 position reaches'),
])
def test_infeasible_rectangles_are_refused_before_motion(tmp_path, mode, rectangle, reason):
    """A 1 s lap, and a rectangle around the joint-2 axis: the IK refuses them.

    The IK checks the whole plan (workspace_plan) before it integrates any of it; the
    command exits with code 3 and the reason, which names the joint, the limit and the
    time; no metrics (nothing ran). In real time at 250 Hz: the refusal comes before any
    motion, whatever the rate.
    """
    domain = new_domain_id()
    params = tmp_path / 'rectangle.yaml'
    params.write_text(json.dumps({'/**/anat_rectangle_trajectory': {
        'ros__parameters': rectangle}}))
    rate = [] if mode == 'lockstep' else ['--rate', '250']
    result, metrics = experiment(tmp_path / 'run', domain, '--mode', mode, '--layout',
                                 'processes', '--params', str(params), *rate, timeout=120.0)
    assert result.returncode == 3, result.stderr
    assert not metrics
    assert 'trajectory refused before motion: ' + reason in result.stderr, result.stderr
    assert ' at t = ' in result.stderr
