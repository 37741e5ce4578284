"""Tracking metrics of a run, as printed and as written to ``metrics.json``."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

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
