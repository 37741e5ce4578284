"""Parameters of the controller node (``anat_controller``), declared once; pure (no rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from anat_control.controller_core import PipelineConfig
from anat_control.hierarchical import HierarchicalConfig
from anat_control.joint_trajectory import Tolerances
from anat_control.laws import LAWS
from anat_control.soft_limits import SoftLimitConfig
from anat_description.errors import ConfigError
from anat_description.hold import HoldConfig
from anat_description.validation import require_periods, require_positive
from anat_ros_util.model_params import MODEL_PARAMS, hold_from_values, hold_params
from anat_ros_util.params import NodeSpec, ParamSpec

#: realtime: the wall clock; lockstep: each joint_states message is answered at its stamp.
MODES = ('realtime', 'lockstep')
#: What starts a real-time tick: 'state', each joint_states on arrival (the plant or the
#: hardware sets the pace, one command per measurement); 'timer', a timer at ``rate``
#: that uses the newest joint_states.
TRIGGERS = ('state', 'timer')


@dataclass(frozen=True)
class ControllerConfig:
    """The controller node's validated settings."""

    controller: str  # the torque law's name, one of LAWS
    gains: HierarchicalConfig
    rate: float  # [Hz]
    mode: str
    trigger: str  # one of TRIGGERS (realtime)
    reference_timeout: float  # [s]
    state_timeout: float  # [s]
    frame_id: str
    stamp_tolerance: float = 0.5  # [s] largest |joint_states stamp - arrival| accepted
    safe_ramp: float = PipelineConfig.safe_ramp  # [s] last command -> the full safe hold
    blend_time: float = PipelineConfig.blend_time  # [s] shortest re-entry blend
    hold: HoldConfig = HoldConfig()
    max_torque_step: float = PipelineConfig.max_torque_step  # x each effort limit
    soft_limits: SoftLimitConfig = SoftLimitConfig()
    max_state_lag: float = 0.01  # [s] longest wait of a joint_states in the queue answered
    resume_blend: bool = PipelineConfig.resume_blend  # (off: not for hardware)
    step_limit: bool = PipelineConfig.step_limit  # (off: not for hardware)
    #: FollowJointTrajectory's default tolerances, as joint_trajectory_controller's
    #: constraints: [m or rad] (0: not checked), [m/s or rad/s], [s] (0: no limit).
    path_position_tolerance: float = 0.0
    goal_position_tolerance: float = 0.0
    stopped_velocity_tolerance: float = 0.01
    goal_time_tolerance: float = 0.0

    def __post_init__(self) -> None:
        """Check the fields; raise ConfigError naming field, value and rule."""
        if self.controller not in LAWS:
            raise ConfigError(f'controller = {self.controller!r} is not a known law; choose '
                              f'one of {sorted(LAWS)}')
        require_positive('rate', self.rate)
        if self.mode not in MODES:
            raise ConfigError(f'mode = {self.mode!r} must be one of {list(MODES)}')
        if self.trigger not in TRIGGERS:
            raise ConfigError(f'trigger = {self.trigger!r} must be one of {list(TRIGGERS)}')
        require_positive('reference_timeout', self.reference_timeout, allow_zero=True)
        require_positive('state_timeout', self.state_timeout)
        if self.mode == 'realtime':
            require_periods('state_timeout', self.state_timeout, 1.0 / self.rate,
                            'every state would count as lost')
        require_positive('stamp_tolerance', self.stamp_tolerance)
        self.pipeline()  # the law's and the stages' own checks (safe_ramp, blend_time, ...)
        require_positive('max_state_lag', self.max_state_lag)
        for name in ('path_position_tolerance', 'goal_position_tolerance',
                     'stopped_velocity_tolerance', 'goal_time_tolerance'):
            require_positive(name, getattr(self, name), allow_zero=True)

    def tolerances(self, n: int) -> Tolerances:
        """FollowJointTrajectory's default tolerances for ``n`` joints."""
        return Tolerances.defaults(n, self.path_position_tolerance,
                                   self.goal_position_tolerance,
                                   self.stopped_velocity_tolerance, self.goal_time_tolerance)

    def for_joints(self, n: int) -> ControllerConfig:
        """Return the config with gains checked against ``n`` active joints."""
        return replace(self, gains=self.gains.for_joints(n))

    def pipeline(self) -> PipelineConfig:
        """The law and the protective stages, as :class:`ControllerCore` takes them."""
        return PipelineConfig(controller=self.controller, gains=self.gains, rate=self.rate,
                              resume_blend=self.resume_blend, blend_time=self.blend_time,
                              step_limit=self.step_limit,
                              max_torque_step=self.max_torque_step,
                              soft_limits=self.soft_limits, hold=self.hold,
                              safe_ramp=self.safe_ramp)


def controller_config(values: Mapping[str, Any]) -> ControllerConfig:
    """Build the validated config from every parameter's value."""
    gains = HierarchicalConfig(tuple(float(k) for k in values['kp']),
                               tuple(float(k) for k in values['kd']))
    soft_limits = SoftLimitConfig(enabled=bool(values['soft_limits']),
                                  margin=float(values['soft_limit_margin']),
                                  k_position=float(values['soft_limit_k_position']),
                                  k_velocity=float(values['soft_limit_k_velocity']))
    return ControllerConfig(controller=str(values['controller']), gains=gains,
                            rate=float(values['rate']), mode=str(values['mode']),
                            trigger=str(values['trigger']),
                            reference_timeout=float(values['reference_timeout']),
                            state_timeout=float(values['state_timeout']),
                            frame_id=str(values['frame_id']),
                            stamp_tolerance=float(values['stamp_tolerance']),
                            safe_ramp=float(values['safe_ramp']),
                            blend_time=float(values['blend_time']),
                            hold=hold_from_values(values),
                            max_torque_step=float(values['max_torque_step']),
                            soft_limits=soft_limits,
                            max_state_lag=float(values['max_state_lag']),
                            resume_blend=bool(values['resume_blend']),
                            step_limit=bool(values['torque_step_limit']),
                            path_position_tolerance=float(values['path_position_tolerance']),
                            goal_position_tolerance=float(values['goal_position_tolerance']),
                            stopped_velocity_tolerance=float(
                                values['stopped_velocity_tolerance']),
                            goal_time_tolerance=float(values['goal_time_tolerance']))


_G = HierarchicalConfig()
_P = PipelineConfig()
_S = SoftLimitConfig()
CONTROLLER_SPEC: NodeSpec[ControllerConfig] = NodeSpec(
    node='anat_controller',
    title="The hierarchical controller (anat_controller); gains are the paper's.",
    params=(
        *MODEL_PARAMS,
        ParamSpec('controller', 'hierarchical', f'torque law, one of {sorted(LAWS)}',
                  read_only=True),
        ParamSpec('kp', list(_G.kp), 'Kp_i of eq. (19) [1/s^2], joint 1 first; each > 0'),
        ParamSpec('kd', list(_G.kd), 'Kd_i of eq. (19) [1/s], joint 1 first; each > 0'),
        ParamSpec('rate', 1000.0, 'control rate [Hz]: the timer of trigger timer, the '
                  'expected rate of trigger state', 1.0, 10000.0, read_only=True),
        ParamSpec('mode', 'realtime',
                  "'realtime' (wall clock) or 'lockstep' (answers each state at its stamp)",
                  read_only=True),
        ParamSpec('trigger', 'state', "realtime: 'state' (command on each joint_states) or "
                  "'timer' (a timer at rate, newest joint_states)", read_only=True),
        ParamSpec('reference_timeout', 0.05, 'age beyond the newest reference point after '
                  'which the controller holds [s]', 0.0, 10.0),
        ParamSpec('state_timeout', 0.05, 'realtime: no command once the newest joint_states '
                  "arrived longer ago [s], on this node's clock; at least two periods",
                  1e-4, 10.0),
        ParamSpec('max_state_lag', 0.01, 'realtime: a joint_states that waited in the queue '
                  'longer than this [s] (its arrival - stamp above the floor of the last '
                  "2 s) is skipped, not answered: the drive refuses late answers (the mock "
                  "plant's max_command_latency), so a controller that fell behind answers "
                  'the newest state, not the queue', 1e-4, 10.0, read_only=True),
        ParamSpec('stamp_tolerance', 0.5, 'refuse a joint_states whose stamp is further than '
                  'this from its arrival [s]', 1e-4, 3600.0, read_only=True),
        ParamSpec('frame_id', 'base_link', 'frame of tool_position', read_only=True),
        ParamSpec('safe_ramp', _P.safe_ramp, 'the safe state (no fresh reference, emergency stop) '
                  'stops the robot and ramps from the last command to the full hold over '
                  'at least this time [s] (longer from a fast motion or a large offset, '
                  'so each step stays within max_torque_step)', 1e-3, 10.0,
                  read_only=True),
        ParamSpec('blend_time', _P.blend_time, 'shortest blend from the measured state onto the '
                  'reference on re-entry into tracking [s]; longer when the offset needs '
                  'it (its speed stays within half the velocity limit)', 1e-3, 60.0,
                  read_only=True),
        ParamSpec('resume_blend', _P.resume_blend, 'enter and re-enter tracking through the '
                  'blend from the measured state (false: the law meets the whole error at '
                  "once, the paper's raw law; not for hardware: a start off the reference "
                  'steps the torque)', read_only=True),
        *hold_params("the safe hold's"),
        ParamSpec('max_torque_step', _P.max_torque_step, 'largest change of the command per '
                  "control period, as a fraction of each joint's effort limit (5 N on "
                  'joint 1): from one command to the next, times the periods between them '
                  '(at most 4)', 1e-4, 2.0, read_only=True),
        ParamSpec('torque_step_limit', _P.step_limit, 'bound each command within '
                  'max_torque_step of the torque acting (false: unbounded steps; not for '
                  'hardware)', read_only=True),
        ParamSpec('soft_limits', _S.enabled, 'bound the command by the soft joint-position '
                  "limits and the URDF velocity limits (ros_control's soft-limit law, on the "
                  'joint accelerations the command causes; false: not for hardware)',
                  read_only=True),
        ParamSpec('soft_limit_margin', _S.margin, "the soft limits lie this fraction of each "
                  "joint's range inside the URDF limits", 0.0, 0.49, read_only=True),
        ParamSpec('soft_limit_k_position', _S.k_position, 'k_p of the soft-limit law: '
                  'allowed speed per distance left to a soft limit [1/s]', 1e-3, 1e4,
                  read_only=True),
        ParamSpec('soft_limit_k_velocity', _S.k_velocity, 'k_v of the soft-limit law: '
                  'allowed joint acceleration per velocity beyond the bound [1/s]', 1e-3,
                  1e4, read_only=True),
        ParamSpec('path_position_tolerance', 0.0, 'FollowJointTrajectory: default path '
                  'tolerance of every joint [m or rad]; 0 = not checked', 0.0, 10.0,
                  read_only=True),
        ParamSpec('goal_position_tolerance', 0.0, 'FollowJointTrajectory: default goal '
                  'tolerance of every joint [m or rad]; 0 = not checked', 0.0, 10.0,
                  read_only=True),
        ParamSpec('stopped_velocity_tolerance', 0.01, 'FollowJointTrajectory: the goal is '
                  'reached once every joint is slower than this [m/s or rad/s]; 0 = not '
                  'checked', 0.0, 10.0, read_only=True),
        ParamSpec('goal_time_tolerance', 0.0, 'FollowJointTrajectory: abort a goal not '
                  'within its goal tolerance this long after its last point [s]; 0 = no '
                  'limit', 0.0, 3600.0, read_only=True),
    ),
    build=controller_config,
)
