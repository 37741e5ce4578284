"""``anat_experiment``: the simulated rectangle experiment over ROS 2, in one command.

Starts the mock plant, the controller, the IK and the rectangle publisher as separate
processes on localhost-only DDS with their own domain id, runs N laps, records the
tracking from the topics, prints the error table next to the paper's 0.075 rad, writes
``metrics.json`` and stops every process it started. A node that dies makes the
command exit non-zero with the node's name and the tail of its log.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from anat_control.ik import ClikIntegrator
from anat_control.ik_node import IK_SPECS, ik_config
from anat_control.metrics import ErrorAccumulator, Metrics, format_table
from anat_description.errors import AnatError, ConfigError
from anat_description.node_utils import (
    LATCHED_QOS,
    MODEL_SPECS,
    duration_to_ns,
    model_from_parameters,
    reliable_qos,
    stamp_to_ns,
)
from anat_description.param_files import node_parameters, read_parameter_file
from anat_trajectory.rectangle import Rectangle, rectangle_config
from anat_trajectory.trajectory_node import SPECS as TRAJECTORY_SPECS

MODES = ('lockstep', 'realtime')
#: The recorder's queues hold a whole run's bursts; the latched one also the history.
DEEP_RECORD_QOS = reliable_qos(20000)
DEEP_REFERENCE_QOS = reliable_qos(20000, latched=True)
#: (node name, module) in start order; the trajectory comes last, once the loop is up.
NODES = (
    ('anat_mock_plant', 'anat_hw_bridge.mock_plant_node'),
    ('anat_controller', 'anat_control.controller_node'),
    ('anat_ik', 'anat_control.ik_node'),
    ('anat_rectangle_trajectory', 'anat_trajectory.trajectory_node'),
)


@dataclass
class Plan:
    """What the run will do, computed before any process starts."""

    mode: str
    rate: float  # [Hz]
    laps: int
    namespace: str
    user_params: Path | None
    generated: dict[str, dict[str, Any]] = field(default_factory=dict)
    joints: tuple[str, ...] = ()
    controller: str = 'hierarchical'
    motion_s: float = 0.0  # [s] planned hold + laps, in the run's time


def plan_run(args: argparse.Namespace) -> Plan:
    """Validate the options, read the user's parameters, and compute the start state."""
    if args.mode not in MODES:
        raise ConfigError(f'--mode {args.mode!r} must be one of {list(MODES)}')
    files = read_parameter_file(args.params) if args.params is not None else {}
    ns = '/' + args.namespace.strip('/') if args.namespace.strip('/') else ''
    traj = node_parameters(files, 'anat_rectangle_trajectory', ns)
    laps = int(args.laps if args.laps is not None else traj.get('laps', 1))
    rate = float(args.rate if args.rate is not None else
                 node_parameters(files, 'anat_controller', ns).get('rate', 1000.0))
    if laps < 1:
        raise ConfigError(f'--laps {laps} must be >= 1')
    if not 1.0 <= rate <= 10000.0:
        raise ConfigError(f'--rate {rate} must be within [1, 10000] Hz')
    # The plant's model, as the nodes will load it (its own entry wins over the
    # trajectory's); the start configuration is solved on it.
    model_values = {name: default for name, (default, _) in MODEL_SPECS.items()}
    for entry in (traj, node_parameters(files, 'anat_mock_plant', ns)):
        model_values.update({k: v for k, v in entry.items() if k in MODEL_SPECS})
    anat = model_from_parameters(model_values)
    rect = Rectangle(rectangle_config({**traj, 'laps': laps}))
    rect.check_reachable(anat.workspace())
    ik_values = {name: default for name, (default, _) in IK_SPECS.items()}
    ik_values.update(node_parameters(files, 'anat_ik', ns))
    start = rect.sample(rect.config.t_start)
    q0 = ClikIntegrator(anat, ik_config(ik_values)).start(start.x, start.x_dot,
                                                        start.x_ddot).q
    sim_time = args.mode == 'lockstep'
    plant: dict[str, Any] = {'mode': args.mode, 'rate': rate, 'use_sim_time': False}
    if 'initial_positions' not in node_parameters(files, 'anat_mock_plant', ns):
        plant['initial_positions'] = [float(q) for q in q0]
    generated = {
        '/**/anat_mock_plant': {'ros__parameters': plant},
        '/**/anat_controller': {'ros__parameters': {'mode': args.mode, 'rate': rate,
                                                    'use_sim_time': sim_time}},
        '/**/anat_ik': {'ros__parameters': {'use_sim_time': sim_time}},
        # The IK and this command's recorder: the motion waits for both to listen.
        '/**/anat_rectangle_trajectory': {'ros__parameters': {
            'laps': laps, 'rate': rate, 'use_sim_time': sim_time,
            'wait_for_subscribers': 2}},
    }
    controller = str(node_parameters(files, 'anat_controller', ns).get('controller',
                                                                      'hierarchical'))
    start_delay = float(traj.get('start_delay', TRAJECTORY_SPECS['start_delay'][0]))
    return Plan(args.mode, rate, laps, ns, args.params, generated, anat.joint_names,
                controller, start_delay + rect.duration)


class Recorder(Node):
    """Collects the tracking error, the tool position and the planned timeline."""

    def __init__(self, namespace: str) -> None:
        """Subscribe to the robot's topics under ``namespace``."""
        super().__init__('anat_experiment_recorder', namespace=namespace or '/')
        self.errors: dict[int, np.ndarray] = {}  # stamp ns -> q_d - q
        self.tool: dict[int, np.ndarray] = {}  # stamp ns -> measured tool position
        self.desired_t: list[int] = []
        self.desired_x: dict[int, np.ndarray] = {}
        self.t_begin: int | None = None
        self.t_end: int | None = None
        self.newest_error = -1  # [ns] newest stamp seen, so finished() is O(1)
        self.newest_tool = -1
        self.error_sub = self.create_subscription(
            JointState, 'anat_controller/tracking_error', self._on_error, DEEP_RECORD_QOS)
        self.tool_sub = self.create_subscription(PointStamped, 'tool_position', self._on_tool,
                                                 DEEP_RECORD_QOS)
        self.create_subscription(MultiDOFJointTrajectory, 'workspace_reference',
                                 self._on_reference, DEEP_REFERENCE_QOS)
        self.create_subscription(PathMsg, 'workspace_path', self._on_path, LATCHED_QOS)

    def _on_error(self, msg: JointState) -> None:
        t = stamp_to_ns(msg.header.stamp)
        self.errors[t] = np.asarray(msg.position, dtype=float)
        self.newest_error = max(self.newest_error, t)

    def _on_tool(self, msg: PointStamped) -> None:
        p = msg.point
        t = stamp_to_ns(msg.header.stamp)
        self.tool[t] = np.array([p.x, p.y, p.z])
        self.newest_tool = max(self.newest_tool, t)

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        base = stamp_to_ns(msg.header.stamp)
        for point in msg.points:
            t = base + duration_to_ns(point.time_from_start)
            if t not in self.desired_x:
                if self.desired_t and t < self.desired_t[-1]:
                    bisect.insort(self.desired_t, t)
                else:
                    self.desired_t.append(t)
            p = point.transforms[0].translation
            self.desired_x[t] = np.array([p.x, p.y, p.z])

    def _on_path(self, msg: PathMsg) -> None:
        if msg.poses:
            self.t_begin = stamp_to_ns(msg.header.stamp)
            self.t_end = stamp_to_ns(msg.poses[-1].header.stamp)

    def finished(self) -> bool:
        """True once the controller has reported a tick at or after the end of the run."""
        return (self.t_end is not None and self.newest_error >= self.t_end
                and self.newest_tool >= self.t_end)

    def desired_at(self, t_ns: int) -> np.ndarray | None:
        """x_d at ``t_ns`` [m], interpolated between the published points."""
        times = self.desired_t
        i = bisect.bisect_left(times, t_ns)
        if i < len(times) and times[i] == t_ns:
            return self.desired_x[t_ns]
        if i == 0 or i == len(times):
            return None
        t0, t1 = times[i - 1], times[i]
        w = (t_ns - t0) / (t1 - t0)
        return self.desired_x[t0] + w * (self.desired_x[t1] - self.desired_x[t0])

    def metrics(self, plan: Plan) -> tuple[Metrics, dict[str, Any]]:
        """Summarise the ticks within [begin, end] of the planned motion."""
        if self.t_begin is None or self.t_end is None:
            raise AnatError('no workspace_path was received: the run has no timeline')
        accumulator = ErrorAccumulator(plan.joints)
        ticks = sorted(t for t in self.errors if self.t_begin <= t <= self.t_end)
        for t in ticks:
            accumulator.add_joint(self.errors[t])
        samples = sorted(t for t in self.tool if self.t_begin <= t <= self.t_end)
        unmatched = 0
        for t in samples:
            x_d = self.desired_at(t)
            if x_d is None:
                unmatched += 1
                continue
            accumulator.add_workspace(float(np.linalg.norm(x_d - self.tool[t])))
        duration = (self.t_end - self.t_begin) * 1e-9
        expected = int(round(duration * plan.rate)) + 1
        metrics = accumulator.metrics(laps=plan.laps, mode=plan.mode, controller=plan.controller,
                                      control_rate_hz=plan.rate, duration_s=duration)
        extra = {'ticks': len(ticks), 'expected_ticks': expected,
                 'tool_samples': len(samples) - unmatched}
        return metrics, extra


class Processes:
    """The node processes of a run; always stopped, by pid, when the run ends."""

    def __init__(self, out: Path, env: dict[str, str]) -> None:
        """Nothing runs yet; logs go to ``out``/logs."""
        self.logs = out / 'logs'
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.running: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, module: str, ros_args: list[str]) -> None:
        """Start ``python -m module --ros-args ...`` with its output in logs/<name>.log."""
        log = (self.logs / f'{name}.log').open('wb')
        self.running[name] = subprocess.Popen(
            [sys.executable, '-m', module, '--ros-args', *ros_args], stdout=log,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=self.env)
        log.close()

    def dead(self) -> str | None:
        """Name of a node that has exited, if any."""
        for name, proc in self.running.items():
            if proc.poll() is not None:
                return name
        return None

    def tail(self, name: str, lines: int = 20) -> str:
        """The last lines of a node's log."""
        path = self.logs / f'{name}.log'
        text = path.read_text(encoding='utf-8', errors='replace') if path.exists() else ''
        return '\n'.join(text.splitlines()[-lines:])

    def stop(self) -> None:
        """SIGINT every node, then SIGTERM and SIGKILL what is still alive."""
        for sig, wait in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [p for p in self.running.values() if p.poll() is None]
            for proc in alive:
                proc.send_signal(sig)
            deadline = time.monotonic() + wait
            for proc in alive:
                try:
                    proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass


def run(args: argparse.Namespace) -> int:
    """Plan, start, record, stop, report. Returns the process exit code."""
    plan = plan_run(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    generated = out / 'generated_params.yaml'
    generated.write_text(yaml.safe_dump(plan.generated, sort_keys=False), encoding='utf-8')
    domain = args.domain_id if args.domain_id is not None else 10 + os.getpid() % 90
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    ros_args = ['-r', f'__ns:={plan.namespace or "/"}']
    if plan.namespace and plan.mode == 'lockstep':
        # Each simulated robot keeps its own clock, so several lockstep runs share a domain.
        ros_args += ['-r', f'/clock:={plan.namespace}/clock']
    if plan.user_params is not None:
        ros_args += ['--params-file', str(plan.user_params)]
    ros_args += ['--params-file', str(generated)]
    processes = Processes(out, env)
    rclpy.init(args=[])
    recorder = Recorder(plan.namespace)
    try:
        failure = None
        for name, module in NODES:
            if name == 'anat_rectangle_trajectory':
                failure = _wait_for_loop(recorder, processes, plan, args.startup_timeout)
                if failure is not None:
                    break
            processes.start(name, module, ros_args)
        if failure is None:
            failure = _record(recorder, processes, args.timeout, plan)
        if failure is not None:
            print(f'anat_experiment: {failure}', file=sys.stderr)
            return 1
        metrics, extra = recorder.metrics(plan)
    finally:
        processes.stop()
        recorder.destroy_node()
        rclpy.try_shutdown()
    document = {**metrics.to_dict(), **extra, 'namespace': plan.namespace,
                'domain_id': domain}
    (out / 'metrics.json').write_text(json.dumps(document, indent=2) + '\n', encoding='utf-8')
    print(format_table(metrics))
    if extra['ticks'] < extra['expected_ticks']:
        print(f"note: {extra['expected_ticks'] - extra['ticks']} of {extra['expected_ticks']} "
              'control ticks missing: the loop ran below its rate or records were lost',
              file=sys.stderr)
    print(f'metrics written to {out / "metrics.json"}')
    return 0


def _wait_for_loop(recorder: Recorder, processes: Processes, plan: Plan,
                   timeout: float) -> str | None:
    """Wait until plant, controller and IK are up and the recorder hears the controller.

    Only then does the trajectory start: the recorder must not miss the first ticks, and
    the IK's output must already have its listener. Returns a failure message, or None.
    """
    ns = plan.namespace + '/'
    topics = [ns + 'joint_states', ns + 'effort_command', ns + 'joint_reference']
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (all(recorder.count_publishers(t) > 0 for t in topics)
                and recorder.count_subscribers(ns + 'joint_reference') > 0
                and recorder.error_sub.get_publisher_count() > 0
                and recorder.tool_sub.get_publisher_count() > 0):
            return None
        failure = _death(processes)
        if failure is not None:
            return failure
        rclpy.spin_once(recorder, timeout_sec=0.1)
    return (f'the loop did not come up within {timeout:g} s (waiting for publishers on '
            f"{topics} and the controller's records)")


def _death(processes: Processes) -> str | None:
    """A message naming a node that exited, with the end of its log; None if all run."""
    dead = processes.dead()
    if dead is None:
        return None
    code = processes.running[dead].returncode
    return f'node {dead} exited with code {code}; the end of its log:\n{processes.tail(dead)}'


def _record(recorder: Recorder, processes: Processes, timeout: float | None,
            plan: Plan) -> str | None:
    """Spin until the run is over; return a failure message, or None."""
    limit = timeout if timeout is not None else 60.0 + 10.0 * plan.motion_s
    deadline = time.monotonic() + limit
    while not recorder.finished():
        failure = _death(processes)
        if failure is not None:
            return failure
        if time.monotonic() > deadline:
            return f'the run did not finish within {limit:g} s'
        rclpy.spin_once(recorder, timeout_sec=0.05)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_experiment``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--laps', type=int, default=None, help='laps of the rectangle '
                        '(default: the parameter file, else 1)')
    parser.add_argument('--mode', default='lockstep', help=f'one of {list(MODES)}')
    parser.add_argument('--out', default='out', help='folder for metrics.json and logs')
    parser.add_argument('--params', type=Path, default=None,
                        help='extra ROS parameters YAML for the nodes')
    parser.add_argument('--rate', type=float, default=None, help='control rate [Hz] '
                        '(default: the parameter file, else 1000)')
    parser.add_argument('--namespace', default='', help='namespace of the robot')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID for the run (default: from the process id)')
    parser.add_argument('--timeout', type=float, default=None,
                        help='wall-clock limit of the run [s]')
    parser.add_argument('--startup-timeout', type=float, default=60.0,
                        help='wall-clock limit for the nodes to come up [s]')
    args = parser.parse_args(argv)
    try:
        return run(args)
    except AnatError as exc:
        print(f'anat_experiment: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    raise SystemExit(main())
