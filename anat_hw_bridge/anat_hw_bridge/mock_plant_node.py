"""ROS 2 node: the simulated ANAT behind the same topics as the real robot.

realtime: integrates on the wall clock at ``rate`` and publishes joint_states each tick.
lockstep: owns the simulation time; publishes /clock and joint_states for step k, then
advances exactly one step once the effort_command stamped for step k arrives. While it
waits it republishes step k (for late joiners) and reports a wait longer than
``lockstep_timeout``; it never advances without a command, so a run is the same on a
loaded and an idle machine.

Watchdog: with no command yet, or none fresher than ``command_timeout`` (realtime), the
joints are braked: the state is held and the applied effort is zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from anat_description.errors import ConfigError, InvalidInput
from anat_description.loop_monitor import LoopMonitor
from anat_description.node_utils import (
    DIAGNOSTICS_QOS,
    MODEL_SPECS,
    STATE_QOS,
    declare_parameters,
    describe,
    model_from_parameters,
    ns_to_stamp,
    publish_status,
    run_node,
    stamp_to_ns,
)
from anat_description.validation import finite_array, require_positive
from anat_hw_bridge.plant import Plant, PlantConfig, PlantState

MODES = ('realtime', 'lockstep')
MAX_GAP_NS = 1_000_000_000  # [ns] longest interval integrated in one real-time tick
SPECS: dict[str, tuple[Any, Any]] = {
    **MODEL_SPECS,
    'rate': (1000.0, describe('simulation and joint_states rate [Hz]', low=1.0,
                              high=10000.0, read_only=True)),
    'mode': ('realtime', describe("'realtime' (wall clock) or 'lockstep' (publishes /clock)",
                                  read_only=True)),
    'initial_positions': ([0.0], describe('start configuration per active joint [m, rad]; '
                                          '[0.0] = mid-range', read_only=True)),
    'mass_scale': (1.0, describe('plant masses/inertias vs the model', low=0.01, high=100.0,
                                 read_only=True)),
    'friction_scale': (1.0, describe('plant friction vs the model', low=0.0, high=100.0,
                                     read_only=True)),
    'max_step': (0.0005, describe('longest RK4 sub-step [s]', low=1e-6, high=0.01,
                                  read_only=True)),
    'encoder_resolution': ([0.0], describe('per active joint [m or rad per count]; '
                                           '[0.0] = ideal', read_only=True)),
    'position_noise': (0.0, describe('position noise std [m or rad]', low=0.0, high=1.0,
                                     read_only=True)),
    'velocity_noise': (0.0, describe('velocity noise std [m/s or rad/s]', low=0.0,
                                     high=10.0, read_only=True)),
    'seed': (0, describe('seed of the measurement noise', low=0, high=2**31 - 1,
                         integer=True, read_only=True)),
    'command_timeout': (0.1, describe('realtime: brake when the newest command stamp is '
                                      'older [s]', low=0.0, high=10.0, read_only=True)),
    'lockstep_timeout': (2.0, describe('lockstep: report a wait for a command longer than '
                                       'this [s, wall]', low=0.01, high=3600.0,
                                       read_only=True)),
}


@dataclass(frozen=True)
class MockPlantConfig:
    """The node's validated settings (the plant core validates its own)."""

    rate: float  # [Hz]
    mode: str
    command_timeout: float  # [s]
    lockstep_timeout: float  # [s, wall]

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        require_positive('rate', self.rate)
        if self.mode not in MODES:
            raise ConfigError(f'mode = {self.mode!r} must be one of {list(MODES)}')
        require_positive('command_timeout', self.command_timeout, allow_zero=True)
        require_positive('lockstep_timeout', self.lockstep_timeout)


def plant_config(values: dict[str, Any]) -> PlantConfig:
    """Build the plant core's config from parameter values."""
    resolution = [float(r) for r in values['encoder_resolution']]
    return PlantConfig(
        max_step=float(values['max_step']), mass_scale=float(values['mass_scale']),
        friction_scale=float(values['friction_scale']),
        encoder_resolution=None if resolution == [0.0] else tuple(resolution),
        position_noise=float(values['position_noise']),
        velocity_noise=float(values['velocity_noise']))


class MockPlantNode(Node):
    """effort_command -> physics -> joint_states (and /clock in lockstep)."""

    def __init__(self) -> None:
        """Parameters -> config -> core -> publishers/subscriptions -> timers."""
        super().__init__('anat_mock_plant')
        values = declare_parameters(self, SPECS)
        self.config = MockPlantConfig(float(values['rate']), str(values['mode']),
                                      float(values['command_timeout']),
                                      float(values['lockstep_timeout']))
        self.anat = model_from_parameters(values)
        self.plant = Plant(self.anat.model, plant_config(values))
        n = self.anat.nq
        initial = [float(q) for q in values['initial_positions']]
        q0 = self.anat.neutral() if initial == [0.0] else finite_array(
            'initial_positions', initial, n)
        low, high = self.anat.model.lowerPositionLimit, self.anat.model.upperPositionLimit
        if np.any(q0 < low) or np.any(q0 > high):
            raise ConfigError(f'initial_positions = {q0.tolist()} must lie within the joint '
                              f'limits {low.tolist()} .. {high.tolist()}')
        self.state = PlantState(q0, np.zeros(n))
        self.rng = np.random.default_rng(int(values['seed']))
        self.period_ns = int(round(1e9 / self.config.rate))
        self.names = list(self.anat.joint_names) + list(self.anat.locked)
        self.locked_values = [float(v) for v in self.anat.locked.values()]
        self.tau = np.zeros(n)  # the effort applied over the last step [N, N.m]
        self.command: tuple[int, np.ndarray] | None = None  # (stamp ns, tau)
        self.command_wall_ns: int | None = None
        self.braked = True
        self.counts = {'steps': 0, 'commands': 0, 'refused': 0, 'timeouts': 0, 'brakes': 0}
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.monitor = LoopMonitor(1.0 / self.config.rate)
        self.t_ns = 0
        self.last_tick_ns: int | None = None
        self.wait_since_ns = self.steady.now().nanoseconds
        self.last_publish_wall_ns = 0
        self.timed_out = False
        self.wall_start_ns: int | None = None  # lockstep: wall time of the first step

        self.state_pub = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                                     DIAGNOSTICS_QOS)
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', STATE_QOS)
                          if self.config.mode == 'lockstep' else None)
        self.create_subscription(JointState, 'effort_command', self._on_command, STATE_QOS)
        if self.config.mode == 'realtime':
            self.create_timer(1.0 / self.config.rate, self._on_realtime_tick)
        else:
            self.create_timer(0.05, self._lockstep_watchdog, clock=self.steady)
            self._publish_state(self.t_ns)
        self.create_timer(1.0, self._diagnose, clock=self.steady)

    # Inputs ----------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            tau = self.anat.reorder(list(msg.name), np.asarray(msg.effort, dtype=float))
            tau = finite_array('effort_command', tau, self.anat.nq)
        except InvalidInput as exc:
            self.counts['refused'] += 1
            self.get_logger().error(f'effort_command refused: {exc}',
                                    throttle_duration_sec=5.0)
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        self.counts['commands'] += 1
        self.command_wall_ns = self.steady.now().nanoseconds
        if self.config.mode == 'lockstep':
            if stamp_ns == self.t_ns:  # an answer to an older step is stale: ignore it
                self._lockstep_step(tau)
            return
        self.command = (stamp_ns, tau)

    # realtime ----------------------------------------------------------------------
    def _on_realtime_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        self.monitor.tick(now_ns * 1e-9)
        if self.last_tick_ns is not None:
            dt_ns = now_ns - self.last_tick_ns
            # The watchdog judges the command only over time this node was awake: after a
            # stall of our own, queued commands have not been read yet.
            stalled = dt_ns > self.config.command_timeout * 1e9
            fresh = self.command is not None and (
                stalled or now_ns - self.command[0] <= self.config.command_timeout * 1e9)
            if fresh and self.command is not None and dt_ns > 0:
                self._release()
                self.tau = self.plant.saturate(self.command[1])
                # The robot keeps moving while the simulator is late: integrate the time
                # that really passed (bounded, so that a very long stall stays cheap).
                self.state = self.plant.step(self.state, self.tau, min(dt_ns, MAX_GAP_NS) * 1e-9)
                self.counts['steps'] += 1
            else:
                self._brake()
        self.last_tick_ns = now_ns
        self._publish_state(now_ns)

    # lockstep ----------------------------------------------------------------------
    def _lockstep_step(self, tau: np.ndarray) -> None:
        self._release()
        self.tau = self.plant.saturate(tau)
        self.state = self.plant.step(self.state, self.tau, self.period_ns * 1e-9)
        self.t_ns += self.period_ns
        self.counts['steps'] += 1
        self.monitor.tick(self.t_ns * 1e-9)  # simulation time: the loop's own time
        self.wait_since_ns = self.steady.now().nanoseconds
        if self.wall_start_ns is None:
            self.wall_start_ns = self.wait_since_ns
        self.timed_out = False
        self._publish_state(self.t_ns)

    def _lockstep_watchdog(self) -> None:
        """While waiting: republish step k; report a wait longer than the timeout."""
        now = self.steady.now().nanoseconds
        if now - self.last_publish_wall_ns > 100_000_000:
            self._publish_state(self.t_ns)
        if not self.timed_out and now - self.wait_since_ns > self.config.lockstep_timeout * 1e9:
            self.timed_out = True
            self.counts['timeouts'] += 1
            self.get_logger().warning(
                f'lockstep: no effort_command for t = {self.t_ns * 1e-9:.3f} s after '
                f'{self.config.lockstep_timeout:g} s; waiting')

    # Common ----------------------------------------------------------------------
    def _brake(self) -> None:
        if not self.braked:
            self.braked = True
            self.counts['brakes'] += 1
            self.get_logger().warning('no fresh effort_command: brake on')
        self.tau = np.zeros(self.anat.nq)
        self.state = PlantState(self.state.q, np.zeros(self.anat.nq))

    def _release(self) -> None:
        if self.braked:
            self.braked = False
            self.get_logger().info('effort_command received: brake off')

    def _publish_state(self, t_ns: int) -> None:
        stamp = ns_to_stamp(t_ns)
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=stamp))
        q, v = self.plant.measure(self.state, self.rng)
        zeros = [0.0] * len(self.locked_values)
        self.state_pub.publish(JointState(
            header=Header(stamp=stamp), name=self.names,
            position=q.tolist() + self.locked_values, velocity=v.tolist() + zeros,
            effort=self.tau.tolist() + zeros))
        self.last_publish_wall_ns = self.steady.now().nanoseconds

    def _diagnose(self) -> None:
        report = self.monitor.report()
        if self.timed_out:
            level, message = b'\x01', 'lockstep: waiting for effort_command (timeout)'
        elif self.braked:
            level, message = b'\x01', 'braked: no fresh effort_command'
        else:
            level, message = b'\x00', f'{self.config.mode} simulation'
        age = ('none' if self.command_wall_ns is None else
               f'{(self.steady.now().nanoseconds - self.command_wall_ns) * 1e-6:.1f}')
        publish_status(self, self.diagnostics_pub, report, level, message, {
            'mode': self.config.mode,
            'sim_time_s': f'{self.t_ns * 1e-9:.3f}',
            'real_time_factor': self._real_time_factor(),
            'command_age_ms': age,
            **{k: str(v) for k, v in self.counts.items()},
        })

    def _real_time_factor(self) -> str:
        """Lockstep: simulated seconds per wall-clock second since the first step."""
        if self.wall_start_ns is None:
            return 'none'
        wall = (self.steady.now().nanoseconds - self.wall_start_ns) * 1e-9
        return f'{self.t_ns * 1e-9 / wall:.3f}' if wall > 0.0 else 'none'


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_mock_plant``."""
    return run_node('anat_mock_plant', MockPlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
