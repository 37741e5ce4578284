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
class PlanCheckConfig:
    """The check before motion (:mod:`anat_control.plan_check`); units in the comments."""

    require_plan: bool = True  # integrate no stream without a checked workspace_plan
    headroom: float = 0.9  # planned velocity, acceleration, effort within this x limit
    position_margin: float = 0.02  # fraction of each range kept clear of the URDF limits
    task_tolerance: float = 1e-3  # [m] largest IK task error along the plan
    match_tolerance: float = 1e-3  # [m] largest stream point's distance from the plan
    acceleration_limits: tuple[float, ...] | None = None  # None: the model's assumed ones

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming field, value and rule."""
        if not 0.0 < self.headroom <= 1.0:
            raise ConfigError(f'plan_headroom = {self.headroom} must be in (0, 1]')
        if not 0.0 <= self.position_margin < 0.5:
            raise ConfigError(f'plan_position_margin = {self.position_margin} must be in '
                              '[0, 0.5)')
        require_positive('plan_task_tolerance', self.task_tolerance)
        require_positive('plan_match_tolerance', self.match_tolerance)


@dataclass(frozen=True)
class IkNodeConfig:
    """The CLIK's settings, the longest integration step ``max_step`` [s], the plan check."""

    ik: IkConfig
    max_step: float
    plan: PlanCheckConfig = PlanCheckConfig()

    def __post_init__(self) -> None:
        """Check the step; the IkConfig checks itself."""
        require_positive('max_step', self.max_step)

    def for_joints(self, n: int) -> IkNodeConfig:
        """Return self if the joint weights fit ``n`` active joints; raise otherwise."""
        weights = self.ik.joint_weights
        if weights is not None and len(weights) != n:
            raise ConfigError(f'joint_weights has {len(weights)} values, expected {n}')
        limits = self.plan.acceleration_limits
        if limits is not None and len(limits) != n:
            raise ConfigError(f'plan_acceleration_limits has {len(limits)} values, '
                              f'expected {n}')
        return self


def ik_config(values: Mapping[str, Any]) -> IkNodeConfig:
    """Build the validated config from every parameter's value."""
    weights = [float(w) for w in values['joint_weights']]
    accelerations = [float(a) for a in values['plan_acceleration_limits']]
    plan = PlanCheckConfig(
        require_plan=bool(values['require_plan']), headroom=float(values['plan_headroom']),
        position_margin=float(values['plan_position_margin']),
        task_tolerance=float(values['plan_task_tolerance']),
        match_tolerance=float(values['plan_match_tolerance']),
        acceleration_limits=None if accelerations == [0.0] else tuple(accelerations))
    return IkNodeConfig(IkConfig(
        kp=float(values['kp']), kd=float(values['kd']),
        null_damping=float(values['null_damping']),
        null_posture=float(values['null_posture']),
        sigma_threshold=float(values['sigma_threshold']),
        damping_max=float(values['damping_max']),
        joint_weights=None if weights == [0.0] else tuple(weights),
    ), float(values['max_step']), plan)


_D = IkConfig()
_P = PlanCheckConfig()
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
        ParamSpec('require_plan', _P.require_plan, 'integrate no workspace_reference before '
                  'a workspace_plan covering it was checked against the limits; false: a '
                  'stream without a plan runs unchecked (with a warning)', read_only=True),
        ParamSpec('plan_headroom', _P.headroom, "the plan's joint velocities, accelerations "
                  'and torques must stay within this fraction of their limits', 0.01, 1.0,
                  read_only=True),
        ParamSpec('plan_position_margin', _P.position_margin, "the plan's joint positions "
                  "must stay this fraction of each range inside the URDF limits", 0.0, 0.49,
                  read_only=True),
        ParamSpec('plan_task_tolerance', _P.task_tolerance, 'largest IK task error along the '
                  'plan [m]', 1e-9, 1.0, read_only=True),
        ParamSpec('plan_match_tolerance', _P.match_tolerance, 'a workspace_reference point '
                  'further than this from the checked plan stops the IK [m]', 1e-9, 1.0,
                  read_only=True),
        ParamSpec('plan_acceleration_limits', [0.0], 'joint acceleration limits of the plan '
                  'check [m/s^2, rad/s^2], one per active joint; [0.0] = the assumed ones of '
                  'anat_description (5 m/s^2 prismatic, 30 rad/s^2 revolute)', read_only=True),
    ),
    build=ik_config,
)
