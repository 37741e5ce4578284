"""ROS 2 node: the simulated ANAT behind the same topics as the real robot.

realtime: integrates on the wall clock at ``rate`` and publishes joint_states each tick.
lockstep: owns the simulation time; publishes /clock and joint_states for step k, then
advances exactly one step once the effort_command stamped for step k arrives. While it
waits it republishes step k (for late joiners) and reports a wait longer than
``lockstep_timeout``; it never advances without a command, so a run is the same on a
loaded and an idle machine.

Watchdog (realtime): a command is fresh for ``command_timeout`` from its arrival on this
node's clock, never from its stamp, which must lie within ``stamp_tolerance`` of the
arrival (else it is refused and counted). With no command yet, or none fresh, the
drive's ``on_command_loss`` reaction acts (:mod:`anat_hw_bridge.command_loss`): ``hold``
(the default) a PD at the last measured position plus the model's gravity torque,
``brake`` the state frozen, ``zero`` no torque. The decisions are the pure policies of
:mod:`anat_hw_bridge.plant_policy`. Lockstep has no time without commands: it waits.

Each step is measured once (encoder quantization, seeded noise), and every publication
of that step carries the same measurement, so a lockstep run with noise repeats exactly.
``~/true_joint_states`` carries the true state of the simulation (the ground truth a
real robot does not have), with the stamp of the measured one, while anything
subscribes to it.
"""

from __future__ import annotations

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from anat_description.errors import InvalidInput
from anat_description.hold import GravityHold
from anat_description.validation import finite_array
from anat_hw_bridge.command_loss import hold_over
from anat_hw_bridge.mock_plant_params import MOCK_PLANT_SPEC
from anat_hw_bridge.plant import CommandDelay, Plant, PlantState
from anat_hw_bridge.plant_policy import (
    AnswerMonitor,
    Brake,
    BrakeEvent,
    CommandWatchdog,
    LockstepStepper,
)
from anat_ros_util.diagnostics import OK, WARN, DiagnosticsPublisher
from anat_ros_util.loop_monitor import LoopMonitor
from anat_ros_util.model_params import model_from_values
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LOCKSTEP_STATE_QOS, RECORD_QOS, STATE_QOS, joint_states_qos
from anat_ros_util.stamps import set_stamp, steady_ns
from anat_ros_util.throttle import KindThrottle, RecentReport


class MockPlantNode(Node):
    """effort_command -> physics -> joint_states (and /clock in lockstep)."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_mock_plant')
        params = NodeParameters(self, MOCK_PLANT_SPEC)
        self.config = params.config
        self.anat = model_from_values(params.values)
        self.plant = Plant(self.anat.model, self.config.plant)
        self.delay = CommandDelay(self.config.plant.command_delay)
        n = self.anat.nq
        self.state = PlantState(self.config.start_state(self.anat), np.zeros(n))
        self.rng = np.random.default_rng(self.config.seed)
        self.names = list(self.anat.joint_names) + list(self.anat.locked)
        self.locked_values = [float(v) for v in self.anat.locked.values()]
        self.tau = np.zeros(n)  # the effort applied over the last step [N, N.m]
        self.measured: tuple[np.ndarray, np.ndarray] | None = None  # of the current step
        self.counts = {'steps': 0, 'commands': 0, 'refused': 0, 'refused_stamps': 0,
                       'refused_names': 0, 'refused_length': 0, 'refused_non_finite': 0,
                       'refused_invalid': 0, 'refused_late': 0, 'timeouts': 0}
        self.throttle = KindThrottle()
        self.refusal = RecentReport()  # the newest refused input, for /diagnostics
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.monitor = LoopMonitor(1.0 / self.config.rate)
        self.watchdog = CommandWatchdog(int(self.config.command_timeout * 1e9),
                                        int(self.config.stamp_tolerance * 1e9))
        # The drive's reaction while no fresh command arrives; it holds from the start.
        self.hold = GravityHold(self.anat.model, self.config.hold)
        self.hold.engage(self.state.q)
        if self.config.mode == 'realtime' and self.config.on_command_loss == 'hold':
            self.tau = self.hold.torque(self.state.q, self.state.v)  # what it applies
        self.answers = AnswerMonitor(self.config.period_ns)  # realtime: answered in time?
        self.stepper = LockstepStepper(self.config.period_ns,
                                       int(self.config.lockstep_timeout * 1e9))
        self.plant.step(self.state, np.zeros(n), self.config.period_ns * 1e-9)  # warm-up
        self.stepper.start(steady_ns())
        self.command_wall_ns: int | None = None
        self.wall_start_ns: int | None = None  # lockstep: wall time of the first step

        self.locked_zeros = [0.0] * len(self.locked_values)
        self.state_msg = JointState(name=self.names)
        self.true_msg = JointState(name=self.names)
        self.clock_msg = ClockMsg()
        self.state_pub = self.create_publisher(JointState, 'joint_states',
                                               joint_states_qos(self.config.mode))
        self.true_pub = self.create_publisher(JointState, '~/true_joint_states', RECORD_QOS)
        # Lockstep: the true state from the first step on (latched, so a recorder that
        # matches late gets it too). Real time: only to a listener (it costs the loop).
        self.true_always = self.config.mode == 'lockstep'
        self.diagnostics = DiagnosticsPublisher(self, diagnose=self._diagnose)
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', LOCKSTEP_STATE_QOS)
                          if self.config.mode == 'lockstep' else None)
        self.create_subscription(JointState, 'effort_command', self._on_command, STATE_QOS)
        if self.config.mode == 'realtime':
            self.create_timer(1.0 / self.config.rate, self._on_realtime_tick)
        else:
            self.create_timer(0.05, self._lockstep_watchdog, clock=self.steady)
            self._publish_state(self.stepper.t_ns)
        self.create_timer(1.0, self._diagnose, clock=self.steady)

    @property
    def brake(self) -> Brake:
        """The brake of the mode's policy."""
        return self.stepper.brake if self.config.mode == 'lockstep' else self.watchdog.brake

    # Inputs ----------------------------------------------------------------------
    def _refuse(self, kind: str, message: str) -> None:
        """Count a refused command of ``kind``; log at most once per kind per 5 s."""
        self.counts['refused'] += 1
        self.counts[f'refused_{kind}'] = self.counts.get(f'refused_{kind}', 0) + 1
        now = steady_ns()
        if kind == 'late':  # a slow loop, not a bad input: counted, a WARN every 5 s
            if self.throttle.allow(kind, now):
                self.get_logger().warning(message)
            return
        self.refusal.note(message, now)
        if self.throttle.allow(kind, now):
            self.get_logger().error(message)
        self.diagnostics.soon(now)

    def _on_command(self, msg: JointState) -> None:
        try:
            tau = self.anat.reorder(list(msg.name), np.asarray(msg.effort, dtype=float))
            tau = finite_array('effort_command', tau, self.anat.nq)
        except (InvalidInput, ValueError, TypeError) as exc:
            self._refuse(getattr(exc, 'kind', 'invalid'), f'effort_command refused: {exc}')
            return
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        if self.config.mode == 'realtime':
            arrival_wall_ns = steady_ns()
            age = self.answers.age(stamp_ns, arrival_wall_ns)
            grace_ns = int(self.config.max_command_latency * 1e9)
            late = age is not None and age > grace_ns
            # A late one answers a state that went out too long ago: computed from where
            # the robot was, not where it is. Not applied; the newest on-time command
            # stays, for at most max_command_latency more (the loop is too slow).
            refusal = self.watchdog.on_command(stamp_ns, self.get_clock().now().nanoseconds,
                                               tau, grace_ns if late else None)
            if refusal is not None:
                self._refuse('stamps', f'effort_command refused: {refusal}')
                return
            if late:
                assert age is not None
                self._refuse('late', f'effort_command refused: it answers the state of '
                             f'{age * 1e-6:.1f} ms ago (max_command_latency '
                             f'{self.config.max_command_latency * 1e3:g} ms)')
                return
            self.counts['commands'] += 1
            self.command_wall_ns = arrival_wall_ns
            self.answers.answered(stamp_ns, arrival_wall_ns)
            return
        self.counts['commands'] += 1
        self.command_wall_ns = steady_ns()
        step, event = self.stepper.on_command(stamp_ns, self.command_wall_ns)
        if step:
            self._log_brake(event)
            self._lockstep_step(tau)

    # realtime ----------------------------------------------------------------------
    def _on_realtime_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        self.monitor.tick(now_ns * 1e-9)
        tick = self.watchdog.tick(now_ns)
        self._log_brake(tick.event)
        if tick.step and tick.tau is not None:
            self.tau = self.plant.saturate(self.delay.delayed(tick.tau))
            self.state = self.plant.step(self.state, self.tau, tick.dt_ns * 1e-9)
            self.counts['steps'] += 1
        elif tick.dt_ns > 0:
            self._command_loss(tick.dt_ns)
        self.measured = None  # the state moved (or time passed): measure anew
        sent_ns = steady_ns()  # latency counts from before the state goes out
        self._publish_state(now_ns)
        self.answers.published(now_ns, sent_ns)

    # lockstep ----------------------------------------------------------------------
    def _lockstep_step(self, tau: np.ndarray) -> None:
        self.tau = self.plant.saturate(self.delay.delayed(tau))
        self.state = self.plant.step(self.state, self.tau, self.config.period_ns * 1e-9)
        self.measured = None
        self.counts['steps'] += 1
        self.monitor.tick(self.stepper.t_ns * 1e-9)  # simulation time: the loop's own time
        if self.wall_start_ns is None:
            self.wall_start_ns = self.stepper.wait_since_ns
        self._publish_state(self.stepper.t_ns)

    def _lockstep_watchdog(self) -> None:
        """While waiting: republish step k; report a wait longer than the timeout."""
        republish, timed_out = self.stepper.poll(steady_ns())
        if republish:
            self._publish_state(self.stepper.t_ns)
        if timed_out:
            self.counts['timeouts'] += 1
            self.get_logger().warning(
                f'lockstep: no effort_command for t = {self.stepper.t_ns * 1e-9:.3f} s after '
                f'{self.config.lockstep_timeout:g} s; waiting')

    # Common ----------------------------------------------------------------------
    def _log_brake(self, event: BrakeEvent | None) -> None:
        reaction = self.config.on_command_loss
        if event is BrakeEvent.ON:
            # The hold rests where the encoders last saw the robot.
            self.hold.engage(self._measurement()[0])
            self.get_logger().warning(f'no fresh effort_command: on_command_loss '
                                      f'{reaction!r} engaged')
        elif event is BrakeEvent.OFF:
            self.get_logger().info(f'effort_command received: {reaction!r} released')
        if event is not None:  # the drive's own reaction, engaged or released: at once
            self.diagnostics.soon()

    def _measurement(self) -> tuple[np.ndarray, np.ndarray]:
        """What the encoders report now (measured once a step)."""
        if self.measured is None:
            self.measured = self.plant.measure(self.state, self.rng)
        return self.measured

    def _command_loss(self, dt_ns: int) -> None:
        """The drive's reaction over ``dt_ns`` [ns] without a fresh command."""
        reaction = self.config.on_command_loss
        self.delay = CommandDelay(self.config.plant.command_delay)  # none of the old acts
        if reaction == 'brake':  # an ideal brake: the state is frozen, no effort applied
            self.tau = np.zeros(self.anat.nq)
            self.state = PlantState(self.state.q, np.zeros(self.anat.nq))
            return
        if reaction == 'zero':
            self.tau = np.zeros(self.anat.nq)
            self.state = self.plant.step(self.state, self.tau, dt_ns * 1e-9)
            return
        self.state, self.tau = hold_over(
            self.plant, self.hold, self.state, dt_ns, self.config.period_ns,
            lambda state: self.plant.measure(state, self.rng), self._measurement())

    def _publish_state(self, t_ns: int) -> None:
        if self.clock_pub is not None:
            set_stamp(self.clock_msg.clock, t_ns)
            self.clock_pub.publish(self.clock_msg)
        q, v = self._measurement()
        zeros = self.locked_zeros
        effort = self.tau.tolist() + zeros
        msg = self.state_msg  # reused, filled in place
        set_stamp(msg.header.stamp, t_ns)
        msg.position = q.tolist() + self.locked_values
        msg.velocity, msg.effort = v.tolist() + zeros, effort
        self.state_pub.publish(msg)
        if self.true_always or self.true_pub.get_subscription_count() > 0:
            true = self.true_msg
            set_stamp(true.header.stamp, t_ns)
            true.position = self.state.q.tolist() + self.locked_values
            true.velocity, true.effort = self.state.v.tolist() + zeros, effort
            self.true_pub.publish(true)
        self.stepper.published(steady_ns())

    def _diagnose(self) -> None:
        report = self.monitor.report()
        if self.stepper.timed_out:
            level, message = WARN, 'lockstep: waiting for effort_command (timeout)'
        elif self.brake.on:
            # Both, when both: the reaction, and the refused input that may explain it.
            refused = self.refusal.recent(steady_ns())
            level, message = WARN, (f'no fresh effort_command: on_command_loss '
                                    f'{self.config.on_command_loss!r} engaged' + (
                                        f'; refused input: {refused}' if refused else ''))
        elif self.refusal.recent(steady_ns()) is not None:
            level, message = WARN, f'refused input: {self.refusal.message}'
        else:
            level, message = OK, f'{self.config.mode} simulation'
        age = ('none' if self.command_wall_ns is None else
               f'{(steady_ns() - self.command_wall_ns) * 1e-6:.1f}')
        self.diagnostics.publish(report, level, message, {
            'mode': self.config.mode,
            'on_command_loss': self.config.on_command_loss,
            'sim_time_s': f'{self.stepper.t_ns * 1e-9:.3f}',
            'real_time_factor': self._real_time_factor(),
            'command_age_ms': age,
            **{k: str(v) for k, v in self.counts.items()},
            'brakes': str(self.brake.engagements),
            **self._answer_values(),
        })

    def _answer_values(self) -> dict[str, str]:
        """Realtime: the periods answered on time and the command latency, so far."""
        if self.config.mode != 'realtime':
            return {}
        return self.answers.report().values()

    def _real_time_factor(self) -> str:
        """Lockstep: simulated seconds per wall-clock second since the first step."""
        if self.wall_start_ns is None:
            return 'none'
        wall = (steady_ns() - self.wall_start_ns) * 1e-9
        return f'{self.stepper.t_ns * 1e-9 / wall:.3f}' if wall > 0.0 else 'none'


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_mock_plant``."""
    return run_node('anat_mock_plant', MockPlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
