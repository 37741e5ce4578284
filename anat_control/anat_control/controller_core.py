"""The controller's per-tick pipeline, composed in one place. Pure (no rclpy, no clock).

One tick of the controller, for the node and the offline loop alike:

- TRACK: the torque law on the (blended) reference, eqs. (18)-(19) for the hierarchical
  one, through the bounded output stage (:class:`anat_control.laws.TorqueOutput`), then
  the soft limits (:class:`anat_control.soft_limits.SoftLimits`), then the step bound
  (:func:`anat_control.safe_state.limit_step`) from the torque acting now;
- HOLD: the safe state (:class:`anat_control.safe_state.SafeState`), entered once from
  the torque acting (or, with none of ours, the effort the drive reports), its stop and
  ramp-in step-bounded, its feedback not once it holds; its bandwidth suits the loop's
  delay (:meth:`ControllerCore.set_loop_delay`, :mod:`anat_control.loop_delay`).

The protective stages are switches of :class:`PipelineConfig`: the resume blend (the tick
policy's, :class:`anat_control.tick_policy.ControllerTickPolicy`), the soft limits and
the step bound. With all three off a TRACK tick is the paper's raw law, and an initial
error decays as eq. (20) says. They exist for hardware: leave them on there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from anat_control.hierarchical import HierarchicalConfig
from anat_control.laws import TorqueOutput, make_law
from anat_control.safe_state import ResumeBlend, SafeState, limit_step
from anat_control.soft_limits import SoftLimitConfig, SoftLimits
from anat_control.tick_policy import Tick, TickKind
from anat_description.errors import InvalidInput
from anat_description.hold import HoldConfig
from anat_description.validation import require_positive


@dataclass(frozen=True)
class PipelineConfig:
    """The law and the protective stages of one controller; units in the comments."""

    controller: str = 'hierarchical'  # the torque law's name (anat_control.laws.LAWS)
    gains: HierarchicalConfig = field(default_factory=HierarchicalConfig)
    rate: float = 1000.0  # [Hz] the control rate (the safe hold's PD is sampled at it)
    resume_blend: bool = True  # re-enter tracking through the blend (the tick policy's)
    blend_time: float = 0.5  # [s] the blend's shortest duration
    step_limit: bool = True  # bound each command's step by max_torque_step
    max_torque_step: float = 0.02  # fraction of each effort limit, per control period
    soft_limits: SoftLimitConfig = field(default_factory=SoftLimitConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)  # the safe hold's PD
    safe_ramp: float = 0.05  # [s] shortest ramp from the last command to the full hold

    def __post_init__(self) -> None:
        """Check the numbers; the parts check themselves."""
        require_positive('rate', self.rate)
        require_positive('blend_time', self.blend_time)
        require_positive('max_torque_step', self.max_torque_step)
        require_positive('safe_ramp', self.safe_ramp)


@dataclass(frozen=True)
class CoreCommand:
    """One tick's result: the torque [N, N.m] to send, and what the stages did.

    ``saturated``: the output stage clamped a joint; ``soft_bound`` the soft limits'
    bound that changed the command (None: none did); ``entered_hold`` this tick
    (re-)entered the safe state.
    """

    tau: np.ndarray
    saturated: bool = False
    soft_bound: np.ndarray | None = None
    entered_hold: bool = False


def resume_blend(model: pin.Model, config: PipelineConfig) -> ResumeBlend | None:
    """The tick policy's re-entry blend of ``config`` on ``model`` (None: switched off)."""
    if not config.resume_blend:
        return None
    return ResumeBlend(np.asarray(model.velocityLimit), config.blend_time)


class ControllerCore:
    """The pipeline of :class:`PipelineConfig` on ``model``: ``step(tick, acting) -> tau``."""

    def __init__(self, model: pin.Model, config: PipelineConfig | None = None) -> None:
        """The law and its output stage, the soft limits, the step bound, the safe state."""
        self.model = model
        self.config = config if config is not None else PipelineConfig()
        cfg = self.config
        self.output = TorqueOutput(make_law(cfg.controller, model, cfg.gains), model)
        self.soft = SoftLimits(model, cfg.soft_limits)
        self.safe = SafeState(model, cfg.hold, cfg.safe_ramp, 1.0 / cfg.rate)
        self.max_step = cfg.max_torque_step * np.asarray(model.effortLimit)  # [N, N.m]
        self.period_ns = int(round(1e9 / cfg.rate))
        # HOLD: the step bound still binds after the ramp (released once it does not)
        self.hold_catching_up = False
        self.loop_delay = 0.0  # [s] the loop's measured delay (0: none beyond the period)
        # Warm the law's first-call paths (buffers, Pinocchio's pool) before the loop.
        q = pin.neutral(model)
        self.output.compute(q, q * 0.0, q, q * 0.0, q * 0.0)

    def set_law(self, controller: str, gains: HierarchicalConfig) -> None:
        """Run ``controller`` with ``gains`` from the next tick on (live gains)."""
        self.output = TorqueOutput(make_law(controller, self.model, gains), self.model)

    def set_loop_delay(self, delay: float) -> None:
        """The loop's delay [s] as measured (the safe hold's bandwidth suits it)."""
        self.loop_delay = float(delay)

    def step(self, tick: Tick, acting: np.ndarray | None,
             applied: Callable[[], np.ndarray | None] | None = None,
             periods: int = 1) -> CoreCommand:
        """The command [N, N.m] of one TRACK or HOLD ``tick``.

        ``acting`` is the torque acting on the robot now (the last command, or after a
        gap the drive's reported effort; None: unknown, so no step bound applies);
        ``periods`` the control periods since it began to act (the step bound is
        ``periods`` x max_torque_step: :func:`anat_control.safe_state.step_periods`);
        ``applied()`` the drive's reported effort, read only when a hold starts with
        nothing of ours acting. Raises InvalidInput for a non-finite state or reference
        (no torque then) and for a NO_STATE tick.
        """
        if tick.q is None or tick.v is None or tick.reference is None:
            raise InvalidInput(f'a {tick.kind.value} tick has no state to command')
        q, v, ref = tick.q, tick.v, tick.reference
        saturated, bound, entered = False, None, False
        if tick.kind is TickKind.HOLD:
            entered, torque = self._hold(tick, q, v, acting, applied)
        else:
            self.safe.leave()
            command = self.output.compute(q, v, ref.q, ref.v, ref.a)
            saturated = bool(command.saturated.any())
            torque, bound = self.soft.apply(q, v, command.tau)
        if self.config.step_limit and (tick.kind is TickKind.TRACK
                                       or self.safe.ramping(tick.t_ns)
                                       or self.hold_catching_up):
            # The step bound holds tracking and the safe state's stop and ramp-in; the
            # hold's feedback is not rate-limited once it holds (a slew-limited PD
            # limit-cycles), but only from a tick where the bound no longer binds, so
            # that handing over to it steps no more than the bound either.
            limited = limit_step(torque, acting, self.max_step * max(1, int(periods)))
            self.hold_catching_up = (tick.kind is TickKind.HOLD
                                     and not np.array_equal(limited, torque))
            torque = limited
        return CoreCommand(torque, saturated, bound, entered)

    def _hold(self, tick: Tick, q: np.ndarray, v: np.ndarray, acting: np.ndarray | None,
              applied: Callable[[], np.ndarray | None] | None) -> tuple[bool, np.ndarray]:
        """Whether the safe state was entered now, and its torque [N, N.m] at q, v.

        Entered once, ramped from what acts.
        """
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise InvalidInput('joint_states has non-finite values')
        entered = tick.entered_hold or not self.safe.active
        if not entered:
            # The hold's gains suit the loop's delay; a change is bumpless.
            self.safe.set_gains(tick.t_ns, q, v,
                                lambda: self.safe.hold.limit_delay(self.loop_delay),
                                self.max_step, self.period_ns)
        else:
            self.safe.hold.limit_delay(self.loop_delay)
            # Ramp from what acts: our last command, or after a gap or a restart what
            # the drive reports applying (its own hold), so the hold steps no more than
            # the bound; with neither, the full hold at once.
            start = acting if acting is not None or applied is None else applied()
            self.safe.enter(tick.t_ns, q, start, v, self.max_step, self.period_ns)
        return entered, self.safe.torque(tick.t_ns, q, v)
