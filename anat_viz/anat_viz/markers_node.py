"""ROS 2 node: the planned path and the measured tool trace as RViz markers.

``anat_markers`` subscribes to ``workspace_path`` (the planned tool path, latched) and
``tool_position`` (the measured tool point of each tick) and publishes
``workspace_markers`` (visualization_msgs/MarkerArray; reliable, transient local,
depth 1, so a viewer started later gets the newest), in the path's frame (base_link):

- ``planned_path``: a LINE_STRIP through the path's poses (the corners among them);
- ``tool_trace``: a LINE_STRIP through the measured tool points of the last
  ``trace_duration`` s of stamps, ``trace_period`` apart;
- ``tool``: a SPHERE at the newest measured tool point.

At most ``publish_rate`` messages a second of the steady clock, only when something
changed. A tool point that is not finite is skipped.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration as DurationMsg
from geometry_msgs.msg import Point, PointStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from anat_ros_util.node_main import run_node
from anat_ros_util.node_params import NodeParameters
from anat_ros_util.qos import LATCHED_QOS, RECORD_QOS
from anat_viz.markers_params import MARKERS_SPEC, MarkersConfig
from anat_viz.state_publisher_node import header_stamp_ns
from anat_viz.trace import ToolTrace

#: Marker namespaces, one marker (id 0) each.
PLANNED, TRACE, TOOL = 'planned_path', 'tool_trace', 'tool'
#: Colours (r, g, b, a): the plan grey, the trace blue, the tool orange.
COLOURS = {PLANNED: (0.6, 0.6, 0.6, 1.0), TRACE: (0.1, 0.4, 0.9, 1.0),
           TOOL: (1.0, 0.5, 0.0, 1.0)}


class MarkersNode(Node):
    """workspace_path + tool_position -> workspace_markers."""

    def __init__(self) -> None:
        """Parameters -> config -> trace -> publisher, subscriptions -> timer."""
        super().__init__('anat_markers')
        self.params = NodeParameters(self, MARKERS_SPEC)
        self.config: MarkersConfig = self.params.config
        self.trace = ToolTrace(self.config.trace_duration_ns, self.config.trace_period_ns)
        self.path: Path | None = None
        self.frame_id = 'base_link'
        self.changed = False
        self.pub = self.create_publisher(MarkerArray, 'workspace_markers', LATCHED_QOS)
        self.create_subscription(Path, 'workspace_path', self._on_path, LATCHED_QOS)
        # Raw: a point is deserialized only when the trace takes it (by its stamp, read
        # from its bytes), so the 1 kHz stream costs this process little.
        self.create_subscription(PointStamped, 'tool_position', self._on_raw_tool, RECORD_QOS,
                                 raw=True)
        self.params.on_change(self._apply)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.config.publish_rate, self._publish, clock=self.steady)

    def _apply(self, config: MarkersConfig) -> None:
        self.config = config
        self.trace.duration_ns = config.trace_duration_ns
        self.trace.period_ns = config.trace_period_ns
        self.changed = True

    def _on_path(self, msg: Path) -> None:
        self.path = msg
        self.frame_id = msg.header.frame_id or self.frame_id
        self.changed = True

    def _on_raw_tool(self, data: bytes) -> None:
        stamp_ns = header_stamp_ns(data)
        if stamp_ns is None or not self.trace.wants(stamp_ns):
            return
        try:
            msg = deserialize_message(data, PointStamped)
        except Exception:  # noqa: BLE001 - bytes from the network: any failure
            self.get_logger().warning('a tool_position that does not deserialize: skipped',
                                      throttle_duration_sec=1.0)
            return
        self._on_tool(msg)

    def _on_tool(self, msg: PointStamped) -> None:
        p = msg.point
        if self.trace.add(Time.from_msg(msg.header.stamp).nanoseconds, (p.x, p.y, p.z)):
            self.changed = True

    def _marker(self, ns: str, kind: int) -> Marker:
        # Stamp 0: a viewer draws it with the newest transform of its frame.
        marker = Marker(ns=ns, id=0, type=kind, action=Marker.ADD,
                        frame_locked=False, lifetime=DurationMsg())
        marker.header.frame_id = self.frame_id
        marker.pose.orientation.w = 1.0
        r, g, b, a = COLOURS[ns]
        marker.color = ColorRGBA(r=r, g=g, b=b, a=a)
        width = self.config.tool_diameter if ns == TOOL else self.config.line_width
        marker.scale.x = marker.scale.y = marker.scale.z = width
        return marker

    def markers(self) -> MarkerArray:
        """The three markers as they stand (the path's and the trace's may be empty)."""
        planned = self._marker(PLANNED, Marker.LINE_STRIP)
        if self.path is not None:
            planned.points = [Point(x=p.pose.position.x, y=p.pose.position.y,
                                    z=p.pose.position.z) for p in self.path.poses]
        trace = self._marker(TRACE, Marker.LINE_STRIP)
        trace.points = [Point(x=x, y=y, z=z) for x, y, z in self.trace.points()]
        tool = self._marker(TOOL, Marker.SPHERE)
        newest = self.trace.newest
        if newest is None:
            tool.action = Marker.DELETE
        else:
            tool.pose.position = Point(x=newest[0], y=newest[1], z=newest[2])
        return MarkerArray(markers=[planned, trace, tool])

    def _publish(self) -> None:
        if self.changed:
            self.changed = False
            self.pub.publish(self.markers())


def main(args: list[str] | None = None) -> int:
    """Entry point of ``anat_markers``."""
    return run_node('anat_markers', MarkersNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
