"""Parameters of ``anat_state_publisher``, as ``robot_state_publisher`` (Jazzy) names them.

Pure: the spec gives the node its descriptors and validation, the shipped YAML and the
parameter table. The names, defaults and meanings are robot_state_publisher's, so that a
launch file can start either with the same parameters; ``robot_description`` '' means
the URDF shipped in anat_description (robot_state_publisher requires one).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anat_description.model import default_urdf_path
from anat_ros_util.params import NodeSpec, ParamSpec


@dataclass(frozen=True)
class StatePublisherConfig:
    """The node's validated settings."""

    robot_description: str  # the URDF text
    publish_frequency: float  # [Hz] the most /tf messages per second of state stamps
    ignore_timestamp: bool  # publish for every joint_states, whatever its stamp
    frame_prefix: str  # prepended to every frame name, as given ('robot1/')

    @property
    def publish_interval_ns(self) -> int:
        """[ns] the least spacing of the stamps /tf is sent for: whole milliseconds.

        As robot_state_publisher computes it: ``int(1000 / publish_frequency)`` ms.
        """
        return int(1000.0 / self.publish_frequency) * 1_000_000


def state_publisher_config(values: Mapping[str, Any]) -> StatePublisherConfig:
    """Build the validated config from every parameter's value."""
    description = str(values['robot_description'])
    if not description.strip():
        description = default_urdf_path().read_text(encoding='utf-8')
    return StatePublisherConfig(
        robot_description=description,
        publish_frequency=float(values['publish_frequency']),
        ignore_timestamp=bool(values['ignore_timestamp']),
        frame_prefix=str(values['frame_prefix']))


STATE_PUBLISHER_SPEC: NodeSpec[StatePublisherConfig] = NodeSpec(
    node='anat_state_publisher',
    title='The robot state publisher (anat_state_publisher): robot_description, /tf, '
          '/tf_static.',
    params=(
        ParamSpec('robot_description', '', "the URDF text; '' = the URDF shipped in "
                  'anat_description; a new one is published with its fixed transforms'),
        ParamSpec('publish_frequency', 20.0, 'the most /tf updates per second of '
                  'joint_states stamps [Hz]', 0.01, 1000.0),
        ParamSpec('ignore_timestamp', False, 'send /tf for every joint_states, whatever '
                  'its stamp'),
        ParamSpec('frame_prefix', '', "prepended to every frame name (e.g. 'robot1/')"),
    ),
    build=state_publisher_config,
)
