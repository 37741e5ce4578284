"""The microcontroller's side of PROTOCOL.md, pure: what the ANAT's firmware does.

The emulated microcontroller (``anat_mcu_emulator``) runs this core on a pty; the C
firmware does the same in C. One :class:`Mcu` owns the plant core, the actuator chain
(:mod:`anat_hw_bridge.actuator`) and the drive's command-loss reaction:

- the handshake: HELLO of version 1 -> IDENT; another version -> NAK 4; anything else
  before the handshake -> NAK 5; a bad frame -> NAK with its reason;
- COMMAND: its torques become the drive's command at the next control tick, while it
  carries ENABLE; ESTOP latches the safe state until a RESET with bit 0;
- every control tick (:meth:`Mcu.tick`): the torque of the period (the host's command,
  or the reaction), the actuator chain, one plant step of ``period_us``, then a STATE
  with the encoder counts, the velocity, the measured current and the status;
- the watchdog: no valid COMMAND within ``command_timeout`` -> the reaction
  (``on_command_loss``: ``hold``, a local PD at the last encoder position with the last
  applied torque as feed-forward; ``brake``; ``zero``), status WATCHDOG and one FAULT 4;
  released only by a valid COMMAND with ENABLE. Before the first command, and while a
  command has no ENABLE or the e-stop is latched, the drive holds the same way (the
  firmware's gravity table feeds the hold before any torque was applied).

Time is the MCU's own: ticks of ``period_us``. The caller decides when a tick happens
(the emulator: on its clock in real time, on each COMMAND in lockstep). Pure (no rclpy,
no serial port, no clock).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from anat_description.errors import ConfigError
from anat_description.hold import GravityHold
from anat_description.model import AnatModel
from anat_description.validation import require_periods
from anat_hw_bridge import protocol as p
from anat_hw_bridge.actuator import Actuator, anat_drives
from anat_hw_bridge.command_loss import DRIVE_PERIOD_NS, check_reaction
from anat_hw_bridge.plant import Plant, PlantState

#: 'ANAT' in ASCII: the emulator's firmware id (the C firmware has its own).
FIRMWARE_ID = 0x414E4154


@dataclass(frozen=True)
class McuConfig:
    """The firmware's settings (the C firmware has them at compile time)."""

    period_us: int = 1000  # [us] the control tick
    command_timeout: float = 0.1  # [s] the watchdog: a COMMAND at least this often
    on_command_loss: str = 'hold'
    firmware_id: int = FIRMWARE_ID
    velocity_lsb: int = 8  # [counts/s] per LSB of a reported velocity
    current_lsb: int = 1000  # [uA] per LSB of a reported current
    prismatic_torque_lsb: int = 1  # [uN] per LSB of a commanded force
    revolute_torque_lsb: int = 1  # [uN.m] per LSB of a commanded torque

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        if not 100 <= self.period_us <= 65535:
            raise ConfigError(f'period_us = {self.period_us} must be in [100, 65535]')
        require_periods('command_timeout', self.command_timeout, self.period_us * 1e-6,
                        'the watchdog would engage between two COMMANDs')
        check_reaction(self.on_command_loss)
        for name in ('velocity_lsb', 'current_lsb', 'prismatic_torque_lsb',
                     'revolute_torque_lsb'):
            value = getattr(self, name)
            if not 1 <= value <= 65535:
                raise ConfigError(f'{name} = {value} must be in [1, 65535]')


@dataclass
class McuCounts:
    """What the MCU saw and did, for its diagnostics and the tests."""

    ticks: int = 0
    commands: int = 0
    naks: int = 0
    watchdog_trips: int = 0
    estops: int = 0


class Mcu:
    """One microcontroller (or a hub speaking for all joints) with its robot attached."""

    def __init__(self, anat: AnatModel, plant: Plant, state: PlantState,
                 config: McuConfig | None = None, ideal: bool = False,
                 rng: np.random.Generator | None = None) -> None:
        """At power-up: the robot at ``state``, the drive holding it, no handshake yet."""
        self.anat, self.plant, self.state = anat, plant, state
        self.config = config if config is not None else McuConfig()
        self.rng = rng
        self.n = anat.nq
        prismatic = anat.prismatic()
        self.actuator = Actuator(anat_drives(prismatic), ideal=ideal)
        cfg = self.config
        lsb = np.where(prismatic, cfg.prismatic_torque_lsb, cfg.revolute_torque_lsb)
        self.torque_lsb = lsb.astype(float) * 1e-6  # [N, N.m]
        # IDENT's counts per unit: per metre for the carriage, per revolution otherwise.
        per_unit = self.actuator.counts_per_unit * np.where(prismatic, 1.0, 2.0 * np.pi)
        self.scaling = tuple(p.JointScaling(bool(pr), int(round(c)), int(t), cfg.current_lsb,
                                            cfg.velocity_lsb)
                             for pr, c, t in zip(prismatic, per_unit, lsb, strict=True))
        self.period_s = cfg.period_us * 1e-6
        self.timeout_ticks = int(np.ceil(cfg.command_timeout / self.period_s))
        self.hold = GravityHold(anat.model)
        self.decoder = p.FrameDecoder(None)
        self.counts = McuCounts()
        self.seq = 0
        self.ready = False  # the handshake happened
        self.tick_count = 0
        self.tau_command = np.zeros(self.n)  # [N, N.m] the host's torque in force
        self.enabled = False  # the host's torques are applied
        self.estop = False  # latched
        self.watchdog = False  # the command-loss reaction acts for lack of commands
        self.faults = 0  # fault mask
        self.last_command_tick: int | None = None
        self.command_seq = 0
        self.tau_applied = np.zeros(self.n)  # [N, N.m] what the drive applied last tick
        self.current = np.zeros(self.n)  # [A]
        self.current_measured = np.zeros(self.n)  # [A] the sensor's reading of the tick
        self.count = self.actuator.counts(state.q)
        self.count_rate = self.state.v * self.actuator.counts_per_unit  # [counts/s]
        self.holding = False
        self.new_command = False  # whether the last receive() brought a COMMAND
        self.greeted = False  # ... or a HELLO it answered with IDENT
        self.polled = False  # ... or a HEARTBEAT
        self.outbox: list[bytes] = []

    # Frames in -------------------------------------------------------------------
    def receive(self, data: bytes) -> list[bytes]:
        """Feed bytes from the host; the frames to send at once (IDENT, NAK).

        A COMMAND is not applied here: it takes effect at the next :meth:`tick`;
        :attr:`new_command` says whether one arrived (lockstep ticks on it).
        """
        self.new_command = self.polled = self.greeted = False
        frames = self.decoder.feed(data)
        for reason, seq, kind in self.decoder.refusals:
            self._send(p.Nak(reason, seq, kind))
        self.decoder.refusals.clear()
        for msg, seq in frames:
            self._handle(msg, seq)
        out, self.outbox = self.outbox, []
        return out

    def _handle(self, msg: p.Message, seq: int) -> None:
        if isinstance(msg, p.Hello):
            if msg.version != p.PROTOCOL_VERSION:
                self._send(p.Nak(p.NAK_VERSION, seq, p.HELLO))
                return
            self.ready = self.greeted = True
            self.decoder.n = self.n
            self._send(p.Ident(p.PROTOCOL_VERSION, self.config.firmware_id,
                               self.config.period_us, self.scaling))
            return
        if not self.ready:
            self._send(p.Nak(p.NAK_NOT_READY, seq, msg.TYPE))
            return
        if isinstance(msg, p.Command):
            self.counts.commands += 1
            self.command_seq = seq
            self.last_command_tick = self.tick_count
            self.new_command = True
            if msg.flags & p.ESTOP and not self.estop:
                self.estop = True
                self.counts.estops += 1
            self.tau_command = np.asarray(msg.torque, dtype=float) * self.torque_lsb
            self.enabled = bool(msg.flags & p.ENABLE) and not self.estop
            if self.enabled:
                self.watchdog = False
        elif isinstance(msg, p.Reset):
            if msg.what & p.RESET_ESTOP:
                self.estop = False
            if msg.what & p.RESET_FAULTS:
                self.faults = 0
        elif isinstance(msg, p.Heartbeat):
            self.polled = True
        else:  # an MCU -> host type sent to the MCU
            self._send(p.Nak(p.NAK_TYPE, seq, msg.TYPE))

    def _send(self, msg: p.Message) -> None:
        if isinstance(msg, p.Nak):
            self.counts.naks += 1
        self.outbox.append(p.encode(msg, self.seq))
        self.seq = (self.seq + 1) & 0xFF

    # The control tick --------------------------------------------------------------
    def tick(self) -> list[bytes]:
        """One control period: apply the torque, step the robot; the STATE (+ FAULT)."""
        stale = (self.last_command_tick is None
                 or self.tick_count - self.last_command_tick >= self.timeout_ticks)
        if stale and self.enabled and not self.watchdog:
            self.watchdog = True
            self.enabled = False
            self.counts.watchdog_trips += 1
            self._send(p.Fault(p.FAULT_WATCHDOG, 0xFF, 0))
        q_enc, v_enc = self._encoders()
        if self.enabled:
            self.holding = False
            tau = self.tau_command
            applied, self.current = self.actuator.torque(tau, self.state.v)
            self.state = self.plant.step(self.state, self.plant.saturate(applied),
                                         self.period_s)
            self.tau_applied = applied
        else:
            self._react(q_enc, v_enc)
        self.tick_count += 1
        self.counts.ticks += 1
        previous = self.count
        self.count = self.actuator.counts(self.state.q)
        if self.actuator.ideal:
            self.count_rate = self.state.v * self.actuator.counts_per_unit
        else:  # the firmware differences its counts over the period
            self.count_rate = (self.count - previous) / self.period_s
        self.current_measured = self._current_reading()  # once a tick, as the ADC samples
        self.outbox.append(self.state_frame())
        out, self.outbox = self.outbox, []
        return out

    def state_frame(self) -> bytes:
        """The STATE of the last tick (sent by each tick; lockstep also on request).

        Asked again (a HEARTBEAT in lockstep), it carries the same readings: the sensors
        are sampled once a tick, as the firmware's are.
        """
        cfg = self.config
        readings = tuple(p.JointReading(int(c), _i16(v / cfg.velocity_lsb),
                                        _i16(i / (cfg.current_lsb * 1e-6)))
                         for c, v, i in zip(self.count, self.count_rate,
                                            self.current_measured, strict=True))
        status = ((p.ST_ENABLED if self.enabled else 0) | (p.ST_ESTOP if self.estop else 0)
                  | (p.ST_WATCHDOG if self.watchdog else 0)
                  | (p.ST_FAULT if self.faults else 0))
        frame = p.encode(p.State(self.command_seq, self.tick_count & 0xFFFFFFFF, status,
                                 self.faults, readings), self.seq)
        self.seq = (self.seq + 1) & 0xFF
        return frame

    def _encoders(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint position [m, rad] and velocity [m/s, rad/s] from the encoders."""
        per_unit = self.actuator.counts_per_unit
        return self.count / per_unit, self.count_rate / per_unit

    def _current_reading(self) -> np.ndarray:
        """[A] the current sensor's value."""
        if self.actuator.ideal:
            return self.current
        return self.actuator.current_reading(self.current, self.rng) * self.actuator.current_lsb

    def _react(self, q_enc: np.ndarray, v_enc: np.ndarray) -> None:
        """The drive on its own for one period: hold, brake or zero."""
        reaction = self.config.on_command_loss
        if reaction == 'brake':  # an ideal brake: the state is frozen
            self.state = PlantState(self.state.q, np.zeros(self.n))
            self.tau_applied = np.zeros(self.n)
            self.current = np.zeros(self.n)
            return
        if reaction == 'zero':
            applied, self.current = self.actuator.torque(np.zeros(self.n), self.state.v)
            self.state = self.plant.step(self.state, self.plant.saturate(applied),
                                         self.period_s)
            self.tau_applied = applied
            return
        if not self.holding:
            self.holding = True
            # The last torque the drive applied; at power-up, the gravity table's.
            feed_forward = self.tau_applied if self.tick_count else None
            self.hold.engage(q_enc, feed_forward)
        # The drive's own PD runs at its own rate, at least 1 kHz (DRIVE_PERIOD_NS),
        # within a longer tick: sampled every 10 ms it throws the light modules. It acts
        # through the same chain as the host's torques.
        substeps = -(-self.config.period_us * 1000 // DRIVE_PERIOD_NS)
        h = self.period_s / substeps
        per_unit, last = self.actuator.counts_per_unit, self.count
        for i in range(substeps):
            if i:  # the encoders again, as the firmware's inner loop reads them
                count = self.actuator.counts(self.state.q)
                q_enc = count / per_unit
                v_enc = (self.state.v if self.actuator.ideal
                         else (count - last) / (h * per_unit))
                last = count
            applied, self.current = self.actuator.torque(self.hold.torque(q_enc, v_enc),
                                                         self.state.v)
            self.state = self.plant.step(self.state, self.plant.saturate(applied), h)
        self.tau_applied = applied


def _i16(value: float) -> int:
    """``value`` rounded and saturated to a signed 16-bit field."""
    return int(min(32767, max(-32768, round(float(value)))))
