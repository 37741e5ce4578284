"""ROS 2 conventions shared by the ANAT nodes: QoS, time stamps, parameters, main().

This is the thin-node toolbox; the math lives in the rclpy-free core modules.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from anat_description.errors import AnatError
from anat_description.loop_monitor import LoopReport
from anat_description.model import AnatModel, load_model_from_parameters

# QoS, one named decision per kind of topic. All are RELIABLE so that a default
# `ros2 topic echo` and `ros2 bag record` see them, and lockstep runs lose nothing.


def reliable_qos(depth: int, *, latched: bool = False) -> QoSProfile:
    """A RELIABLE keep-last profile; ``latched`` keeps the history for late joiners."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


#: High-rate state and commands (joint_states, effort_command): only the newest sample
#: matters to the loop; a short queue rides over scheduling hiccups.
STATE_QOS = reliable_qos(10)
#: Reference streams (workspace_reference, joint_reference): batches of future points,
#: kept for late joiners (TRANSIENT_LOCAL, the last 100 batches): a receiver that starts
#: after the sender still gets the points it needs, in order. Receivers drop repeats.
REFERENCE_QOS = reliable_qos(100, latched=True)
#: Per-tick records for recorders and the experiment (tracking_error, tool_position):
#: a deep queue, so that a recorder that falls behind for a while loses nothing.
RECORD_QOS = reliable_qos(1000)
#: Latched data (workspace_path): late joiners such as RViz still get the last message.
LATCHED_QOS = reliable_qos(1, latched=True)
#: /diagnostics, as diagnostic_aggregator expects.
DIAGNOSTICS_QOS = reliable_qos(10)


def stamp_to_ns(stamp: Time) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def ns_to_duration(ns: int) -> Duration:
    """Integer nanoseconds (>= 0) -> builtin_interfaces/Duration."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_ns(duration: Duration) -> int:
    """builtin_interfaces/Duration -> integer nanoseconds."""
    return int(duration.sec) * 1_000_000_000 + int(duration.nanosec)


def describe(description: str, *, low: float | None = None, high: float | None = None,
             integer: bool = False, read_only: bool = False) -> ParameterDescriptor:
    """A ParameterDescriptor with a description and, if given, a closed range."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None and high is not None:
        if integer:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                                  to_value=float(high),
                                                                  step=0.0)]
    return descriptor


#: The robot-model parameters every node declares (all read-only).
MODEL_SPECS: dict[str, tuple[Any, ParameterDescriptor]] = {
    'urdf_path': ('', describe("robot model; '' = the URDF shipped in anat_description",
                               read_only=True)),
    'locked_joints': (['joint6', 'joint7'], describe('joints held fixed', read_only=True)),
    'locked_positions': ([0.0, 0.0], describe('their values [rad or m]', read_only=True)),
}


def model_from_parameters(values: dict[str, Any]) -> AnatModel:
    """Load the robot model that the MODEL_SPECS values describe."""
    return load_model_from_parameters(values['urdf_path'], values['locked_joints'],
                                      values['locked_positions'])


def declare_parameters(node: Node, specs: dict[str, tuple[Any, ParameterDescriptor]]
                       ) -> dict[str, Any]:
    """Declare every ``name: (default, descriptor)`` and return the current values."""
    for name, (default, descriptor) in specs.items():
        node.declare_parameter(name, default, descriptor)
    return {name: node.get_parameter(name).value for name in specs}


def refuse_invalid(node: Node, names: Sequence[str], build: Callable[[dict[str, Any]], Any],
                   apply: Callable[[Any], None]) -> None:
    """Validate live parameter sets by building the config; refuse with its message.

    ``build(values)`` gets the current values of ``names`` updated by the set and must
    raise AnatError if they are invalid; on success ``apply`` gets the new config.
    """

    def callback(params: Sequence[Parameter]) -> SetParametersResult:
        values = {name: node.get_parameter(name).value for name in names}
        values.update({p.name: p.value for p in params})
        try:
            config = build(values)
        except AnatError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        apply(config)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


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


def diagnostics_array(stamp: Time, status: DiagnosticStatus) -> DiagnosticArray:
    """Wrap one status in the /diagnostics message."""
    return DiagnosticArray(header=Header(stamp=stamp), status=[status])


def publish_status(node: Node, publisher: Any, report: LoopReport, level: bytes,
                   message: str, extra: dict[str, str]) -> None:
    """Publish the node's loop window and key/values on /diagnostics, stamped now."""
    status = loop_status(node.get_fully_qualified_name(), 'anat', report, level, message,
                         extra)
    publisher.publish(diagnostics_array(node.get_clock().now().to_msg(), status))


def run_node(name: str, factory: Callable[[], Node], args: Sequence[str] | None = None
             ) -> int:
    """The Jazzy main(): init, build, spin, clean up; 2 if the configuration is refused.

    ``name`` labels the fatal message of a refused configuration.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down in the middle of taking a message; that is
        # a shutdown, not a fault. Anything else is.
        if rclpy.ok():
            raise
    except (AnatError, ParameterException) as exc:
        # A refused configuration at start-up: say why and exit non-zero.
        print(f'[FATAL] [{name}]: {exc}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
