"""/diagnostics for the ANAT nodes: one status per node and reporting window."""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher

from anat_ros_util.loop_monitor import LoopReport
from anat_ros_util.qos import DIAGNOSTICS_QOS
from anat_ros_util.stamps import steady_ns
from anat_ros_util.throttle import SOON_NS, SoonReport

#: The levels, by their names in diagnostic_msgs.
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def loop_status(name: str, hardware_id: str, report: LoopReport, level: bytes,
                message: str, extra: dict[str, str]) -> DiagnosticStatus:
    """A DiagnosticStatus for one loop window plus node-specific key/values."""
    values = {
        'loop_rate_hz': f'{report.rate_hz:.1f}',
        'period_mean_ms': f'{report.period_mean_s * 1e3:.3f}',
        'period_jitter_ms': f'{report.period_std_s * 1e3:.3f}',
        'period_max_ms': f'{report.period_max_s * 1e3:.3f}',
        'overruns': str(report.overruns),
        **extra,
    }
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


class DiagnosticsPublisher:
    """Publishes a node's loop window and key/values on /diagnostics, stamped now.

    ``diagnose``: the node's report (it calls :meth:`publish`); with it, :meth:`soon`
    reports an event at once, at most every SOON_NS, and one held back at the end of
    that period (a steady timer looks every SOON_NS).
    """

    def __init__(self, node: Node, hardware_id: str = 'anat',
                 diagnose: Callable[[], None] | None = None) -> None:
        """Create the /diagnostics publisher of ``node``."""
        self.node = node
        self.hardware_id = hardware_id
        self.publisher: Publisher = node.create_publisher(DiagnosticArray, '/diagnostics',
                                                          DIAGNOSTICS_QOS)
        self.diagnose = diagnose
        self.soon_report = SoonReport()
        if diagnose is not None:
            node.create_timer(SOON_NS * 1e-9, self._held_back,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    def soon(self, now_ns: int | None = None) -> None:
        """Report now: an input was refused, or the node's state changed (SOON_NS apart)."""
        if self.diagnose is not None and self.soon_report.event(
                steady_ns() if now_ns is None else now_ns):
            self.diagnose()

    def _held_back(self) -> None:
        if self.diagnose is not None and self.soon_report.due(steady_ns()):
            self.diagnose()

    def publish(self, report: LoopReport, level: bytes, message: str,
                extra: dict[str, str]) -> None:
        """One DiagnosticArray with this node's status."""
        status = loop_status(self.node.get_fully_qualified_name(), self.hardware_id, report,
                             level, message, extra)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)
        self.soon_report.reported()

