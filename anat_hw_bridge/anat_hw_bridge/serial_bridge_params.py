"""Parameters of the serial bridge node (``anat_serial_bridge``), declared once; pure."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anat_description.errors import ConfigError
from anat_description.validation import require_positive
from anat_ros_util.model_params import MODEL_PARAMS
from anat_ros_util.params import NodeSpec, ParamSpec

#: realtime: states are stamped on arrival; lockstep: the MCU's tick is the time (/clock).
MODES = ('realtime', 'lockstep')


@dataclass(frozen=True)
class SerialBridgeConfig:
    """The bridge's validated settings (times in s)."""

    port: str  # a device path or any pyserial URL
    baud_rate: int  # [bit/s]
    read_timeout: float
    calibration_file: str  # '' = the emulator's assumed drives, the model's joint order
    mode: str
    autostart: bool
    handshake_timeout: float
    command_timeout: float  # a command older than this on arrival -> the safe output
    state_timeout: float  # no STATE frame for this long -> reported
    stamp_tolerance: float  # largest |command stamp - arrival| accepted (realtime)
    reconnect_period: float
    lockstep_poll: float  # lockstep: republish the state, keep alive, after this long [s]
    max_command_latency: float = 0.02  # realtime: an answer to an older state is refused
    max_state_lag: float = 0.01  # realtime: a STATE that waited longer is not published

    def __post_init__(self) -> None:
        """Check the fields and the timeouts against each other; raise ConfigError."""
        if not self.port:
            raise ConfigError("port = '' must name the serial device or a pyserial URL "
                              "(e.g. /dev/ttyUSB0, or the emulator's pty)")
        if self.mode not in MODES:
            raise ConfigError(f'mode = {self.mode!r} must be one of {list(MODES)}')
        for name in ('read_timeout', 'handshake_timeout', 'command_timeout', 'state_timeout',
                     'stamp_tolerance', 'reconnect_period', 'lockstep_poll',
                     'max_command_latency', 'max_state_lag'):
            require_positive(name, getattr(self, name))
        require_positive('baud_rate', self.baud_rate)
        if self.read_timeout > self.state_timeout:
            raise ConfigError(f'read_timeout = {self.read_timeout:g} s must not exceed '
                              f'state_timeout = {self.state_timeout:g} s: a silent link would '
                              'be seen late')


def serial_bridge_config(values: Mapping[str, Any]) -> SerialBridgeConfig:
    """Build the validated config from every parameter's value."""
    return SerialBridgeConfig(
        port=str(values['port']), baud_rate=int(values['baud_rate']),
        read_timeout=float(values['read_timeout']),
        calibration_file=str(values['calibration_file']), mode=str(values['mode']),
        autostart=bool(values['autostart']),
        handshake_timeout=float(values['handshake_timeout']),
        command_timeout=float(values['command_timeout']),
        state_timeout=float(values['state_timeout']),
        stamp_tolerance=float(values['stamp_tolerance']),
        reconnect_period=float(values['reconnect_period']),
        lockstep_poll=float(values['lockstep_poll']),
        max_command_latency=float(values['max_command_latency']),
        max_state_lag=float(values['max_state_lag']))


SERIAL_BRIDGE_SPEC: NodeSpec[SerialBridgeConfig] = NodeSpec(
    node='anat_serial_bridge',
    title='The microcontroller link (anat_serial_bridge).',
    params=(
        *MODEL_PARAMS,
        ParamSpec('port', '/dev/ttyUSB0', 'serial device or pyserial URL (the emulator prints '
                  'its pty)', read_only=True),
        ParamSpec('baud_rate', 1000000, 'UART rate [bit/s]', 1200, 12000000, read_only=True),
        ParamSpec('read_timeout', 0.002, 'longest wait of one serial read [s]', 1e-4, 1.0,
                  read_only=True),
        ParamSpec('calibration_file', '', "YAML of joints: [{name, direction, offset, "
                  "counts_per_unit, torque_per_amp}]; '' = the model's joints in order, the "
                  "emulator's drives", read_only=True),
        ParamSpec('mode', 'realtime', "'realtime' (states stamped on arrival) or 'lockstep' "
                  "(the MCU's tick is the time: publishes /clock)", read_only=True),
        ParamSpec('autostart', True, 'configure and activate on start (retrying until the '
                  'port answers); false: wait for the lifecycle transitions', read_only=True),
        ParamSpec('handshake_timeout', 1.0, 'wait for IDENT after HELLO [s]', 0.01, 60.0,
                  read_only=True),
        ParamSpec('command_timeout', 0.05, 'send the safe output (torque disabled: the drive '
                  "holds) when the newest effort_command arrived longer ago [s], on this "
                  "node's clock", 1e-3, 10.0, read_only=True),
        ParamSpec('state_timeout', 0.05, 'report the link silent when no STATE frame came for '
                  'this long [s]', 1e-3, 10.0, read_only=True),
        ParamSpec('stamp_tolerance', 0.5, 'realtime: refuse an effort_command stamped further '
                  'than this from its arrival [s]', 1e-4, 3600.0, read_only=True),
        ParamSpec('max_command_latency', 0.02, 'realtime: refuse an effort_command answering '
                  'a joint_states this node published longer ago than this [s] (computed '
                  'from where the robot was)', 1e-4, 10.0, read_only=True),
        ParamSpec('max_state_lag', 0.01, 'realtime: a STATE frame that waited in the port '
                  "buffer longer than this [s] (its MCU tick's lag behind its arrival above "
                  'the floor of the last 2 s) is counted as stale_states and not published: '
                  'its answer would come too late for max_command_latency', 1e-4, 10.0,
                  read_only=True),
        ParamSpec('reconnect_period', 0.5, 'retry a lost or absent port this often [s]', 0.01,
                  60.0, read_only=True),
        ParamSpec('lockstep_poll', 0.05, 'lockstep: publish the last joint_states again, '
                  'and keep the link alive, after this long without a command [s, wall]',
                  1e-3, 10.0, read_only=True),
    ),
    build=serial_bridge_config,
)
