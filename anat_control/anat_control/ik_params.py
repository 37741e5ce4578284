"""Parameters of the IK node (``anat_ik``), declared once; pure (no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from anat_control.ik import IkConfig
from anat_description.errors import ConfigError
from anat_description.validation import require_positive
from anat_ros_util.model_params import MODEL_PARAMS
from anat_ros_util.params import NodeSpec, ParamSpec


@dataclass(frozen=True)
class IkNodeConfig:
    """The CLIK's settings and the longest integration step ``max_step`` [s]."""

    ik: IkConfig
    max_step: float

    def __post_init__(self) -> None:
        """Check the step; the IkConfig checks itself."""
        require_positive('max_step', self.max_step)

    def for_joints(self, n: int) -> IkNodeConfig:
        """Return self if the joint weights fit ``n`` active joints; raise otherwise."""
        weights = self.ik.joint_weights
        if weights is not None and len(weights) != n:
            raise ConfigError(f'joint_weights has {len(weights)} values, expected {n}')
        return self


def ik_config(values: Mapping[str, Any]) -> IkNodeConfig:
    """Build the validated config from every parameter's value."""
    weights = [float(w) for w in values['joint_weights']]
    return IkNodeConfig(IkConfig(
        kp=float(values['kp']), kd=float(values['kd']),
        null_damping=float(values['null_damping']),
        null_posture=float(values['null_posture']),
        sigma_threshold=float(values['sigma_threshold']),
        damping_max=float(values['damping_max']),
        joint_weights=None if weights == [0.0] else tuple(weights),
    ), float(values['max_step']))


_D = IkConfig()
IK_SPEC: NodeSpec[IkNodeConfig] = NodeSpec(
    node='anat_ik',
    title='The pseudo-inverse IK node (anat_ik), eq. (3).',
    params=(
        *MODEL_PARAMS,
        ParamSpec('kp', _D.kp, 'task position gain [1/s^2]', 1e-6, 1e6),
        ParamSpec('kd', _D.kd, 'task velocity gain [1/s]', 1e-6, 1e4),
        ParamSpec('null_damping', _D.null_damping, 'self-motion damping [1/s]', 0.0, 1e4),
        ParamSpec('null_posture', _D.null_posture, 'pull to the start posture [1/s^2]', 0.0,
                  1e4),
        ParamSpec('sigma_threshold', _D.sigma_threshold,
                  'DLS starts below this singular value [m]', 1e-9, 10.0),
        ParamSpec('damping_max', _D.damping_max, 'DLS damping at a singular value of 0 [m]',
                  1e-9, 10.0),
        ParamSpec('joint_weights', [0.0], 'W diagonal, one per active joint; [0.0] = none'),
        ParamSpec('max_step', 0.01, 'longest integration step [s]; longer gaps between '
                  'points are sub-stepped', 1e-5, 0.1),
    ),
    build=ik_config,
)
