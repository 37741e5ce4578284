"""Parameters of ``anat_markers``, declared once (pure: spec, YAML, parameter table)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anat_ros_util.params import NodeSpec, ParamSpec


@dataclass(frozen=True)
class MarkersConfig:
    """The node's validated settings."""

    publish_rate: float  # [Hz] MarkerArray messages per second (wall clock), when changed
    trace_duration: float  # [s] of tool_position stamps the trace keeps; 0: the whole run
    trace_period: float  # [s] the least spacing of the trace's points' stamps
    line_width: float  # [m]
    tool_diameter: float  # [m] of the sphere at the measured tool point

    @property
    def trace_duration_ns(self) -> int:
        """[ns] ``trace_duration``; 0 keeps every point."""
        return int(round(self.trace_duration * 1e9))

    @property
    def trace_period_ns(self) -> int:
        """[ns] ``trace_period``."""
        return int(round(self.trace_period * 1e9))


def markers_config(values: Mapping[str, Any]) -> MarkersConfig:
    """Build the validated config from every parameter's value."""
    return MarkersConfig(publish_rate=float(values['publish_rate']),
                         trace_duration=float(values['trace_duration']),
                         trace_period=float(values['trace_period']),
                         line_width=float(values['line_width']),
                         tool_diameter=float(values['tool_diameter']))


MARKERS_SPEC: NodeSpec[MarkersConfig] = NodeSpec(
    node='anat_markers',
    title='The planned path and the measured tool trace as markers (anat_markers).',
    params=(
        ParamSpec('publish_rate', 10.0, 'MarkerArray messages per second while something '
                  'changed [Hz]', 0.1, 100.0, read_only=True),
        ParamSpec('trace_duration', 10.0, 'the last seconds of tool_position stamps the '
                  'trace shows [s]; 0 = the whole run', 0.0, 86400.0),
        ParamSpec('trace_period', 0.01, 'the least spacing of the trace points stamps [s]',
                  0.0, 10.0),
        ParamSpec('line_width', 0.003, 'width of the path and the trace [m]', 1e-5, 1.0),
        ParamSpec('tool_diameter', 0.015, 'diameter of the sphere at the tool point [m]',
                  1e-5, 1.0),
    ),
    build=markers_config,
)
