"""Parameters of the mock plant node (``anat_mock_plant``), declared once; pure (no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from anat_description.errors import ConfigError
from anat_description.hold import HoldConfig
from anat_description.model import AnatModel
from anat_description.validation import finite_array, require_periods, require_positive
from anat_hw_bridge.command_loss import check_reaction
from anat_hw_bridge.plant import PlantConfig
from anat_ros_util.model_params import MODEL_PARAMS, hold_from_values, hold_params
from anat_ros_util.params import NodeSpec, ParamSpec

#: realtime: integrates on the wall clock; lockstep: owns the time, publishes /clock.
MODES = ('realtime', 'lockstep')


@dataclass(frozen=True)
class MockPlantConfig:
    """The node's validated settings; ``plant`` is the physics core's own config."""

    rate: float  # [Hz]
    mode: str
    command_timeout: float  # [s]
    lockstep_timeout: float  # [s, wall]
    plant: PlantConfig
    initial_positions: tuple[float, ...] | None  # [m, rad] per active joint; None = mid
    seed: int
    on_command_loss: str = 'hold'  # the drive's reaction: see anat_hw_bridge.command_loss
    hold: HoldConfig = HoldConfig()
    stamp_tolerance: float = 0.5  # [s] largest |command stamp - arrival| accepted
    max_command_latency: float = 0.02  # [s] an answer to an older state is refused

    def __post_init__(self) -> None:
        """Check the fields, and the watchdog's against the period; raise ConfigError."""
        require_positive('rate', self.rate)
        if self.mode not in MODES:
            raise ConfigError(f'mode = {self.mode!r} must be one of {list(MODES)}')
        require_periods('command_timeout', self.command_timeout, 1.0 / self.rate,
                        'a command answers the previous state, and a shorter timeout '
                        'would engage on_command_loss on every tick')
        require_positive('stamp_tolerance', self.stamp_tolerance)
        require_periods('max_command_latency', self.max_command_latency, 1.0 / self.rate)
        require_positive('lockstep_timeout', self.lockstep_timeout)
        check_reaction(self.on_command_loss)

    @property
    def period_ns(self) -> int:
        """The step [ns]."""
        return int(round(1e9 / self.rate))

    def start_state(self, anat: AnatModel) -> np.ndarray:
        """q at the start [m, rad]: ``initial_positions`` checked against the limits."""
        if self.initial_positions is None:
            return anat.neutral()
        q0 = finite_array('initial_positions', self.initial_positions, anat.nq)
        low, high = anat.model.lowerPositionLimit, anat.model.upperPositionLimit
        if np.any(q0 < low) or np.any(q0 > high):
            raise ConfigError(f'initial_positions = {q0.tolist()} must lie within the joint '
                              f'limits {low.tolist()} .. {high.tolist()}')
        return q0


def mock_plant_config(values: Mapping[str, Any]) -> MockPlantConfig:
    """Build the validated config from every parameter's value."""
    resolution = [float(r) for r in values['encoder_resolution']]
    initial = [float(q) for q in values['initial_positions']]
    plant = PlantConfig(
        max_step=float(values['max_step']), mass_scale=float(values['mass_scale']),
        friction_scale=float(values['friction_scale']),
        encoder_resolution=None if resolution == [0.0] else tuple(resolution),
        position_noise=float(values['position_noise']),
        velocity_noise=float(values['velocity_noise']),
        command_delay=int(values['command_delay']))
    return MockPlantConfig(rate=float(values['rate']), mode=str(values['mode']),
                           command_timeout=float(values['command_timeout']),
                           lockstep_timeout=float(values['lockstep_timeout']), plant=plant,
                           initial_positions=None if initial == [0.0] else tuple(initial),
                           seed=int(values['seed']),
                           on_command_loss=str(values['on_command_loss']),
                           hold=hold_from_values(values),
                           stamp_tolerance=float(values['stamp_tolerance']),
                           max_command_latency=float(values['max_command_latency']))


MOCK_PLANT_SPEC: NodeSpec[MockPlantConfig] = NodeSpec(
    node='anat_mock_plant',
    title='The simulated ANAT (anat_mock_plant).',
    params=(
        *MODEL_PARAMS,
        ParamSpec('rate', 1000.0, 'simulation and joint_states rate [Hz]', 1.0, 10000.0,
                  read_only=True),
        ParamSpec('mode', 'realtime',
                  "'realtime' (wall clock) or 'lockstep' (publishes /clock)", read_only=True),
        ParamSpec('initial_positions', [0.0], 'start configuration per active joint [m, rad]; '
                  '[0.0] = mid-range', read_only=True),
        ParamSpec('mass_scale', 1.0, 'plant masses/inertias vs the model', 0.01, 100.0,
                  read_only=True),
        ParamSpec('friction_scale', 1.0, 'plant friction vs the model', 0.0, 100.0,
                  read_only=True),
        ParamSpec('max_step', 0.0005, 'longest RK4 sub-step [s]', 1e-6, 0.01, read_only=True),
        ParamSpec('encoder_resolution', [0.0], 'per active joint [m or rad per count]; '
                  '[0.0] = ideal', read_only=True),
        ParamSpec('position_noise', 0.0, 'position noise std [m or rad]', 0.0, 1.0,
                  read_only=True),
        ParamSpec('velocity_noise', 0.0, 'velocity noise std [m/s or rad/s]', 0.0, 10.0,
                  read_only=True),
        ParamSpec('seed', 0, 'seed of the measurement noise', 0, 2**31 - 1, read_only=True),
        ParamSpec('command_delay', 0, 'extra transport delay: a command acts this many '
                  'periods after the one it answers (0: the next period)', 0, 100,
                  read_only=True),
        ParamSpec('command_timeout', 0.1, 'realtime: engage on_command_loss when the newest '
                  "command arrived longer ago [s], on this node's clock; at least two "
                  'periods', 1e-4, 10.0, read_only=True),
        ParamSpec('stamp_tolerance', 0.5, 'realtime: refuse a command whose stamp is further '
                  'than this from its arrival [s]', 1e-4, 3600.0, read_only=True),
        ParamSpec('max_command_latency', 0.02, 'realtime: refuse a command answering a state '
                  "this node sent longer ago than this [s] (the loop's delay, on this "
                  "node's clock: a stall's answers; a loop delayed by about 20 ms leaves the "
                  "paper's joint-1 gains no phase margin); "
                  'at least two periods', 1e-4, 10.0, read_only=True),
        ParamSpec('on_command_loss', 'hold', "realtime: the drive's reaction while no fresh "
                  "command arrives: 'hold' (PD at the last measured position + gravity), "
                  "'brake' (ideal brake: the state frozen) or 'zero' (zero torque: joint 1 "
                  'falls)', read_only=True),
        *hold_params("the 'hold' reaction's"),
        ParamSpec('lockstep_timeout', 2.0, 'lockstep: report a wait for a command longer '
                  'than this [s, wall]', 0.01, 3600.0, read_only=True),
    ),
    build=mock_plant_config,
)
