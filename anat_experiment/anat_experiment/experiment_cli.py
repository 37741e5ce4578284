"""``anat_experiment``: the simulated rectangle experiment over ROS 2, in one command.

Starts the mock plant, the controller, the IK and the rectangle publisher on
localhost-only DDS with their own domain id, in the processes of ``--layout``
(:data:`anat_bringup.graph.LAYOUTS`; by default the loop composed in one process and the
reference pipeline in another), runs N laps,
records the tracking from the topics (lockstep with a bag: reads it from the bag, as
``anat_report`` does, and only follows the run live), prints the error table next to
the paper's 0.075 rad, writes ``metrics.json`` and stops every process it started. A
process that dies makes the command exit non-zero with its name and the tail of its
log. A
trajectory the IK refuses before motion (beyond a joint's limits) ends the command with
exit code 3 and the IK's reason (joint, limit, time).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from anat_bringup.graph import (
    ALL_NODES,
    LAYOUTS,
    MODES,
    PLANT,
    PLANTS,
    SIMULATED_MCUS,
    GraphPlan,
    plan_graph,
    process_groups,
)
from anat_description.errors import AnatError, ConfigError
from anat_description.model import AnatModel
from anat_experiment.bag import STORAGES, BagReader
from anat_experiment.metrics import Metrics, RunRecords, format_table
from anat_ros_util.discovery import use_discovery_profile
from anat_ros_util.executors import DEFAULT_EXECUTOR, EXECUTORS, make_executor, spin_for
from anat_ros_util.qos import DIAGNOSTICS_QOS, LATCHED_QOS, reliable_qos
from anat_ros_util.scheduling import parse_cpus

#: The recorder's queues hold a whole run's bursts, and the history its writers kept
#: for late joiners (the records and the references are latched).
DEEP_LATCHED_QOS = reliable_qos(20000, latched=True)
#: As ros2_control's controller manager (thread_priority 50).
DEFAULT_LOOP_PRIORITY = 50
#: The bag recorder's process (``anat_record``), in OUT/logs.
BAG_PROCESS = 'anat_record'
#: ROS_DOMAIN_ID values that Fast DDS accepts.
DOMAIN_IDS = range(0, 233)


#: [ns] How far past the end of the motion the tool stream runs before the tracking error
#: stream is taken as complete short of the end: the controller publishes no tracking
#: error while it holds for want of a reference (no plan to compare with), and sends each
#: error before the tool position of the same tick.
END_LINGER_NS = 500_000_000


def run_over(end: int | None, tool: int, error: int | None, true: int | None) -> bool:
    """Whether the streams' newest stamps [ns] have reached the end [ns] of the run.

    ``error``, ``true``: None when the stream is not recorded. The tool position comes
    with every command, tracking or holding; the tracking error only with a plan, so a
    controller that held through the end of the motion (a reference pipeline that fell
    behind on a starved host) ends its error stream early: once the tool stream is
    END_LINGER_NS past the end, the run is over.
    """
    if end is None or tool < end:
        return False
    errors_done = error is None or error >= end or tool >= end + END_LINGER_NS
    return errors_done and (true is None or true >= end)


class Recorder(Node):
    """Collects the tracking error, the tool position, the references and the true state."""

    def __init__(self, namespace: str, anat: AnatModel, true_state: bool,
                 executor: str = DEFAULT_EXECUTOR, robot: str = 'anat_mock_plant',
                 follow_only: bool = False) -> None:
        """Subscribe to the robot's topics under ``namespace``; spun by ``executor``.

        ``true_state``: also record the plant's true state and the joint reference, for
        the ``*_true_*`` figures (lockstep; in real time the extra load would cost ticks).
        ``robot``: the node whose /diagnostics carry the loop's figures (the mock plant
        or the bridge). ``follow_only``: a bag records the run, and the metrics come
        from it: this node only follows the run to its end (the tool position, the
        timeline, /diagnostics), so that the loop serves one recorder of its streams,
        not two.
        """
        super().__init__('anat_experiment_recorder', namespace=namespace or '/')
        self.anat = anat
        self.records = RunRecords(anat)
        self.follow_only = follow_only
        self.newest_error = -1  # [ns] newest stamp seen, so finished() is O(1)
        self.newest_tool = -1
        self.newest_true = -1
        self.error_sub = None if follow_only else self.create_subscription(
            JointState, 'anat_controller/tracking_error', self._on_error, DEEP_LATCHED_QOS)
        self.tool_sub = self.create_subscription(PointStamped, 'tool_position', self._on_tool,
                                                 DEEP_LATCHED_QOS)
        self.true_sub = (self.create_subscription(
            JointState, 'anat_mock_plant/true_joint_states', self._on_true_state,
            DEEP_LATCHED_QOS) if true_state and not follow_only else None)
        self.armed = False
        # (stamp [ns], arrival [s, monotonic]) of the first and last record of the motion.
        self.first_motion: tuple[int, float] | None = None
        self.last_motion: tuple[int, float] | None = None
        if true_state and not follow_only:
            self.create_subscription(JointTrajectory, 'joint_reference',
                                     self._on_joint_reference, DEEP_LATCHED_QOS)
        self.create_subscription(PathMsg, 'workspace_path', self._on_path, LATCHED_QOS)
        self.plant_name = f"{namespace.rstrip('/')}/{robot}"
        self.ik_name = f"{namespace.rstrip('/')}/anat_ik"
        self.ik_failure: str | None = None  # the IK's ERROR: a refused or stopped motion
        self.plant_status: dict[str, str] = {}  # the plant's newest diagnostics values
        self.plant_reports = 0
        # It takes 2 kHz of records: on the faster executor it costs the machine, whose
        # cores the loop shares, the least.
        self.spinner = make_executor(executor)
        self.spinner.add_node(self)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self.plant_name:
                self.plant_status = {kv.key: kv.value for kv in status.values}
                self.plant_reports += 1
            elif (status.name == self.ik_name and status.level == DiagnosticStatus.ERROR
                  and self.ik_failure is None):
                self.ik_failure = status.message

    def loop_figures(self) -> dict[str, float]:
        """Realtime: the plant's figures of the loop (periods answered on time, latency)."""
        out: dict[str, float] = {}
        for key in ('periods', 'states_sent', 'answered_on_time', 'answered_late',
                    'missed_periods', 'on_time_fraction', 'command_latency_p50_ms',
                    'command_latency_p99_ms', 'command_latency_max_ms',
                    'command_latency_max_at_s',
                    # the bridge's: the link's figures
                    'states', 'dropped_states', 'round_trip_p50_ms', 'round_trip_p99_ms',
                    'frames_rx_per_s', 'frames_tx_per_s', 'crc_errors', 'resyncs',
                    'clamped', 'safe_outputs', 'link_losses'):
            if key in self.plant_status:
                out[key] = float(self.plant_status[key])
        return out

    def arm(self) -> None:
        """Listen to the workspace reference, once the records are heard.

        The trajectory counts this listener and starts its timeline only then.
        """
        if not self.armed:
            if self.follow_only:  # counted by the trajectory, the bag keeps the points
                self.create_subscription(MultiDOFJointTrajectory, 'workspace_reference',
                                         lambda _: None, DEEP_LATCHED_QOS, raw=True)
            else:
                self.create_subscription(MultiDOFJointTrajectory, 'workspace_reference',
                                         self._on_workspace_reference, DEEP_LATCHED_QOS)
            self.armed = True

    def _on_error(self, msg: JointState) -> None:
        t = self.records.add_error(msg)
        self.newest_error = max(self.newest_error, t)
        self._note_motion(t)

    def _on_tool(self, msg: PointStamped) -> None:
        t = self.records.add_tool(msg)
        self.newest_tool = max(self.newest_tool, t)
        if self.follow_only:  # no tracking errors here: the pace from the tool's stamps
            self._note_motion(t)

    def _note_motion(self, t: int) -> None:
        """Keep the stamp [ns] and arrival of the first and last record of the motion."""
        if self.records.motion(t):
            wall = time.monotonic()
            if self.first_motion is None:
                self.first_motion = (t, wall)
            self.last_motion = (t, wall)

    def _on_true_state(self, msg: JointState) -> None:
        self.newest_true = max(self.newest_true, self.records.add_true(msg))

    def _on_workspace_reference(self, msg: MultiDOFJointTrajectory) -> None:
        self.records.add_workspace_reference(msg)

    def _on_joint_reference(self, msg: JointTrajectory) -> None:
        self.records.add_joint_reference(msg)

    def _on_path(self, msg: PathMsg) -> None:
        self.records.add_path(msg)

    def finished(self) -> bool:
        """True once every recorded stream has reached the end of the run (:func:`run_over`).

        The streams come from different writers, so their last samples arrive in any
        order; each one is waited for.
        """
        return run_over(self.records.t_end, self.newest_tool,
                        None if self.error_sub is None else self.newest_error,
                        None if self.true_sub is None else self.newest_true)

    def real_time_factor(self) -> float | None:
        """Simulated seconds per wall-clock second over the motion, as records arrived."""
        if self.first_motion is None or self.last_motion is None:
            return None
        wall = self.last_motion[1] - self.first_motion[1]
        sim = (self.last_motion[0] - self.first_motion[0]) * 1e-9
        return sim / wall if wall > 0.0 else None

    def metrics(self, plan: GraphPlan) -> tuple[Metrics, dict[str, Any]]:
        """Summarise the samples within [begin, end] of the planned motion."""
        metrics, extra = self.records.metrics(plan.joints, laps=plan.laps, mode=plan.mode,
                                              controller=plan.controller, rate=plan.rate)
        return metrics, {**extra, 'real_time_factor': self.real_time_factor()}


class Processes:
    """The node processes of a run; always stopped, by pid, when the run ends."""

    def __init__(self, out: Path, env: dict[str, str]) -> None:
        """Nothing runs yet; logs go to ``out``/logs."""
        self.logs = out / 'logs'
        self.logs.mkdir(parents=True, exist_ok=True)
        self.env = env
        self.running: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, module: str, ros_args: list[str] | None,
              options: Sequence[str] = ()) -> None:
        """Start ``python -m module options --ros-args ...``, output in logs/<name>.log.

        ``ros_args`` None: a program that is no ROS node (the emulator).
        """
        log = (self.logs / f'{name}.log').open('wb')
        ros = ['--ros-args', *ros_args] if ros_args is not None else []
        self.running[name] = subprocess.Popen(
            [sys.executable, '-m', module, *options, *ros], stdout=log,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=self.env)
        log.close()

    def cpu_seconds(self) -> dict[str, float]:
        """User + system CPU time [s] used so far by each running process (Linux /proc)."""
        ticks = os.sysconf('SC_CLK_TCK')
        out = {}
        for name, proc in self.running.items():
            try:
                fields = Path(f'/proc/{proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            out[name] = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
        return out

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

    def stop(self, last: str | None = None) -> int | None:
        """SIGINT every process, then SIGTERM and SIGKILL what is still alive.

        ``last``: a process stopped only once the others have (a recorder that writes
        what they sent); its exit code is returned (None if it did not run).
        """
        groups = [[p for name, p in self.running.items() if name != last]]
        if last in self.running:
            groups.append([self.running[last]])
        for group in groups:
            for sig, wait in ((signal.SIGINT, 10.0), (signal.SIGTERM, 3.0),
                              (signal.SIGKILL, 3.0)):
                alive = [p for p in group if p.poll() is None]
                for proc in alive:
                    proc.send_signal(sig)
                deadline = time.monotonic() + wait
                for proc in alive:
                    try:
                        proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                    except subprocess.TimeoutExpired:
                        pass
        return self.running[last].returncode if last in self.running else None


def split_cpus(choice: str, available: set[int] | None = None
               ) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(the loop's CPUs, everyone else's) for ``--loop-cpus``; () for no pinning.

    'auto': with two CPUs or more, the last one for the loop, the rest for the others
    (as an isolated core on a real-time machine); 'none': no pinning; a list: those for
    the loop, the remaining ones for the others.
    """
    cpus = sorted(available if available is not None else os.sched_getaffinity(0))
    if choice == 'none' or (choice == 'auto' and len(cpus) < 2):
        return (), ()
    loop = (cpus[-1],) if choice == 'auto' else parse_cpus(choice)
    missing = set(loop) - set(cpus)
    if missing:
        raise ConfigError(f'--loop-cpus {choice}: CPUs {sorted(missing)} are not available; '
                          f'this process may use {cpus}')
    return loop, tuple(c for c in cpus if c not in loop) or loop


def cpu_list(cpus: Sequence[int]) -> str:
    """(0, 2) -> '0,2'."""
    return ','.join(str(c) for c in cpus)


def choose_domain_id(requested: int | None, environ: dict[str, str]) -> tuple[int, bool]:
    """The run's ROS_DOMAIN_ID and whether it was picked here.

    ``--domain-id`` wins, then an exported ROS_DOMAIN_ID (so a user can echo the run
    from another terminal); only when neither is set is an isolated one picked.
    """
    if requested is not None:
        domain, source = requested, '--domain-id'
    elif environ.get('ROS_DOMAIN_ID', '').strip():
        text = environ['ROS_DOMAIN_ID'].strip()
        try:
            domain = int(text)
        except ValueError:
            raise ConfigError(f'ROS_DOMAIN_ID = {text!r} must be an integer in '
                              f'[{DOMAIN_IDS.start}, {DOMAIN_IDS.stop - 1}]') from None
        source = 'ROS_DOMAIN_ID'
    else:
        return 10 + os.getpid() % 90, True
    if domain not in DOMAIN_IDS:
        raise ConfigError(f'{source} = {domain} must be in '
                          f'[{DOMAIN_IDS.start}, {DOMAIN_IDS.stop - 1}]')
    return domain, False


def run(args: argparse.Namespace) -> int:
    """Plan, start, record, stop, report. Returns the process exit code."""
    # The trajectory waits for the IK, this command's recorder and the user's listeners.
    if args.wait_for_listeners < 0:
        raise ConfigError(f'--wait-for-listeners {args.wait_for_listeners} must be >= 0')
    out = Path(args.out).resolve()
    link = out / 'mcu'  # the emulator's pty
    bagging = not args.no_bag
    replay = _replay_source(args)
    plan = plan_graph(args.mode, rate=args.rate, laps=args.laps, namespace=args.namespace,
                      params_file=args.params,
                      recorders=1 + int(bagging) + args.wait_for_listeners,
                      plant=args.plant,
                      port=str(link) if args.plant in SIMULATED_MCUS else None,
                      state_publisher=args.state_publisher == 'anat')
    domain, picked = choose_domain_id(args.domain_id, dict(os.environ))
    if picked:
        print(f'anat_experiment: no ROS_DOMAIN_ID set; the run uses the isolated domain '
              f'{domain} (export ROS_DOMAIN_ID={domain} to echo it)', file=sys.stderr)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f'--out {out}: cannot create the folder '
                          f'({exc.strerror or exc})') from None
    generated = out / 'generated_params.yaml'
    generated.write_text(yaml.safe_dump(plan.parameter_file(), sort_keys=False),
                         encoding='utf-8')
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    ros_args = ['-r', f'__ns:={plan.namespace or "/"}']
    for source, target in plan.remappings():
        ros_args += ['-r', f'{source}:={target}']
    if plan.params_file is not None:
        ros_args += ['--params-file', str(plan.params_file)]
    ros_args += ['--params-file', str(generated)]
    processes = Processes(out, env)
    use_discovery_profile()
    rclpy.init(args=[])
    lockstep = plan.mode == 'lockstep'
    # The true state is the mock plant's; a microcontroller reports what it measures.
    true_state = lockstep and plan.plant == 'mock'
    # Lockstep with a bag: the bag holds every tick (its streams are reliable and time
    # waits for the loop), so the metrics are read from it, as anat_report reads them,
    # and this command only follows the run. In real time the bag yields the CPU and
    # may drop samples; the metrics come from the live records.
    from_bag = bagging and lockstep
    recorder = Recorder(plan.namespace, plan.anat, true_state=true_state,
                        executor=args.executor, robot=plan.robot, follow_only=from_bag)
    cpu: dict[str, float] = {}
    loop_cpus: tuple[int, ...] = ()
    try:
        failure = None
        # All at once: the trajectory starts its timeline only when the recorder, armed
        # once it hears the loop, listens too.
        # Lockstep has no deadline: no real-time priority, no core of its own.
        priority = plan.loop_priority(args.loop_priority)
        groups = process_groups(args.layout, plan.plant, plan.viz_nodes)
        if replay is not None:  # the bag's reference replaces the reference pipeline
            groups = tuple(group for group in groups if not group.runs_reference)
        if plan.plant == 'emulator':
            failure = _start_emulator(processes, plan, link, args.actuators)
        elif plan.plant == 'firmware':
            failure = _start_firmware(processes, plan, link)
        # 'auto' pins a loop that is one process; the plant and the controller in two
        # processes on one core would wait on each other's middleware threads.
        one_loop = sum(group.runs_loop for group in groups) == 1
        choice = args.loop_cpus if (one_loop or args.loop_cpus != 'auto') else 'none'
        loop_cpus, other_cpus = ((), ()) if lockstep else split_cpus(choice)
        if other_cpus:
            os.sched_setaffinity(0, set(other_cpus))  # this command's recorders too
        if bagging:
            failure = _start_bag(processes, plan, out / 'bag', args.bag_storage,
                                 args.layout, lockstep)
        for group in groups if failure is None else ():
            module, group_options = group.command()
            processes.start(group.name, module, ros_args, [*group_options, *group.options(
                args.executor, priority, cpu_list(loop_cpus), cpu_list(other_cpus),
                0 if lockstep else VIZ_NICE)])
        if replay is not None and failure is None:
            _start_player(processes, plan, replay)
        if failure is None:
            failure = _wait_for_loop(recorder, processes, plan, args.startup_timeout,
                                     args.wait_for_listeners, bagging, true_state)
        if failure is None:
            cpu_before, wall_before = processes.cpu_seconds(), time.monotonic()
            failure = _record(recorder, processes, args.timeout, plan)
            wall = time.monotonic() - wall_before
            cpu = {name: round((used - cpu_before.get(name, 0.0)) / wall, 3)
                   for name, used in processes.cpu_seconds().items()} if wall > 0 else {}
            if failure is None and not lockstep:
                _await_plant_report(recorder)
        if recorder.ik_failure is not None:
            print(f'anat_experiment: the IK stopped the motion: {recorder.ik_failure}',
                  file=sys.stderr)
            return 3
        if failure is not None:
            print(f'anat_experiment: {failure}', file=sys.stderr)
            return 1
        pace = recorder.real_time_factor()
        if not from_bag:
            metrics, extra = recorder.metrics(plan)
    finally:
        # The graph first, then the bag: it writes what has arrived, then closes.
        bag_code = processes.stop(last=BAG_PROCESS)
        recorder.destroy_node()
        rclpy.try_shutdown()
    run_data = None
    if from_bag:
        if bag_code != 0:  # no bag, no metrics
            return _bag_failed(processes, bag_code)
        from anat_experiment.report import load_run
        try:
            run_data = load_run(out / 'bag')
            metrics, extra = run_data.metrics()
        except AnatError as exc:
            print(f'anat_experiment: no metrics from the bag: {exc}', file=sys.stderr)
            return 1
        extra['real_time_factor'] = pace
    document = {**metrics.to_dict(), **extra, 'plant': plan.plant,
                'namespace': plan.namespace,
                'domain_id': domain, 'layout': args.layout, 'executor': args.executor,
                'loop_priority': plan.loop_priority(args.loop_priority),
                'loop_cpus': list(loop_cpus), 'cpu_fraction': cpu}
    if not lockstep:
        document['loop'] = recorder.loop_figures()
    if not true_state:  # none in real time, none from a microcontroller
        document = {k: v for k, v in document.items()
                    if '_true_' not in k and k not in ('true_samples', 'reference_points')}
    (out / 'metrics.json').write_text(json.dumps(document, indent=2) + '\n', encoding='utf-8')
    print(format_table(metrics, true_state=true_state))
    if extra['ticks'] < extra['expected_ticks']:
        print(f"note: {extra['expected_ticks'] - extra['ticks']} of {extra['expected_ticks']} "
              'control ticks missing: the loop ran below its rate or records were lost',
              file=sys.stderr)
    print(f'metrics written to {out / "metrics.json"}')
    if bagging:
        if bag_code != 0:
            return _bag_failed(processes, bag_code)
        from anat_experiment.report import write_report
        try:
            write_report(out / 'bag', out, run_data)
        except AnatError as exc:
            print(f'anat_experiment: no report from the bag: {exc}', file=sys.stderr)
            return 1
        print(f'bag written to {out / "bag"}; figures and report.md in {out}')
    return 0


def _bag_failed(processes: Processes, code: int | None) -> int:
    """Say that the bag recorder failed, with the end of its log; the exit code (1)."""
    print(f'anat_experiment: the bag recorder failed (exit code {code}); the end of its '
          f'log:\n{processes.tail(BAG_PROCESS)}', file=sys.stderr)
    return 1


#: In real time the viz nodes (state publisher, markers) run this much nicer, as the
#: recorder does: beside the loop and the reference pipeline, they yield the CPU.
VIZ_NICE = 10


def _start_bag(processes: Processes, plan: GraphPlan, bag: Path, storage: str,
               layout: str, lockstep: bool) -> str | None:
    """Start ``anat_record`` into ``bag`` (replacing an earlier run's); a failure or None.

    Its receive times are the simulation's in lockstep (``--use-sim-time``, the run's
    /clock); in real time it leaves out the plant's true state and runs nice 10. The
    bag's custom_data carries the run's parameters for ``anat_report``.
    """
    if bag.exists():
        if not (bag / 'metadata.yaml').exists() and any(bag.iterdir()):
            return (f'{bag} exists and is not a bag: move it away, or choose another '
                    '--out')
        shutil.rmtree(bag)
    model = plan.values[PLANT]
    meta = {'anat_experiment': '1', 'laps': plan.laps, 'mode': plan.mode,
            'control_rate_hz': f'{plan.rate:g}', 'controller': plan.controller,
            'layout': layout, 'plant': plan.plant, 'namespace': plan.namespace,
            'urdf_path': model['urdf_path'], 'locked_joints': ','.join(model['locked_joints']),
            'locked_positions': ','.join(repr(float(p)) for p in model['locked_positions'])}
    if plan.plant == 'mock':  # the simulated plant's mismatch, sensors and delay
        meta.update({key: model[key] for key in ('mass_scale', 'friction_scale',
                                                 'command_delay', 'position_noise',
                                                 'velocity_noise', 'seed')})
    options = [str(bag), '--storage', storage, '--namespace', plan.namespace or '/',
               '--meta', *(f'{k}={v}' for k, v in meta.items())]
    if lockstep:
        options.append('--use-sim-time')
    else:
        # In real time the plant publishes its true state only to subscribers, and a
        # recorder competes with the reference pipeline for the other core: it records
        # no ground truth and yields the CPU (its queues hold what it gets to later).
        options += ['--exclude', f'{plan.namespace}/anat_mock_plant/true_joint_states',
                    '--nice', '10']
    ros_args: list[str] = []
    for source, target in plan.remappings():
        ros_args += ['-r', f'{source}:={target}']
    processes.start(BAG_PROCESS, 'anat_experiment.record_cli', ros_args, options)
    return None


def _start_emulator(processes: Processes, plan: GraphPlan, link: Path,
                    actuators: str) -> str | None:
    """Start ``anat_mcu_emulator`` on a pty linked at ``link``; a failure message or None.

    Its own process, as the microcontroller is a chip of its own; its period is the
    control rate's, its robot starts where the mock plant would.
    """
    options = ['--mode', plan.mode, '--link', str(link), '--period-us',
               str(int(round(1e6 / plan.rate))), '--initial-positions',
               *(repr(q) for q in plan.q_start)]
    if actuators == 'ideal':
        options.append('--ideal')
    return _start_mcu(processes, 'anat_mcu_emulator', 'anat_hw_bridge.mcu_emulator', options,
                      link)


def _start_firmware(processes: Processes, plan: GraphPlan, link: Path) -> str | None:
    """Start ``anat_firmware_sim`` (the C firmware under simavr) on a pty at ``link``.

    Its robot starts where the mock plant would; its actuators are the realistic chain.
    """
    options = ['--mode', plan.mode, '--link', str(link), '--trace',
               str(link.parent / 'firmware_trace.csv'), '--initial-positions',
               *(repr(q) for q in plan.q_start)]
    return _start_mcu(processes, 'anat_firmware_sim', 'anat_hw_bridge.firmware_sim', options,
                      link)


def _start_mcu(processes: Processes, name: str, module: str, options: list[str],
               link: Path) -> str | None:
    """Start a simulated microcontroller; wait for its pty at ``link`` (30 s)."""
    link.unlink(missing_ok=True)
    processes.start(name, module, None, options)
    deadline = time.monotonic() + 30.0
    while not link.exists():
        failure = _death(processes)
        if failure is not None:
            return failure
        if time.monotonic() > deadline:
            return f'{name} did not open its pty at {link} within 30 s'
        time.sleep(0.05)
    return None


def _await_plant_report(recorder: Recorder, timeout: float = 1.5) -> None:
    """Wait for the plant's next diagnostics (1 Hz), so its loop figures cover the run."""
    seen, deadline = recorder.plant_reports, time.monotonic() + timeout
    while recorder.plant_reports == seen and time.monotonic() < deadline:
        spin_for(recorder.spinner, 0.05)


def _listeners(recorder: Recorder, topic: str) -> int:
    """Subscribers of ``topic`` outside the graph and this command (a bag, an RViz, a probe)."""
    own = {node.name for node in ALL_NODES} | {recorder.get_name()}
    return sum(1 for info in recorder.get_subscriptions_info_by_topic(topic)
               if info.node_name not in own)


#: What ``--replay`` plays from a bag: the reference pipeline's output.
REPLAYED = ('workspace_path', 'workspace_plan', 'workspace_reference', 'joint_reference')


def _replay_source(args: argparse.Namespace) -> Path | None:
    """The bag of ``--replay``, checked, with the recorded laps and rate as defaults."""
    if args.replay is None:
        return None
    if args.mode != 'lockstep':
        raise ConfigError('--replay runs in lockstep: a recorded reference carries the '
                          "recorded run's times, which a real-time run has passed")
    if args.layout == 'one_process':
        raise ConfigError('--replay needs the reference pipeline in a process of its own '
                          'to leave out: --layout composed or processes')
    bag = Path(args.replay)
    with BagReader(bag) as reader:
        info = reader.custom_data
    if args.laps is None and info.get('laps'):
        args.laps = int(info['laps'])
    if args.rate is None and info.get('control_rate_hz'):
        args.rate = float(info['control_rate_hz'])
    return bag


def _start_player(processes: Processes, plan: GraphPlan, bag: Path) -> None:
    """``anat_play`` of the bag's reference topics on the run's /clock, as the IK would."""
    with BagReader(bag) as reader:
        available = set(reader.topics)
    ns = plan.namespace + '/'
    topics = [ns + name for name in REPLAYED if ns + name in available]
    if ns + 'joint_reference' not in topics:
        raise ConfigError(f'--replay {bag}: the bag has no {ns}joint_reference to replay')
    ros_args: list[str] = []
    for source, target in plan.remappings():
        ros_args += ['-r', f'{source}:={target}']
    processes.start('anat_play', 'anat_experiment.play_cli', ros_args,
                    [str(bag), '--topics', *topics, '--lockstep', '--stay'])


def _bag_listens(recorder: Recorder, topics: Sequence[str]) -> bool:
    """Whether ``anat_record`` has subscribed to every one of ``topics``."""
    return all(any(info.node_name == 'anat_record'
                   for info in recorder.get_subscriptions_info_by_topic(topic))
               for topic in topics)


def _wait_for_loop(recorder: Recorder, processes: Processes, plan: GraphPlan,
                   timeout: float, listeners: int = 0, bagging: bool = False,
                   true_state: bool = False) -> str | None:
    """Wait until plant, controller and IK are up and the recorder hears the controller.

    Only then does the trajectory start: the recorder must not miss the first ticks, and
    the IK's output must already have its listener. With ``listeners`` > 0, the loop's
    topics (joint_states, effort_command) must have that many subscribers outside the
    graph too, so that a bag recorder started beside it sees the first command. Returns
    a failure message, or None.
    """
    ns = plan.namespace + '/'
    topics = [ns + 'joint_states', ns + 'effort_command', ns + 'joint_reference']
    if plan.state_publisher:
        topics += [ns + 'robot_description', '/tf_static']
    # The bag hears the loop, the references and the records before the motion starts.
    bagged = ([*topics, ns + 'workspace_path', ns + 'tool_position',
               ns + 'anat_controller/tracking_error']
              + ([ns + 'anat_mock_plant/true_joint_states'] if true_state else [])
              + (['/tf'] if plan.state_publisher else []) + [ns + 'workspace_markers']
              if bagging else [])
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (all(recorder.count_publishers(t) > 0 for t in topics)
                and recorder.count_subscribers(ns + 'joint_reference') > 0
                and (recorder.error_sub is None or recorder.error_sub.get_publisher_count() > 0)
                and recorder.tool_sub.get_publisher_count() > 0
                and (recorder.true_sub is None or recorder.true_sub.get_publisher_count() > 0)
                and all(_listeners(recorder, ns + t) >= listeners + int(bagging)
                        for t in ('joint_states', 'effort_command'))
                and _bag_listens(recorder, bagged)):
            recorder.arm()
            return None
        failure = _death(processes)
        if failure is not None:
            return failure
        spin_for(recorder.spinner, 0.1)
    return (f'the loop did not come up within {timeout:g} s (waiting for publishers on '
            f"{topics} and the controller's records)")


def _death(processes: Processes) -> str | None:
    """A message naming a node that exited, with the end of its log; None if all run."""
    dead = processes.dead()
    if dead is None:
        return None
    code = processes.running[dead].returncode
    return (f'process {dead} exited with code {code}; the end of its log:\n'
            f'{processes.tail(dead)}')


def _record(recorder: Recorder, processes: Processes, timeout: float | None,
            plan: GraphPlan) -> str | None:
    """Spin until the run is over; return a failure message, or None."""
    limit = timeout if timeout is not None else 60.0 + 10.0 * plan.motion_s
    deadline = time.monotonic() + limit
    while not recorder.finished():
        failure = _death(processes)
        if failure is not None:
            return failure
        if recorder.ik_failure is not None:
            return 'the IK stopped'
        if time.monotonic() > deadline:
            return f'the run did not finish within {limit:g} s'
        spin_for(recorder.spinner, 0.05)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_experiment``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('--laps', type=int, default=None, help='laps of the rectangle '
                        '(default: the parameter file, else 1)')
    parser.add_argument('--mode', default='lockstep', help=f'one of {list(MODES)}')
    parser.add_argument('--layout', default='composed', choices=LAYOUTS,
                        help="'composed': plant + controller in one process, IK + "
                        "trajectory in another; 'one_process': all four in one; "
                        "'processes': one per node (default composed)")
    parser.add_argument('--executor', default=DEFAULT_EXECUTOR, choices=EXECUTORS,
                        help=f'executor of every node process (default {DEFAULT_EXECUTOR})')
    parser.add_argument('--loop-priority', type=int, default=DEFAULT_LOOP_PRIORITY,
                        help='SCHED_FIFO priority of the processes of the loop (plant, '
                        f'controller), 1-99, 0 for none (default {DEFAULT_LOOP_PRIORITY}, '
                        "ros2_control's; without the right it warns and runs without)")
    parser.add_argument('--plant', default='mock',
                        help=f'the robot side of the loop: {PLANTS[0]!r} (the mock plant, '
                        f'default), {PLANTS[1]!r} (the bridge and the emulated '
                        f'microcontroller on a pty), {PLANTS[2]!r} (the bridge and the C '
                        'firmware under simavr on a pty, 1 kHz), or a serial port / pyserial '
                        'URL (the bridge and a real microcontroller)')
    parser.add_argument('--actuators', default='realistic', choices=('realistic', 'ideal'),
                        help="the emulator's actuator chain: 'realistic' (PWM, motor, current "
                        "sensor; default) or 'ideal' (exact, to compare with the mock)")
    parser.add_argument('--out', default='out', help='folder for metrics.json and logs')
    parser.add_argument('--params', type=Path, default=None,
                        help='extra ROS parameters YAML for the nodes')
    parser.add_argument('--rate', type=float, default=None, help='control rate [Hz] '
                        '(default: the parameter file, else 1000)')
    parser.add_argument('--namespace', default='', help='namespace of the robot')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID for the run (default: the exported '
                        'ROS_DOMAIN_ID, else an isolated one, printed)')
    parser.add_argument('--loop-cpus', default='auto',
                        help="CPUs of the loop's processes in real time: 'auto' (when the "
                        "loop is one process, the last CPU for it, the others for the rest), "
                        "'none', or a list like '3' or '2-3' (default auto)")
    parser.add_argument('--wait-for-listeners', type=int, default=0,
                        help='start the motion only once this many more subscribers of '
                        'workspace_reference, joint_states and effort_command (an RViz, a '
                        'bag recorder) are matched')
    parser.add_argument('--replay', default=None, metavar='BAG',
                        help="lockstep: the loop (plant, controller) driven by a recorded run's "
                        'reference (its joint_reference and workspace topics, played by '
                        'anat_play on the /clock) instead of the trajectory and the IK; laps '
                        'and rate default to the recorded ones')
    parser.add_argument('--state-publisher', default='anat', choices=('anat', 'none'),
                        help="'anat': anat_state_publisher beside the loop publishes "
                        "robot_description, /tf and /tf_static (as robot_state_publisher); "
                        "'none': no state publisher (default anat)")
    parser.add_argument('--no-bag', action='store_true',
                        help='do not record the run (default: a rosbag2 bag in OUT/bag, '
                        'and the figures and report.md drawn from it in OUT)')
    parser.add_argument('--bag-storage', default='mcap', choices=list(STORAGES),
                        help='storage of the bag (default mcap)')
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
