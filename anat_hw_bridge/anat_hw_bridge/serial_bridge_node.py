"""ROS 2 lifecycle node ``anat_serial_bridge``: the topics of the robot on the MCU link.

effort_command (JointState, matched by name) -> COMMAND frames; STATE frames ->
joint_states (position and velocity from the encoders through the calibration, effort
from the measured current). The frames are PROTOCOL.md's, over pyserial: a device path
or any pyserial URL (the emulator's pty, ``socket://``, ``rfc2217://``). The
conversions are the pure :mod:`anat_hw_bridge.link`.

Lifecycle, as ROS 2 hardware drivers are managed: configure opens the port and
handshakes (a mismatched IDENT is refused with what disagrees), and joint_states flows
from then on (an inactive robot can be watched); activate lets fresh
commands through with ENABLE; deactivate sends the safe output (no ENABLE: the drive
holds the robot on its own); cleanup closes the port. ``autostart`` (default true)
configures and activates by itself, retrying every ``reconnect_period`` until the port
answers, so that a plain ``ros2 run`` works.

Safety: a non-finite command is never sent; one beyond the URDF effort limit is
clamped and counted. A command older than ``command_timeout`` on this node's clock ->
the safe output, reported. No STATE frame for ``state_timeout`` -> reported, and
joint_states stops (it never republishes old data as new: a STATE that waited in a
buffer, after a stall of this process, is told by its MCU tick, whose lag behind its
arrival stands out above the recent floor by more than ``max_state_lag``; it is counted
as ``stale_states`` and not published). The port disappearing ->
reported; the node reopens it and handshakes again when it returns, with torque
disabled until a fresh command arrives.

realtime: joint_states is stamped with its arrival on this node's clock. lockstep: the
MCU's tick is the time: /clock and the stamp are tick x period, one COMMAND answers
each state once, and the last /clock and joint_states are published again when no
command came for ``lockstep_poll`` (a controller that missed them, a node that joined).
The bridge then writes only COMMANDs after the handshake, so the MCU's input does not
depend on the wall clock (a HEARTBEAT would take a seq, and the firmware's timing
depends on the seq's bytes); a lone frame delimiter every ``lockstep_poll`` while it
waits tells the MCU it is alive.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import serial
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from anat_description.errors import AnatError, InvalidInput, ProtocolError
from anat_hw_bridge import protocol as p
from anat_hw_bridge.link import Calibration, LinkCodec, RoundTrip
from anat_hw_bridge.plant_policy import AnswerMonitor, LateGrace
from anat_hw_bridge.serial_bridge_params import SERIAL_BRIDGE_SPEC
from anat_ros_util.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from anat_ros_util.loop_monitor import LoopMonitor
from anat_ros_util.model_params import model_from_values
from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LOCKSTEP_STATE_QOS, STATE_QOS, joint_states_qos
from anat_ros_util.stamps import QueueLag, set_stamp, stamp_refusal, steady_ns
from anat_ros_util.throttle import KindThrottle, RecentReport

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


#: Write timeouts in a row that mean the port is lost (one is a stall of this process).
WRITE_TIMEOUTS_LOST = 3


class SerialBridgeNode(LifecycleNode):
    """effort_command -> COMMAND frames; STATE frames -> joint_states (and /clock)."""

    def __init__(self) -> None:
        """Parameters, model, calibration, topics; the port opens on configure."""
        super().__init__('anat_serial_bridge')
        params = NodeParameters(self, SERIAL_BRIDGE_SPEC)
        self.config = params.config
        self.anat = model_from_values(params.values)
        self.calibration = (Calibration.from_yaml(self.config.calibration_file, self.anat)
                            if self.config.calibration_file else Calibration.default(self.anat))
        self.lockstep = self.config.mode == 'lockstep'
        self.names = list(self.anat.joint_names) + list(self.anat.locked)
        self.locked_values = [float(v) for v in self.anat.locked.values()]
        self.locked_zeros = [0.0] * len(self.locked_values)
        self.state_msg = JointState(name=self.names)
        self.clock_msg = ClockMsg()
        self.state_pub = self.create_publisher(
            JointState, 'joint_states',
            joint_states_qos('lockstep' if self.lockstep else 'realtime'))
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', LOCKSTEP_STATE_QOS)
                          if self.lockstep else None)
        self.create_subscription(JointState, 'effort_command', self._on_command, STATE_QOS)
        self.diagnostics = DiagnosticsPublisher(self, hardware_id='anat_mcu_link',
                                                diagnose=self._diagnose)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.throttle = KindThrottle()
        self.refusal = RecentReport()
        self.lock = threading.Lock()  # the port's writes and the link's state
        self.port: serial.SerialBase | None = None
        self.codec: LinkCodec | None = None
        self.ident: p.Ident | None = None
        self.decoder = p.FrameDecoder(None)
        self.reader: threading.Thread | None = None
        self.seq = 0
        self.configured = self.active = False
        self.link_up = False
        self.enabled = False  # the last COMMAND sent carried ENABLE
        self.last_command_ns: int | None = None  # arrival of the newest good command
        self.grace = LateGrace()  # after a late command: the safe output once it ends
        self.last_state_ns: int | None = None  # arrival of the newest STATE
        self.silent_reported = False
        self.mcu: p.State | None = None
        self.last_tick: int | None = None
        self.mcu_time_ns = 0  # [ns] the MCU's tick x period, unwrapped
        self.buffered = QueueLag(int(self.config.max_state_lag * 1e9))  # stale STATEs
        self.answered_tick: int | None = None  # lockstep: the state a COMMAND answered
        self.last_poll_ns = 0
        self.last_write_ns = 0  # any bytes written
        self.round_trip = RoundTrip()
        # Realtime: when each state went out, and which got their command in time (the
        # mock plant's monitor: the same figures, the same definitions).
        self.answers = AnswerMonitor(1_000_000)
        self.answers_lock = threading.Lock()  # the reader publishes, the executor answers
        self.monitor = LoopMonitor(1e-3)
        self.counts = {'states': 0, 'commands': 0, 'clamped': 0, 'refused': 0,
                       'refused_names': 0, 'refused_non_finite': 0, 'refused_stamps': 0,
                       'refused_late': 0, 'dropped_states': 0, 'stale_states': 0,
                       'faults': 0, 'naks': 0, 'safe_outputs': 0,
                       'reconnects': 0, 'link_losses': 0, 'republished': 0,
                       'write_timeouts': 0}
        self.write_timeouts = 0  # in a row (see _send)
        self.window = {'rx': 0, 'tx': 0, 't': steady_ns()}
        self.last_fault: str | None = None
        self.last_fault_ns = 0  # when it came (steady)
        self.create_timer(min(self.config.command_timeout, self.config.state_timeout) / 2,
                          self._watch, clock=self.steady)
        self.create_timer(self.config.reconnect_period, self._reconnect, clock=self.steady)
        self.create_timer(1.0, self._diagnose, clock=self.steady)
        if self.config.autostart:
            self._autostart()

    # Lifecycle ---------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the port and handshake; FAILURE (with the reason) leaves it unconfigured."""
        try:
            self._connect()
        except (AnatError, serial.SerialException, OSError, ValueError) as exc:
            self._report('connect', f'configure: {self.config.port}: {exc}')
            return FAILURE
        self.configured = True
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Fresh commands from now on go out with ENABLE."""
        self.active = True
        self.get_logger().info('active: effort_command drives the robot')
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """The safe output: torque disabled, the drive holds."""
        self.active = False
        self._send_safe('deactivated')
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the port."""
        self._disconnect()
        self.configured = False
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """The safe output, then close."""
        self.active = False
        self._send_safe('shutting down')
        self._disconnect()
        return SUCCESS

    def _autostart(self) -> None:
        """Configure and activate (from the reconnect timer until it succeeds)."""
        if not self.configured:
            self.trigger_configure()
        if self.configured and not self.active:
            self.trigger_activate()

    # The port ----------------------------------------------------------------------
    def _connect(self) -> None:
        """Open, HELLO, wait for IDENT, check it; start the reader. Raises on failure."""
        cfg = self.config
        # Lockstep has no wall-clock deadline: pyserial raises 'Write timeout' when this
        # process stalls mid-write past write_timeout, even with every byte written: a
        # stall would become a link loss and a reconnect, and change the run.
        port = serial.serial_for_url(cfg.port, baudrate=cfg.baud_rate,
                                     timeout=cfg.read_timeout,
                                     write_timeout=None if self.lockstep else 0.1)
        try:
            port.reset_input_buffer()
            decoder = p.FrameDecoder(None)
            port.write(p.encode(p.Hello(), 0))
            deadline = time.monotonic() + cfg.handshake_timeout
            ident = None
            pending: list[p.Message] = []
            while ident is None:
                if time.monotonic() > deadline:
                    raise ProtocolError(f'no IDENT within {cfg.handshake_timeout:g} s of '
                                        'HELLO: is the MCU powered and at this baud rate?')
                for msg, _ in decoder.feed(port.read(max(1, port.in_waiting))):
                    if isinstance(msg, p.Ident) and ident is None:
                        ident = msg
                    elif isinstance(msg, p.Nak) and msg.reason == p.NAK_VERSION:
                        raise ProtocolError('the MCU refused protocol version '
                                            f'{p.PROTOCOL_VERSION} (NAK 4)')
                    elif ident is not None:
                        pending.append(msg)
            codec = LinkCodec(ident, self.calibration, self.anat)
        except BaseException:
            port.close()
            raise
        with self.lock:
            self.port, self.codec, self.ident, self.decoder = port, codec, ident, decoder
            self.seq, self.enabled, self.link_up = 1, False, True
            self.last_command_ns = None  # torque stays disabled until a fresh command
            self.grace = LateGrace()
            self.last_state_ns = steady_ns()
            self.last_tick = self.answered_tick = None
            self.mcu_time_ns = 0
            self.buffered = QueueLag(int(cfg.max_state_lag * 1e9))  # a new MCU clock
            self.monitor = LoopMonitor(ident.period_us * 1e-6)
            with self.answers_lock:
                self.answers = AnswerMonitor(ident.period_us * 1000)
        self.get_logger().info(
            f'{cfg.port}: firmware 0x{ident.firmware_id:08x}, protocol {ident.version}, '
            f'{len(ident.joints)} joints, period {ident.period_us} us; torque disabled until '
            'a fresh effort_command')
        for msg in pending:
            self._frame(msg)
        self.reader = threading.Thread(target=self._read, args=(port,), daemon=True,
                                       name='anat_serial_reader')
        self.reader.start()

    def _disconnect(self) -> None:
        with self.lock:
            port, self.port, self.link_up = self.port, None, False
        if port is not None:
            port.close()
        if self.reader is not None and self.reader is not threading.current_thread():
            self.reader.join(timeout=1.0)
        self.reader = None

    def _read(self, port: serial.SerialBase) -> None:
        """The reader thread: bytes -> frames -> joint_states, until the port fails."""
        try:
            while self._serving(port):
                data = port.read(max(1, port.in_waiting))
                if data:
                    for msg, _ in self.decoder.feed(data):
                        self._frame(msg)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            if self._serving(port):  # not a close of our own
                self._lost(f'{exc}')

    def _serving(self, port: serial.SerialBase) -> bool:
        """Whether ``port`` is still the link's port (a reconnect replaces it)."""
        return self.port is port

    def _lost(self, why: str) -> None:
        """The port failed: torque is gone with it; report, and let _reconnect retry."""
        with self.lock:
            port, self.port, self.link_up, self.enabled = self.port, None, False, False
        if port is None:
            return  # the reader and a writer both saw it: reported once
        self.counts['link_losses'] += 1
        try:
            port.close()
        except (serial.SerialException, OSError):
            pass
        self.get_logger().error(f'{self.config.port} lost ({why}): no torque on the link; '
                                f'retrying every {self.config.reconnect_period:g} s')
        self._diagnose()

    def _reconnect(self) -> None:
        if self.config.autostart and not (self.configured and self.active):
            self._autostart()
            return
        if self.configured and not self.link_up:
            try:
                self._connect()
            except (AnatError, serial.SerialException, OSError, ValueError) as exc:
                self._report('connect', f'reconnect: {self.config.port}: {exc}')
                return
            self.counts['reconnects'] += 1
            self.get_logger().warning(f'{self.config.port} reconnected and handshaken')

    def _write(self, msg: p.Message) -> int | None:
        """Send ``msg``; its seq, or None when there is no link."""
        with self.lock:
            if self.port is None:
                return None
            seq = self.seq
            self.seq = (self.seq + 1) & 0xFF
            if not self._send(p.encode(msg, seq)):
                return None
        self.window['tx'] += 1
        return seq

    def _send(self, data: bytes) -> bool:
        """Write ``data`` (the lock held); False when the port failed (reported).

        pyserial raises 'Write timeout' when this process stalled past write_timeout in
        the middle of a write, even with every byte written (it looks at its deadline
        after writing). So a timeout is counted and the link kept: a frame cut short
        is refused by the MCU's CRC, and the next one resyncs. Only a port that times
        out WRITE_TIMEOUTS_LOST writes in a row is taken for lost.
        """
        assert self.port is not None
        try:
            self.port.write(data)
        except serial.SerialTimeoutException as exc:
            self.counts['write_timeouts'] += 1
            self.write_timeouts += 1
            if self.write_timeouts >= WRITE_TIMEOUTS_LOST:
                threading.Thread(target=self._lost, args=(f'write: {exc}, '
                                                          f'{self.write_timeouts} in a row',
                                                          )).start()
                return False
        except (serial.SerialException, OSError) as exc:
            threading.Thread(target=self._lost, args=(f'write: {exc}',)).start()
            return False
        else:
            self.write_timeouts = 0
        self.last_write_ns = steady_ns()
        return True

    def _keep_alive(self) -> None:
        """Lockstep: a lone delimiter, an empty frame that both sides skip (no seq)."""
        with self.lock:
            if self.port is not None:
                self._send(p.DELIMITER)

    # Frames in ---------------------------------------------------------------------
    def _frame(self, msg: p.Message) -> None:
        now_ns = steady_ns()
        self.window['rx'] += 1
        if isinstance(msg, p.State):
            self._on_state(msg, now_ns)
        elif isinstance(msg, p.Fault):
            self.counts['faults'] += 1
            self.last_fault = f'FAULT code {msg.code} joint {msg.joint} value {msg.value}'
            self.last_fault_ns = now_ns
            self._report('fault', f'MCU reports {self.last_fault}')
        elif isinstance(msg, p.Nak):
            self.counts['naks'] += 1
            self._report('nak', f'MCU refused a frame (seq {msg.seq}, type 0x{msg.type:02x}): '
                         f'{p.NAK_REASONS.get(msg.reason, msg.reason)}')

    def _on_state(self, state: p.State, now_ns: int) -> None:
        codec = self.codec
        if codec is None or len(state.joints) != codec.n:
            return
        assert self.ident is not None
        if self.last_tick is not None:
            gap = (state.tick - self.last_tick) & 0xFFFFFFFF
            if gap == 0 and not self.lockstep:
                return  # the same tick again: not new data
            self.counts['dropped_states'] += max(0, gap - 1)
            self.mcu_time_ns += gap * self.ident.period_us * 1000
        self.last_tick = state.tick
        self.mcu = state
        if not self.lockstep and self.buffered.stale(self.mcu_time_ns, now_ns):
            # Sampled by the MCU longer ago than its arrival says: it waited in a buffer
            # behind a stall of this process. Old data: not published, not fresh.
            self.counts['stale_states'] += 1
            return
        self.last_state_ns = now_ns
        self.silent_reported = False
        self.counts['states'] += 1
        self.monitor.tick(now_ns * 1e-9)
        self.round_trip.state_received(state.command_seq, now_ns * 1e-9)
        q, v, effort = codec.joint_values(state)
        if self.lockstep:
            t_ns = state.tick * self.ident.period_us * 1000
            if self.clock_pub is not None:
                set_stamp(self.clock_msg.clock, t_ns)
                self.clock_pub.publish(self.clock_msg)
        else:
            t_ns = self.get_clock().now().nanoseconds
            with self.answers_lock:
                self.answers.published(t_ns, now_ns)
        msg = self.state_msg
        set_stamp(msg.header.stamp, t_ns)
        msg.position = q.tolist() + self.locked_values
        msg.velocity = v.tolist() + self.locked_zeros
        msg.effort = effort.tolist() + self.locked_zeros
        self.state_pub.publish(msg)

    # Commands out ------------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        now_ns = steady_ns()
        try:
            tau = self.anat.reorder(list(msg.name), np.asarray(msg.effort, dtype=float))
            if not np.all(np.isfinite(tau)):
                raise InvalidInput('non-finite effort', 'non_finite')
        except (InvalidInput, ValueError, TypeError) as exc:
            self._refuse(getattr(exc, 'kind', 'names'), f'effort_command refused: {exc}')
            return
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        tick: int | None = None
        if self.lockstep:
            period_ns = self.ident.period_us * 1000 if self.ident is not None else 0
            tick = stamp_ns // period_ns if period_ns else None
            if tick is None or tick != self.last_tick or tick == self.answered_tick:
                return  # not the answer to the newest state, or answered already
        else:
            refusal = stamp_refusal(stamp_ns, self.get_clock().now().nanoseconds,
                                    int(self.config.stamp_tolerance * 1e9))
            if refusal is not None:
                self._refuse('stamps', f'effort_command refused: {refusal}')
                return
            with self.answers_lock:
                age = self.answers.age(stamp_ns, now_ns)
            if age is not None and age > self.config.max_command_latency * 1e9:
                # Not sent; the command in force (from an older state still) stays for
                # at most max_command_latency more, then the safe output (_watch).
                self.grace.late(now_ns, int(self.config.max_command_latency * 1e9))
                self._refuse('late', f'effort_command refused: it answers the joint_states '
                             f'of {age * 1e-6:.1f} ms ago (max_command_latency '
                             f'{self.config.max_command_latency * 1e3:g} ms)')
                return
        self.last_command_ns = now_ns
        self.grace.on_time()
        if not (self.active and self.codec is not None and self.link_up):
            return
        if self.mcu is not None and self.mcu.status & p.ST_ESTOP:
            self._report('estop', 'the MCU latched its e-stop: commands are not applied '
                         'until a RESET')
        command, clamped = self.codec.command(tau, p.ENABLE)
        if clamped:
            self.counts['clamped'] += 1
            self._report('clamped', f'effort_command beyond the URDF effort limit on '
                         f'{clamped} joint(s): clamped')
        if tick is not None:
            # Before the write: the next state may arrive (on the reader thread) before
            # the write returns.
            self.answered_tick = tick
        seq = self._write(command)
        if seq is not None:
            self.counts['commands'] += 1
            self.enabled = True
            self.round_trip.command_sent(seq, now_ns * 1e-9)
            if not self.lockstep:  # a cycle is complete when it went out in time
                with self.answers_lock:
                    self.answers.answered(stamp_ns, now_ns)

    def _send_safe(self, why: str) -> None:
        """The safe output (no ENABLE, zero torque: the drive holds), reported."""
        if self.codec is None:
            return
        if self._write(self.codec.safe()) is not None:
            self.counts['safe_outputs'] += 1
            if self.enabled:
                self.get_logger().warning(f'safe output sent ({why}): torque disabled, the '
                                          'drive holds')
            self.enabled = False

    def _refuse(self, kind: str, message: str) -> None:
        self.counts['refused'] += 1
        key = f'refused_{kind}'
        self.counts[key] = self.counts.get(key, 0) + 1
        if kind == 'late':  # a slow loop, not a bad input: counted, a WARN every 5 s
            if self.throttle.allow(kind, steady_ns()):
                self.get_logger().warning(message)
            return
        self._report(kind, message)

    def _report(self, kind: str, message: str) -> None:
        """Log at most once per kind per 5 s; in /diagnostics at once and for 2 s."""
        now = steady_ns()
        self.refusal.note(message, now)
        if self.throttle.allow(kind, now):
            self.get_logger().error(message)
        self.diagnostics.soon(now)

    # Watchdogs ---------------------------------------------------------------------
    def _watch(self) -> None:
        now_ns = steady_ns()
        if not self.link_up:
            return
        if self.lockstep:
            poll_ns = self.config.lockstep_poll * 1e9
            if (self.last_tick is not None and self.answered_tick != self.last_tick
                    and now_ns - self.last_poll_ns > poll_ns
                    and self.last_state_ns is not None
                    and now_ns - self.last_state_ns > poll_ns):
                # Unanswered: the controller may have missed it (not yet subscribed), and
                # a node that joined since has no time yet: both published again here,
                # not asked of the MCU (time waits for the answer).
                self.last_poll_ns = now_ns
                self.counts['republished'] += 1
                if self.clock_pub is not None:
                    self.clock_pub.publish(self.clock_msg)
                self.state_pub.publish(self.state_msg)
            if now_ns - self.last_write_ns > poll_ns:
                self._keep_alive()
            return
        late = self.grace.expired(now_ns)
        stale = (self.last_command_ns is None or late
                 or now_ns - self.last_command_ns > self.config.command_timeout * 1e9)
        if stale and self.enabled:
            self._send_safe('effort_command only late (max_command_latency '
                            f'{self.config.max_command_latency:g} s)' if late else
                            f'no effort_command within {self.config.command_timeout:g} s')
            if not self.enabled:
                self.diagnostics.soon(now_ns)  # torque disabled: in /diagnostics at once
        elif stale and now_ns - self.last_poll_ns > 0.1e9:
            self.last_poll_ns = now_ns
            self._write(p.Heartbeat())
        if (self.last_state_ns is not None and not self.silent_reported
                and now_ns - self.last_state_ns > self.config.state_timeout * 1e9):
            self.silent_reported = True
            self.get_logger().error(f'no STATE frame within {self.config.state_timeout:g} s: '
                                    'joint_states stopped')
            self._diagnose()

    def _diagnose(self) -> None:
        now = steady_ns()
        report = self.monitor.report()
        window_s = max(1e-9, (now - self.window['t']) * 1e-9)
        values = {key: str(value) for key, value in self.counts.items()}
        decoder = self.decoder.counts
        values.update({
            'port': self.config.port, 'link': 'up' if self.link_up else 'down',
            'frames_rx_per_s': f"{self.window['rx'] / window_s:.1f}",
            'frames_tx_per_s': f"{self.window['tx'] / window_s:.1f}",
            'crc_errors': str(decoder.crc_errors), 'resyncs': str(decoder.resyncs),
            'refused_frames': str(decoder.refused),
            'since_last_state_ms': ('none' if self.last_state_ns is None
                                    else f'{(now - self.last_state_ns) * 1e-6:.1f}'),
            'torque_enabled': str(self.enabled),
        })
        self.window = {'rx': 0, 'tx': 0, 't': now}
        if not self.lockstep:
            with self.answers_lock:
                values.update(self.answers.report().values())
        trip = self.round_trip.percentiles()
        if trip is not None:
            values['round_trip_p50_ms'] = f'{trip[0] * 1e3:.3f}'
            values['round_trip_p99_ms'] = f'{trip[1] * 1e3:.3f}'
        if self.mcu is not None:
            values['mcu_status'] = f'0x{self.mcu.status:02x}'
            values['mcu_fault_mask'] = f'0x{self.mcu.fault_mask:02x}'
            values['mcu_tick'] = str(self.mcu.tick)
        level, message = OK, 'link up'
        recent = self.refusal.recent(now)
        fault_recent = self.last_fault is not None and now - self.last_fault_ns < 5e9
        if self.last_fault is not None:
            values['mcu_last_fault'] = self.last_fault
        if not self.configured and not self.config.autostart:
            level, message = WARN, (f'unconfigured: {self.config.port} is closed (the '
                                    'lifecycle configure transition opens it)')
        elif not self.link_up:
            level, message = ERROR, f'{self.config.port}: no link (retrying)'
        elif self.silent_reported:
            level, message = ERROR, 'no STATE frames: joint_states stopped'
        elif self.mcu is not None and (self.mcu.status & (p.ST_WATCHDOG | p.ST_ESTOP
                                                          | p.ST_FAULT) or fault_recent):
            # The MCU's own word first: its status bits, and a FAULT of the last 5 s
            # (the watchdog's is released by the next command, within a period).
            level = WARN
            message = 'MCU: ' + ', '.join([name for bit, name in (
                (p.ST_WATCHDOG, 'watchdog (command-loss reaction)'),
                (p.ST_ESTOP, 'e-stop latched'), (p.ST_FAULT, 'fault')) if self.mcu.status & bit]
                + ([f'reported {self.last_fault}'] if fault_recent else []))
        elif recent is not None:
            level, message = WARN, recent
        elif not self.enabled:
            level, message = OK, 'link up, torque disabled (the drive holds)'
        self.diagnostics.publish(report, level, message, values)


def main() -> None:
    """``ros2 run anat_hw_bridge anat_serial_bridge``."""
    raise SystemExit(run_node('anat_serial_bridge', SerialBridgeNode))


if __name__ == '__main__':
    main()
