"""Tracking metrics of a run, as printed and as written to ``metrics.json``."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: The paper's hardware result: joint tracking errors under this bound (Section IV).
PAPER_MAX_JOINT_ERROR = 0.075  # [rad]


@dataclass(frozen=True)
class Metrics:
    """Summary of one run; joint errors in [rad] (joint 1: [m]), workspace errors in [m]."""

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

    def to_dict(self) -> dict[str, object]:
        """Return the JSON-ready dictionary (the keys are a public interface)."""
        return asdict(self)


class ErrorAccumulator:
    """Accumulate joint errors q_d - q and workspace errors |x_d - x|, sample by sample.

    The two streams may have different samples (the workspace error is taken at the
    time of each tool position measurement); each has its own count.
    """

    def __init__(self, joints: list[str] | tuple[str, ...]) -> None:
        """Start empty for the named joints."""
        self.joints = list(joints)
        n = len(self.joints)
        self.joint_count = 0
        self.max_joint = np.zeros(n)
        self.sum_sq_joint = np.zeros(n)
        self.workspace_count = 0
        self.max_workspace = 0.0
        self.sum_sq_workspace = 0.0

    def add(self, joint_error: np.ndarray, workspace_error: float) -> None:
        """Add one tick with both errors: ``joint_error`` [m, rad], ``workspace_error`` [m]."""
        self.add_joint(joint_error)
        self.add_workspace(workspace_error)

    def add_joint(self, joint_error: np.ndarray) -> None:
        """Add one joint error sample q_d - q [m, rad], joint 1 first."""
        self.joint_count += 1
        self.max_joint = np.maximum(self.max_joint, np.abs(joint_error))
        self.sum_sq_joint += joint_error * joint_error

    def add_workspace(self, workspace_error: float) -> None:
        """Add one workspace error sample |x_d - x| [m]."""
        self.workspace_count += 1
        self.max_workspace = max(self.max_workspace, float(workspace_error))
        self.sum_sq_workspace += float(workspace_error) ** 2

    def metrics(self, *, laps: int, mode: str, controller: str, control_rate_hz: float,
                duration_s: float) -> Metrics:
        """Return the :class:`Metrics` of what was added."""
        joints, workspace = max(self.joint_count, 1), max(self.workspace_count, 1)
        return Metrics(
            joints=self.joints,
            max_abs_joint_error_rad=[float(e) for e in self.max_joint],
            rms_joint_error_rad=[float(e) for e in np.sqrt(self.sum_sq_joint / joints)],
            max_workspace_error_m=self.max_workspace,
            rms_workspace_error_m=float(np.sqrt(self.sum_sq_workspace / workspace)),
            laps=laps, mode=mode, controller=controller,
            control_rate_hz=control_rate_hz, duration_s=duration_s,
        )


def format_table(metrics: Metrics) -> str:
    """Return the per-joint error table next to the paper's bound, as plain text."""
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
    return '\n'.join(lines)
