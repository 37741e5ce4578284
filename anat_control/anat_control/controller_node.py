"""ROS 2 node: the hierarchical torque controller, eqs. (18)-(19), n down to 1.

Freshness: joint_states counts from its arrival on this node's clock, never from its
stamp; a stamp further than ``stamp_tolerance`` from the clock is refused and counted.
A lost state (none within ``state_timeout``) stops the commands and shows as an ERROR in
/diagnostics. A command whose state arrived more than ``state_timeout`` before the
command is ready (this process stalled in between) is not sent, and counted
(``late_commands_dropped``). A loop that runs too late for its gains (realtime: the
delay measured on this node's clock, :mod:`anat_control.loop_delay`) holds the robot in
the safe state, with a bandwidth that suits the delay, and says so as an ERROR until it
runs in time again; then tracking resumes through the blend.

realtime: with ``trigger`` 'state' (the default) each joint_states is answered on
arrival, with the joint reference at the node's own current time, so the plant or the
hardware sets the pace and a command follows each measurement within one transport; a
timer at ``rate`` only counts the periods without a fresh state. With 'timer' the timer
ticks and uses the newest joint_states. The command carries the stamp of the
joint_states it answers. lockstep: each joint_states message is answered with the
command for its stamp, as soon as the reference for that stamp is held, so a run does
not depend on machine load.

Safe output: a torque leaves only through the checked, effort-limited output stage. With
no fresh reference the controller holds the last reference position (or the first
measured one) at rest; with no fresh state it sends nothing, and the plant's watchdog
takes over.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Header
from std_srvs.srv import SetBool
from trajectory_msgs.msg import JointTrajectory

from anat_control.controller_core import ControllerCore, resume_blend
from anat_control.controller_params import CONTROLLER_SPEC, ControllerConfig
from anat_control.loop_delay import LoopDelay, guard_for, hold_delay
from anat_control.reference_check import KINDS as REFUSAL_KINDS
from anat_control.reference_check import JointLimits, screen_points
from anat_control.safe_state import DriveEcho, step_periods
from anat_control.tick_policy import ControllerTickPolicy, Tick, TickKind
from anat_control.trajectory_action_node import TrajectoryInterface
from anat_description.errors import InvalidInput
from anat_ros_util.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from anat_ros_util.loop_monitor import LoopMonitor
from anat_ros_util.model_params import model_from_values
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import (
    EVENT_QOS,
    LATCHED_QOS,
    RECORD_QOS,
    REFERENCE_QOS,
    STATE_QOS,
    state_qos,
)
from anat_ros_util.stamps import NS_PER_S, QueueLag, set_stamp, stamp_refusal, steady_ns
from anat_ros_util.throttle import KindThrottle, RecentReport


class ControllerNode(Node):
    """joint_states + joint_reference -> effort_command, tool_position, ~/tracking_error."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_controller')
        self.params = NodeParameters(self, CONTROLLER_SPEC)
        self.anat = model_from_values(self.params.values)
        self.config = self.params.require(lambda c: c.for_joints(self.anat.nq))
        model, pipeline = self.anat.model, self.config.pipeline()
        self.core = ControllerCore(model, pipeline)
        self.policy = ControllerTickPolicy(
            self.anat.nq, self.config.mode, int(self.config.state_timeout * 1e9),
            int(self.config.reference_timeout * 1e9), self.config.trigger,
            resume_blend(model, pipeline))
        self.soft_report = RecentReport()  # what the soft limits bound last
        self.lost_reported = False  # whether the current loss of joint_states was reported
        self.applied_msg: JointState | None = None  # the newest accepted joint_states
        # [N, N.m] the last command sent; None before the first and after a lost state
        self.last_tau: np.ndarray | None = None
        self.last_sent_ns = 0  # [ns] steady clock, when last_tau was sent
        self.last_stamp_ns = 0  # [ns] the stamp of the state last_tau answered
        self.period_ns = int(round(1e9 / self.config.rate))
        self.echo = DriveEcho(np.asarray(model.effortLimit))  # the drive applies ours?
        # Realtime: how late the loop runs, on this node's steady clock, and whether that
        # is too late for the gains; the newest state's wait in the queue and arrival.
        self.loop_delay = LoopDelay(max_interval_ns=int(self.config.state_timeout * 1e9))
        self.slow_guard = guard_for(self.config.gains.kp, self.config.gains.kd)
        self.state_wait_ns = 0
        self.state_arrival_ns = 0
        self.params.on_change(self._apply)
        self.fk_data = self.anat.model.createData()
        self.names = list(self.anat.joint_names)
        self.counts = {'ticks': 0, 'holds': 0, 'no_state': 0, 'saturated': 0, 'drive_acted': 0,
                       'soft_limited': 0, 'stale_states': 0, 'refused': 0,
                       'refused_joint_states': 0, 'refused_stamps': 0, 'refused_names': 0,
                       'refused_non_finite': 0, 'refused_invalid': 0, 'emergency_stops': 0,
                       'slow_loop': 0, 'late_commands_dropped': 0,
                       **{f'refused_{kind}': 0 for kind in REFUSAL_KINDS}}
        self.throttle = KindThrottle()
        self.refusal = RecentReport()  # the newest refused input, for /diagnostics
        self.limits: dict[tuple[str, ...], JointLimits] = {}  # per name order
        self.stamp_tolerance_ns = int(self.config.stamp_tolerance * 1e9)
        self.queue_lag = QueueLag(int(self.config.max_state_lag * 1e9))
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.monitor = LoopMonitor(1.0 / self.config.rate)

        self.command_msg = JointState(name=self.names)
        self.error_msg = JointState(name=self.names)
        self.tool_msg = PointStamped(header=Header(frame_id=self.config.frame_id))
        self.command_pub = self.create_publisher(JointState, 'effort_command',
                                                 state_qos(self.config.mode))
        self.tool_pub = self.create_publisher(PointStamped, 'tool_position', RECORD_QOS)
        self.error_pub = self.create_publisher(JointState, '~/tracking_error', RECORD_QOS)
        self.diagnostics = DiagnosticsPublisher(self, diagnose=self._diagnose)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, STATE_QOS)
        self.create_subscription(JointTrajectory, 'joint_reference', self._on_reference,
                                 REFERENCE_QOS)
        # Emergency stop: a latched Bool topic (true latches) and a SetBool service (true
        # latches, false is the explicit reset); the state is published latched.
        self.estop_pub = self.create_publisher(Bool, '~/emergency_stop_active', LATCHED_QOS)
        self.estop_pub.publish(Bool(data=False))
        # Reliable and volatile: it hears every reliable publisher, latched or not (a
        # `ros2 topic pub`, a button node); a transient-local reader would not hear a
        # volatile one.
        self.create_subscription(Bool, 'emergency_stop', self._on_estop_topic, EVENT_QOS)
        self.create_service(SetBool, '~/emergency_stop', self._on_estop_service)
        # joint_trajectory_controller's interface: ~/follow_joint_trajectory and
        # ~/joint_trajectory, followed by this node's loop.
        self.trajectory = TrajectoryInterface(self, self.policy, self.anat,
                                              self.config.tolerances(self.anat.nq))
        if self.config.mode == 'realtime':
            self.create_timer(1.0 / self.config.rate, self._on_timer)
        self.create_timer(1.0, self._diagnose, clock=self.steady)
        # [s] on the steady clock, from here to the first message of each input: how long
        # a (re)started controller took to hear the loop (in /diagnostics).
        self.started_ns = steady_ns()
        self.heard_after: dict[str, float] = {}
        # The loop's state is reported at once when it changes (tracking, holding), and a
        # refused input, not only at the next 1 Hz report; at most every SOON_NS.
        self.last_kind: TickKind | None = None

    def _apply(self, config: ControllerConfig) -> None:
        """Post-set: the new gains and timeouts take effect from the next tick."""
        self.config = config
        self.core.set_law(config.controller, config.gains)
        fresh = guard_for(config.gains.kp, config.gains.kd)
        self.slow_guard.allowance_ns, self.slow_guard.resume_ns = (fresh.allowance_ns,
                                                                   fresh.resume_ns)
        self.policy.set_timeouts(int(config.state_timeout * 1e9),
                                 int(config.reference_timeout * 1e9))
        self.queue_lag.limit_ns = int(config.max_state_lag * 1e9)
        self.get_logger().info(f'gains now kp = {list(config.gains.kp)}, '
                               f'kd = {list(config.gains.kd)}')

    # Inputs ----------------------------------------------------------------------
    def _heard(self, topic: str) -> None:
        """Note (once) how long after the start the first ``topic`` message arrived."""
        after = (steady_ns() - self.started_ns) * 1e-9
        self.heard_after[topic] = after
        self.get_logger().info(f'first {topic} {after:.3f} s after start')

    def _on_joint_states(self, msg: JointState) -> None:
        if 'joint_states' not in self.heard_after:
            self._heard('joint_states')
        try:
            q = self.anat.reorder(list(msg.name), np.asarray(msg.position, dtype=float))
            v = self.anat.reorder(list(msg.name), np.asarray(msg.velocity, dtype=float))
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                raise InvalidInput('non-finite position or velocity', 'non_finite')
        except (InvalidInput, ValueError, TypeError) as exc:
            # The newest good state stays; a lasting refusal ends as a lost state.
            self.counts['refused_joint_states'] += 1
            self._refuse(getattr(exc, 'kind', 'invalid'), 1, f'joint_states refused: {exc}')
            return
        # Freshness by arrival on this node's clock; a stamp far from it is not trusted.
        now_ns = self.get_clock().now().nanoseconds
        arrival_ns = steady_ns()  # [ns] its age from here on is judged before the command
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        refusal = stamp_refusal(stamp_ns, now_ns, self.stamp_tolerance_ns)
        if refusal is not None:
            self.counts['refused_joint_states'] += 1
            self._refuse('stamps', 1, f'joint_states refused: {refusal}')
            return
        if self.config.mode == 'realtime' and self.queue_lag.stale(stamp_ns, now_ns):
            # It waited in the queue (behind a stall, or a loop that fell behind) longer
            # than max_state_lag: no fresh state, however late its callback runs; the
            # newer ones queued behind it are answered instead.
            self.counts['stale_states'] += 1
            return
        self.lost_reported = False
        self.state_wait_ns, self.state_arrival_ns = self.queue_lag.wait_ns, arrival_ns
        # The effort the drive reports applying: kept as sent, read when it matters.
        self.applied_msg = msg
        if self.config.mode == 'realtime' and self.echo.foreign(self._applied()):
            self._drive_acts()
        tick = self.policy.on_state(stamp_ns, q, v, now_ns)
        if self.trajectory.on_state() and tick is None:  # a goal waited for this state
            tick = self.policy.poll()  # lockstep: the state waits no more
        if tick is not None:
            self._count_or_command(tick)

    def _on_reference(self, msg: JointTrajectory) -> None:
        if 'joint_reference' not in self.heard_after:
            self._heard('joint_reference')
        names = tuple(msg.joint_names)
        try:
            order = self.anat.order(names)
            if len(names) != self.anat.nq:
                raise InvalidInput(f'joint_reference names {list(names)}; expected '
                                   f'{self.names}')
        except InvalidInput as exc:
            self._refuse('names', 1, f'joint_reference refused: {exc}')
            return
        if not self.trajectory.stream_allowed():
            self._refuse('goal_active', len(msg.points), 'joint_reference refused: a '
                         'FollowJointTrajectory goal drives the robot')
            return
        limits = self.limits.get(names)
        if limits is None:
            limits = self.limits[names] = JointLimits.of(self.anat.model, order)
        points = msg.points
        screened = screen_points(
            [p.time_from_start.sec * NS_PER_S + p.time_from_start.nanosec for p in points],
            [p.positions for p in points], [p.velocities for p in points],
            [p.accelerations for p in points], limits, names)
        for kind, count in screened.refused.items():
            self._refuse(kind, count, f'joint_reference point refused '
                         f'({count} this message): {screened.reasons[kind]}')
        if screened.offsets_ns:
            # Columns in message order -> model order.
            base = Time.from_msg(msg.header.stamp).nanoseconds
            times = [base + t for t in screened.offsets_ns]
            refused = self.policy.add_references(times, screened.q[:, order],
                                                 screened.v[:, order], screened.a[:, order])
            if refused:
                self._refuse('non_finite', refused, f'{refused} joint_reference points with '
                             'non-finite values refused')
        tick = self.policy.poll()
        if tick is not None:
            self._command(tick)

    def _on_estop_topic(self, msg: Bool) -> None:
        if msg.data:
            self._set_estop(True, 'emergency_stop topic')

    def _on_estop_service(self, request: SetBool.Request, response: SetBool.Response
                          ) -> SetBool.Response:
        self._set_estop(bool(request.data), '~/emergency_stop service')
        response.success = True
        response.message = ('emergency stop latched: safe hold until reset'
                            if request.data else 'reset: tracking resumes through a blend')
        return response

    def _set_estop(self, on: bool, source: str) -> None:
        """Latch (``on``) or reset the emergency stop; say so once per change."""
        if on == self.policy.estopped:
            return
        if on:
            self.policy.emergency_stop()
            self.counts['emergency_stops'] += 1
            self.get_logger().error(f'EMERGENCY STOP from the {source}: safe hold latched')
        else:
            self.policy.reset()
            self.get_logger().warning(f'emergency stop reset from the {source}: resuming')
        self.estop_pub.publish(Bool(data=on))
        self._diagnose()  # the latch (or its reset) in /diagnostics now

    def _drive_acts(self) -> None:
        """The drive applies its own torque (its hold, a brake): re-enter via the blend.

        Each such state re-anchors the blend at the measured state, so when the drive
        lets go the law starts from where the robot is, not from the error of its stop.
        """
        self.counts['drive_acted'] += 1
        self.policy.drive_acts()
        if self.throttle.allow('drive_acted', steady_ns()):
            self.get_logger().warning('the drive applies its own torque, not effort_command '
                                      '(its reaction to late or missing commands?): '
                                      'tracking re-enters through the blend')

    def _refuse(self, kind: str, count: int, message: str) -> None:
        """Count ``count`` refused inputs of ``kind``; log at most once per kind per 5 s."""
        self.counts['refused'] += count
        self.counts[f'refused_{kind}'] = self.counts.get(f'refused_{kind}', 0) + count
        now = steady_ns()
        self.refusal.note(message, now)
        if self.throttle.allow(kind, now):
            self.get_logger().error(message)
        self._report_change()

    # Ticks -----------------------------------------------------------------------
    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self.policy.on_arrival:  # the states tick; this only counts their absence
            if self.policy.lost(now_ns):
                self._no_state()
            return
        self._count_or_command(self.policy.on_timer(now_ns))

    def _count_or_command(self, tick: Tick) -> None:
        if tick.kind is TickKind.NO_STATE:
            self._no_state()
            return  # no command: the plant's watchdog brakes
        self._command(tick)

    def _no_state(self) -> None:
        """A tick without a fresh state: no command; a state that stops is reported at once."""
        self.counts['no_state'] += 1
        self.last_tau = None  # the drive's reaction acts now, not our last command
        self.echo.clear()
        if self.policy.state is not None and not self.lost_reported:
            self.lost_reported = True
            self.last_kind = None  # so the first command after it is reported at once
            self.get_logger().error('joint_states lost: none within state_timeout '
                                    f'({self.config.state_timeout * 1e3:g} ms); not commanding')
            self._diagnose()  # the ERROR now, not at the next 1 Hz report

    def _command(self, tick: Tick) -> None:
        """Compute and publish the command of one TRACK or HOLD tick."""
        if tick.q is None or tick.v is None or tick.reference is None:
            return
        # Loop statistics in the loop's own time: wall clock in real time, simulation
        # time in lockstep (where the wall-clock pace is the plant's to report).
        self.monitor.tick((steady_ns() if self.config.mode == 'realtime'
                           else tick.t_ns) * 1e-9)
        q, v = tick.q, tick.v
        try:
            # After a gap (no command of ours acts) the step is bounded from the effort
            # the drive reports applying: its own hold acted meanwhile.
            acting, periods = self._acting(tick)
            result = self.core.step(tick, acting, self._applied, periods)
        except InvalidInput as exc:
            self._refuse('invalid', 1, f'no command: {exc}')
            return
        torque = result.tau
        self.counts['saturated'] += int(result.saturated)
        if result.soft_bound is not None:
            self._soft_limited(q, v, result.soft_bound)
        if result.entered_hold:
            self.counts['holds'] += 1
            why = {'emergency_stop': 'emergency stop',
                   'slow_loop': 'the loop runs too late for the gains'}.get(
                       tick.reason, 'no fresh joint_reference')
            self.get_logger().warning(f'{why}: safe hold at the measured position '
                                      '(a controlled stop, then gravity + PD), ramped in')
        if (self.config.mode == 'realtime'
                and steady_ns() - self.state_arrival_ns > self.config.state_timeout * 1e9):
            # This process stalled between the state and its command (SIGSTOP, a starved
            # host): the state is older than state_timeout now, by this node's clock,
            # and the drive's own reaction acts. Not sent; the next fresh state is
            # answered from the drive's reported effort.
            self.counts['late_commands_dropped'] += 1
            self.get_logger().warning(
                'a command not sent: its joint_states arrived more than state_timeout '
                'ago (this process stalled)', throttle_duration_sec=1.0)
            return
        self.counts['ticks'] += 1
        self.last_tau = torque
        self.last_sent_ns = steady_ns()
        self.last_stamp_ns = tick.stamp_ns
        self.echo.sent(torque)
        # The command first (the loop waits for it), stamped with the state it answers;
        # then the records. The three messages are reused, filled in place.
        tau = torque.tolist()
        set_stamp(self.command_msg.header.stamp, tick.stamp_ns)
        self.command_msg.effort = tau
        self.command_pub.publish(self.command_msg)
        if self.config.mode == 'realtime':
            self._judge_delay()
        planned = tick.planned
        if planned is not None:  # none while holding for want of a reference: no plan
            error = self.error_msg
            set_stamp(error.header.stamp, tick.t_ns)
            error.position = (planned.q - q).tolist()  # against the plan, not the blend
            error.velocity = (planned.v - v).tolist()
            error.effort = tau
            self.error_pub.publish(error)
        tool = self.tool_msg
        set_stamp(tool.header.stamp, tick.stamp_ns)
        tool.point.x, tool.point.y, tool.point.z = self.anat.tool_position(
            self.fk_data, q).tolist()
        self.tool_pub.publish(tool)
        self.trajectory.on_tick(tick)
        if tick.kind is not self.last_kind:
            self.last_kind = tick.kind
            self._report_change()

    def _judge_delay(self) -> None:
        """Note the command just sent in the loop's delay; hold while it runs too late."""
        sent = self.last_sent_ns
        delay = self.loop_delay
        delay.sent(sent, self.state_wait_ns + sent - self.state_arrival_ns)
        guard = self.slow_guard
        changed = guard.update(sent, delay)
        self.core.set_loop_delay(hold_delay(guard.high_ns, self.period_ns))
        if changed is None:
            return
        self.policy.slow_loop(changed)
        if changed:
            self.counts['slow_loop'] += 1
            self.get_logger().error(
                f'the loop runs {guard.delay_ns * 1e-6:.1f} ms late, more than the gains '
                f'take ({self.slow_guard.allowance_ns * 1e-6:.1f} ms): safe hold until it '
                'runs in time')
        else:
            self.get_logger().warning('the loop runs in time again '
                                      f'({guard.delay_ns * 1e-6:.1f} ms late): tracking '
                                      'resumes through the blend')
        self._diagnose()

    def _report_change(self) -> None:
        """/diagnostics now: the loop's state changed, or an input was refused (SOON_NS)."""
        self.diagnostics.soon()

    def _soft_limited(self, q: np.ndarray, v: np.ndarray, bound: np.ndarray) -> None:
        """Count a tick the soft limits bound; say which joint, at most once per 5 s."""
        self.counts['soft_limited'] += 1
        now = steady_ns()
        if self.throttle.allow('soft_limits', now) or self.soft_report.message is None:
            what = self.core.soft.describe(q, v, bound, self.names)
            self.get_logger().warning(what)
            self.soft_report.note(what, now)
        else:
            self.soft_report.note(self.soft_report.message, now)

    def _acting(self, tick: Tick) -> tuple[np.ndarray | None, int]:
        """The torque [N, N.m] acting on the robot now, and the periods it has acted.

        The periods are the step bound's (:func:`step_periods`). Our last command while
        we command. In real time, after a gap (none sent for state_timeout: a lost state,
        a stall of this process) or before our first, the effort the drive reports
        applying (for one period), since its own reaction may act by then. (In lockstep
        the plant applies exactly our commands, one period each.) None when neither is
        known.
        """
        if self.config.mode != 'realtime':
            return self.last_tau, 1
        since_sent = steady_ns() - self.last_sent_ns
        if self.last_tau is not None and since_sent <= self.config.state_timeout * 1e9:
            return self.last_tau, step_periods(since_sent, tick.stamp_ns - self.last_stamp_ns,
                                               self.period_ns)
        applied = self._applied()
        return (applied, 1) if applied is not None else (self.last_tau, 1)

    def _applied(self) -> np.ndarray | None:
        """The effort [N, N.m] the drive reported applying, if its state carried one."""
        msg = self.applied_msg
        if msg is None or not len(msg.effort):
            return None
        try:
            applied = self.anat.reorder(list(msg.name), np.asarray(msg.effort, dtype=float))
        except (InvalidInput, ValueError, TypeError):
            return None
        return applied if np.isfinite(applied).all() else None

    def _diagnose(self) -> None:
        report = self.monitor.report()
        state = self.policy.state
        now_ns = self.get_clock().now().nanoseconds
        if state is None:
            level, message = WARN, 'waiting for joint_states'
        elif self.config.mode == 'realtime' and self.policy.stale(now_ns):
            level, message = ERROR, (
                f'joint_states lost: none for {(now_ns - self.policy.arrival_ns) * 1e-6:.0f} '
                'ms; not commanding (the drive reacts on its own)')
        elif self.policy.estopped:
            level, message = ERROR, 'emergency stop latched: safe hold until reset'
        elif self.policy.slow:
            level, message = ERROR, (
                f'loop too slow: {self.slow_guard.delay_ns * 1e-6:.1f} ms late, the gains '
                f'take {self.slow_guard.allowance_ns * 1e-6:.1f} ms; safe hold (gravity + '
                f'PD at {self.core.safe.hold.bandwidth:.0f} rad/s) until it runs in time')
        elif self.policy.holding:
            newest = self.policy.buffer.newest_ns
            level, message = WARN, (
                'waiting for joint_reference: safe hold at the measured position'
                if newest is None else
                f'joint_reference lost: its newest point is {(now_ns - newest) * 1e-6:.0f} '
                'ms old; safe hold (gravity + PD) at the measured position')
        else:
            level, message = OK, f'{self.config.controller} control'
        # A recent refusal or soft-limit bound is said beside any state of the loop (a
        # refusal during a hold is news too), at WARN at least.
        notes = [text for text in (
            None if self.refusal.recent(steady_ns()) is None
            else f'refused input: {self.refusal.message}',
            None if self.soft_report.recent(steady_ns()) is None
            else str(self.soft_report.message)) if text is not None]
        if notes:
            message = '; '.join(notes if level == OK else [message, *notes])
            level = max(level, WARN)
        state_age = ('none' if state is None
                     else f'{(now_ns - self.policy.arrival_ns) * 1e-6:.1f}')
        newest = self.policy.buffer.newest_ns
        lead = 'none' if newest is None else f'{(newest - now_ns) * 1e-6:.1f}'
        self.diagnostics.publish(report, level, message, {
            'mode': self.config.mode,
            'state_age_ms': state_age,
            'reference_lead_ms': lead,
            'loop_delay_ms': f'{self.slow_guard.delay_ns * 1e-6:.2f}',
            'loop_delay_allowed_ms': f'{self.slow_guard.allowance_ns * 1e-6:.2f}',
            'hold_bandwidth_rad_s': f'{self.core.safe.hold.bandwidth:.1f}',
            **{f'{topic}_heard_after_s': ('none' if topic not in self.heard_after
                                          else f'{self.heard_after[topic]:.3f}')
               for topic in ('joint_states', 'joint_reference')},
            **{k: str(v) for k, v in self.counts.items()},
            **{k: str(v) for k, v in self.trajectory.counts.items()},
        })


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_controller``."""
    return run_node('anat_controller', ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
