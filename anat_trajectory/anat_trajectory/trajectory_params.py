"""Parameters of the rectangle trajectory node (``anat_rectangle_trajectory``), declared once.

Pure: the spec gives the node its descriptors and validation, the shipped YAML and the
parameter table; the experiment plans a run and the offline loop builds its rectangle with
the same :func:`trajectory_config`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anat_description.validation import require_positive
from anat_ros_util.model_params import MODEL_PARAMS
from anat_ros_util.params import NodeSpec, ParamSpec
from anat_trajectory.rectangle import RectangleConfig, rectangle_config


@dataclass(frozen=True)
class StreamConfig:
    """How the points are streamed: grid, lookahead and message rate."""

    start_delay: float  # [s] hold at the start corner before the motion
    rate: float  # [Hz] points per second
    lookahead: float  # [s] how far ahead of the clock points are published
    publish_rate: float  # [Hz] messages per second, wall clock
    plan_rate: float = 100.0  # [Hz] points per second of the whole plan (workspace_plan)

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        require_positive('start_delay', self.start_delay, allow_zero=True)
        require_positive('plan_rate', self.plan_rate)
        require_positive('rate', self.rate)
        require_positive('lookahead', self.lookahead, allow_zero=True)
        require_positive('publish_rate', self.publish_rate)

    @property
    def period_ns(self) -> int:
        """Spacing of the points [ns]."""
        return int(round(1e9 / self.rate))


@dataclass(frozen=True)
class TrajectoryNodeConfig:
    """The node's validated settings; the rectangle's motion starts at ``start_delay``."""

    rectangle: RectangleConfig
    stream: StreamConfig
    frame_id: str
    wait_for_subscribers: int
    check_reach: bool


def trajectory_config(values: Mapping[str, Any]) -> TrajectoryNodeConfig:
    """Build the validated config from every parameter's value."""
    stream = StreamConfig(start_delay=float(values['start_delay']), rate=float(values['rate']),
                          lookahead=float(values['lookahead']),
                          publish_rate=float(values['publish_rate']),
                          plan_rate=float(values['plan_rate']))
    return TrajectoryNodeConfig(
        rectangle=rectangle_config(values, t_start=stream.start_delay), stream=stream,
        frame_id=str(values['frame_id']),
        wait_for_subscribers=int(values['wait_for_subscribers']),
        check_reach=bool(values['check_reach']))


_D = RectangleConfig()
TRAJECTORY_SPEC: NodeSpec[TrajectoryNodeConfig] = NodeSpec(
    node='anat_rectangle_trajectory',
    title='The rectangle trajectory publisher (anat_rectangle_trajectory).',
    params=(
        *MODEL_PARAMS,
        ParamSpec('center', list(_D.center), 'rectangle center [m], base frame',
                  read_only=True),
        ParamSpec('u', list(_D.u), 'first in-plane direction (width)', read_only=True),
        ParamSpec('v', list(_D.v), 'second in-plane direction (height)', read_only=True),
        ParamSpec('width', _D.width, 'size along u [m]', 1e-4, 10.0, read_only=True),
        ParamSpec('height', _D.height, 'size along v [m]', 1e-4, 10.0, read_only=True),
        ParamSpec('lap_duration', _D.lap_duration, 'time of one lap [s]', 0.01, 3600.0,
                  read_only=True),
        ParamSpec('laps', _D.laps, 'number of laps', 1, 100000, read_only=True),
        ParamSpec('start_corner', _D.start_corner,
                  '0..3: (-u,-v), (+u,-v), (+u,+v), (-u,+v)', 0, 3, read_only=True),
        ParamSpec('start_delay', 1.0, 'hold at the start corner before moving [s]', 0.0,
                  3600.0, read_only=True),
        ParamSpec('rate', 1000.0, 'points per second of the reference stream [Hz]', 1.0,
                  10000.0, read_only=True),
        ParamSpec('lookahead', 0.5, 'how far ahead of the clock points are published [s]',
                  0.0, 10.0, read_only=True),
        ParamSpec('publish_rate', 100.0, 'messages per second (wall clock) [Hz]', 1.0,
                  1000.0, read_only=True),
        ParamSpec('plan_rate', 100.0, 'points per second of the whole motion published '
                  'latched on workspace_plan before it starts, for the check before motion '
                  '[Hz]', 1.0, 10000.0, read_only=True),
        ParamSpec('frame_id', 'base_link', 'frame of the points', read_only=True),
        ParamSpec('wait_for_subscribers', 1, 'start the timeline once this many subscribers '
                  'are matched on workspace_reference', 0, 100, read_only=True),
        ParamSpec('check_reach', True, 'refuse a rectangle the model cannot reach',
                  read_only=True),
    ),
    build=trajectory_config,
)
