"""Tracking metrics of a run, as printed and as written to ``metrics.json``."""

from __future__ import annotations

import bisect
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from anat_description.errors import AnatError
from anat_description.model import AnatModel
from anat_ros_util.stamps import stamp_ns

#: The paper's hardware result: joint tracking errors under this bound (Section IV).
PAPER_MAX_JOINT_ERROR = 0.075  # [rad]


@dataclass(frozen=True)
class Metrics:
    """Summary of one run; joint errors in [rad] (joint 1: [m]), workspace errors in [m].

    The plain keys are measured, what a real robot shows: the reference against the
    measured state (encoders, noise). In simulation the ``*_true_*`` keys compare the
    reference with the true state of the plant.
    """

    joints: list[str]
    max_abs_joint_error_rad: list[float]
    rms_joint_error_rad: list[float]
    max_workspace_error_m: float
    rms_workspace_error_m: float
    laps: int
    mode: str
    controller: str
    control_rate_hz: float
    duration_s: float
    max_abs_joint_error_true_rad: list[float]
    rms_joint_error_true_rad: list[float]
    max_workspace_error_true_m: float
    rms_workspace_error_true_m: float

    def to_dict(self) -> dict[str, object]:
        """Return the JSON-ready dictionary (the keys are a public interface)."""
        return asdict(self)


class _Peak:
    """Running max |e| and RMS of one error stream (per joint, or a scalar)."""

    def __init__(self, width: int) -> None:
        self.count = 0
        self.max = np.zeros(width)
        self.sum_sq = np.zeros(width)

    def add(self, error: np.ndarray | float) -> None:
        self.count += 1
        self.max = np.maximum(self.max, np.abs(error))
        self.sum_sq += np.square(error)

    def maxima(self) -> list[float]:
        return [float(e) for e in self.max]

    def rms(self) -> list[float]:
        return [float(e) for e in np.sqrt(self.sum_sq / max(self.count, 1))]


class ErrorAccumulator:
    """Accumulate joint errors q_d - q and workspace errors |x_d - x|, sample by sample.

    Four streams, each with its own samples and count: measured and true joint errors,
    measured and true workspace errors (the workspace error is taken at the time of
    each tool position measurement).
    """

    def __init__(self, joints: list[str] | tuple[str, ...]) -> None:
        """Start empty for the named joints."""
        self.joints = list(joints)
        n = len(self.joints)
        self.joint, self.true_joint = _Peak(n), _Peak(n)
        self.workspace, self.true_workspace = _Peak(1), _Peak(1)

    def add_joint(self, joint_error: np.ndarray) -> None:
        """Add one measured joint error sample q_d - q [m, rad], joint 1 first."""
        self.joint.add(joint_error)

    def add_true_joint(self, true_error: np.ndarray) -> None:
        """Add one true joint error sample q_d - q_true [m, rad]."""
        self.true_joint.add(true_error)

    def add_workspace(self, workspace_error: float) -> None:
        """Add one measured workspace error sample |x_d - f(q)| [m]."""
        self.workspace.add(float(workspace_error))

    def add_true_workspace(self, true_error: float) -> None:
        """Add one true workspace error sample |x_d - f(q_true)| [m]."""
        self.true_workspace.add(float(true_error))

    def metrics(self, *, laps: int, mode: str, controller: str, control_rate_hz: float,
                duration_s: float) -> Metrics:
        """Return the :class:`Metrics` of what was added."""
        return Metrics(
            joints=self.joints,
            max_abs_joint_error_rad=self.joint.maxima(),
            rms_joint_error_rad=self.joint.rms(),
            max_workspace_error_m=self.workspace.maxima()[0],
            rms_workspace_error_m=self.workspace.rms()[0],
            laps=laps, mode=mode, controller=controller,
            control_rate_hz=control_rate_hz, duration_s=duration_s,
            max_abs_joint_error_true_rad=self.true_joint.maxima(),
            rms_joint_error_true_rad=self.true_joint.rms(),
            max_workspace_error_true_m=self.true_workspace.maxima()[0],
            rms_workspace_error_true_m=self.true_workspace.rms()[0],
        )


def format_table(metrics: Metrics, true_state: bool = True) -> str:
    """Return the per-joint error table next to the paper's bound, as plain text.

    With ``true_state`` (the run recorded it), a last line gives the true-state maxima
    when they differ from the measured ones (sensor effects in simulation).
    """
    lines = [
        f'{metrics.controller} control, {metrics.laps} lap(s), {metrics.mode}, '
        f'{metrics.control_rate_hz:g} Hz, {metrics.duration_s:.2f} s',
        f'{"joint":<10}{"max |e|":>14}{"rms e":>14}{"paper bound":>14}{"within":>8}',
    ]
    for i, name in enumerate(metrics.joints):
        unit = 'm' if i == 0 else 'rad'
        worst = metrics.max_abs_joint_error_rad[i]
        lines.append(
            f'{name:<10}{worst:>10.3e} {unit:<3}{metrics.rms_joint_error_rad[i]:>10.3e} '
            f'{unit:<3}{PAPER_MAX_JOINT_ERROR:>10.3f} rad'
            f'{"yes" if worst < PAPER_MAX_JOINT_ERROR else "NO":>8}')
    lines.append(f'workspace error: max {metrics.max_workspace_error_m * 1e3:.4f} mm, '
                 f'rms {metrics.rms_workspace_error_m * 1e3:.4f} mm')
    if true_state and (metrics.max_abs_joint_error_true_rad != metrics.max_abs_joint_error_rad
                       or metrics.max_workspace_error_true_m != metrics.max_workspace_error_m):
        joints = ', '.join(f'{e:.3e}' for e in metrics.max_abs_joint_error_true_rad)
        lines.append(f'true state: max |e| {joints}; workspace max '
                     f'{metrics.max_workspace_error_true_m * 1e3:.4f} mm')
    return '\n'.join(lines)


class Series:
    """Samples of a vector signal by stamp [ns], interpolated linearly between them."""

    def __init__(self) -> None:
        """Start empty."""
        self.times: list[int] = []
        self.values: dict[int, np.ndarray] = {}

    def add(self, t_ns: int, value: np.ndarray) -> None:
        """Add (or replace) the sample at ``t_ns``."""
        if t_ns not in self.values:
            if self.times and t_ns < self.times[-1]:
                bisect.insort(self.times, t_ns)
            else:
                self.times.append(t_ns)
        self.values[t_ns] = value

    def at(self, t_ns: int) -> np.ndarray | None:
        """The signal at ``t_ns``, or None outside the samples."""
        times = self.times
        i = bisect.bisect_left(times, t_ns)
        if i < len(times) and times[i] == t_ns:
            return self.values[t_ns]
        if i == 0 or i == len(times):
            return None
        t0, t1 = times[i - 1], times[i]
        w = (t_ns - t0) / (t1 - t0)
        return self.values[t0] + w * (self.values[t1] - self.values[t0])


class RunRecords:
    """What a run's topics said, by stamp [ns]; the metrics of its motion.

    Filled from the live topics by ``anat_experiment`` and from a bag by ``anat_report``,
    so both compute the same numbers: the controller's tracking error (q_d - q against
    the plan, measured), the measured tool position, the plant's true q (simulation),
    the desired workspace and joint references, and the motion's span (workspace_path).
    """

    def __init__(self, anat: AnatModel) -> None:
        """Empty records of the robot ``anat``."""
        self.anat = anat
        self.fk_data = anat.model.createData()
        self.errors: dict[int, np.ndarray] = {}  # stamp ns -> q_d - q (measured)
        self.tool: dict[int, np.ndarray] = {}  # stamp ns -> measured tool position [m]
        self.true_q: dict[int, np.ndarray] = {}  # stamp ns -> the plant's true q
        self.desired_x = Series()
        self.desired_q = Series()
        self.t_begin: int | None = None
        self.t_end: int | None = None

    # One conversion of each topic's message into the records, for rclpy's messages
    # (live) and rosbags' (a bag) alike: both have the ROS field names. Each returns the
    # message's stamp [ns].
    def add_error(self, msg: Any) -> int:
        """anat_controller/tracking_error (JointState): q_d - q by stamp."""
        t = stamp_ns(msg.header.stamp)
        self.errors[t] = np.asarray(msg.position, dtype=float)
        return t

    def add_tool(self, msg: Any) -> int:
        """tool_position (PointStamped)."""
        t, p = stamp_ns(msg.header.stamp), msg.point
        self.tool[t] = np.array([p.x, p.y, p.z])
        return t

    def joint_state(self, msg: Any) -> tuple[int, np.ndarray]:
        """A JointState's stamp and positions in the model's joint order."""
        return stamp_ns(msg.header.stamp), self.anat.reorder(
            list(msg.name), np.asarray(msg.position, dtype=float))

    def add_true(self, msg: Any) -> int:
        """anat_mock_plant/true_joint_states (JointState)."""
        t, q = self.joint_state(msg)
        self.true_q[t] = q
        return t

    def add_workspace_reference(self, msg: Any) -> None:
        """workspace_reference (MultiDOFJointTrajectory): x_d by time."""
        base = stamp_ns(msg.header.stamp)
        for point in msg.points:
            p = point.transforms[0].translation
            self.desired_x.add(base + stamp_ns(point.time_from_start),
                               np.array([p.x, p.y, p.z]))

    def add_joint_reference(self, msg: Any) -> None:
        """joint_reference (JointTrajectory): q_d by time, in the model's joint order."""
        base = stamp_ns(msg.header.stamp)
        names = list(msg.joint_names)
        for point in msg.points:
            self.desired_q.add(base + stamp_ns(point.time_from_start),
                               self.anat.reorder(names, np.asarray(point.positions, float)))

    def add_path(self, msg: Any) -> None:
        """workspace_path (Path): the motion's span, its first and last pose stamps."""
        if len(msg.poses):
            self.t_begin = stamp_ns(msg.header.stamp)
            self.t_end = stamp_ns(msg.poses[-1].header.stamp)

    def motion(self, t_ns: int) -> bool:
        """Whether ``t_ns`` lies within the planned motion."""
        return (self.t_begin is not None and self.t_end is not None
                and self.t_begin <= t_ns <= self.t_end)

    def metrics(self, joints: list[str] | tuple[str, ...], *, laps: int, mode: str,
                controller: str, rate: float) -> tuple[Metrics, dict[str, Any]]:
        """Summarise the samples within [begin, end] of the planned motion.

        AnatError when there is no timeline (no workspace_path) or when not one tracking
        error of the motion was recorded: a run whose controller never tracked has no
        tracking figures, not perfect ones.
        """
        if self.t_begin is None or self.t_end is None:
            raise AnatError('no workspace_path was received: the run has no timeline')
        begin, end = self.t_begin, self.t_end
        accumulator = ErrorAccumulator(joints)
        ticks = sorted(t for t in self.errors if begin <= t <= end)
        if not ticks:
            raise AnatError('no tracking error of the motion was recorded (the controller '
                            'never tracked the reference): the run has no figures')
        for t in ticks:
            accumulator.add_joint(self.errors[t])
        samples = sorted(t for t in self.tool if begin <= t <= end)
        unmatched = 0
        for t in samples:
            x_d = self.desired_x.at(t)
            if x_d is None:
                unmatched += 1
                continue
            accumulator.add_workspace(float(np.linalg.norm(x_d - self.tool[t])))
        true_samples = 0
        for t in sorted(t for t in self.true_q if begin <= t <= end):
            q_d, x_d = self.desired_q.at(t), self.desired_x.at(t)
            if q_d is None or x_d is None:
                continue
            true_samples += 1
            q = self.true_q[t]
            accumulator.add_true_joint(q_d - q)
            accumulator.add_true_workspace(float(np.linalg.norm(
                x_d - self.anat.tool_position(self.fk_data, q))))
        duration = (end - begin) * 1e-9
        expected = int(round(duration * rate)) + 1
        metrics = accumulator.metrics(laps=laps, mode=mode, controller=controller,
                                      control_rate_hz=rate, duration_s=duration)
        extra = {'ticks': len(ticks), 'expected_ticks': expected,
                 'tool_samples': len(samples) - unmatched, 'true_samples': true_samples,
                 'reference_points': len(self.desired_q.times)}
        return metrics, extra
