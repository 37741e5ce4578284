"""The offline closed loop, without ROS: rectangle -> IK -> torque law -> plant.

It runs the lockstep graph's timeline step by step, with the nodes' own cores and calls
in the same order: the timeline starts at 0 with the hold at the start corner, the IK
starts from the first measurement, every tick measures once (quantization, seeded
noise), and the torque is held over the period, as the real set-up holds its PWM duty
cycle. So ``anat_offline_sim --params F`` and ``anat_experiment --params F`` agree to
the printed digits on every scenario. The run is deterministic.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from anat_bringup.graph import (
    CONTROLLER,
    IK,
    NODES,
    PLANT,
    TRAJECTORY,
    GraphPlan,
    plan_graph,
)
from anat_control.controller_core import ControllerCore, PipelineConfig, resume_blend
from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator, IkConfig
from anat_control.ik_params import PlanCheckConfig
from anat_control.plan_check import PlanChecker, PlanLimits
from anat_control.reference_buffer import ReferencePoint
from anat_control.soft_limits import SoftLimitConfig
from anat_control.tick_policy import ControllerTickPolicy, TickKind
from anat_description.errors import AnatError, InfeasibleTrajectory
from anat_description.model import AnatModel
from anat_description.validation import require_positive
from anat_experiment.metrics import ErrorAccumulator, Metrics, format_table
from anat_hw_bridge.plant import CommandDelay, Plant, PlantConfig, PlantState
from anat_trajectory.rectangle import Rectangle, RectangleConfig


@dataclass(frozen=True)
class SimulationConfig:
    """One offline experiment: the rectangle, the IK, the law and the plant.

    ``rectangle.t_start`` [s] is the hold at the start corner; ``q_start`` [m, rad] the
    plant's start configuration (None: the IK's start solution, as the graph solves it).
    """

    rate_hz: float = 1000.0  # [Hz] control rate, also the IK and plant hold period
    controller: str = 'hierarchical'
    gains: HierarchicalConfig = field(default_factory=HierarchicalConfig)
    ik: IkConfig = field(default_factory=IkConfig)
    ik_max_step: float = 0.01  # [s] the IK node's longest integration step
    rectangle: RectangleConfig = field(default_factory=lambda: RectangleConfig(t_start=1.0))
    plant: PlantConfig = field(default_factory=PlantConfig)
    seed: int = 0  # seed of the measurement noise
    q_start: tuple[float, ...] | None = None
    check_reach: bool = True  # refuse a rectangle outside the model's workspace
    blend_time: float = PipelineConfig.blend_time  # [s] the controller's entry blend
    max_torque_step: float = PipelineConfig.max_torque_step  # its step bound, x effort limit
    soft_limits: SoftLimitConfig = field(default_factory=SoftLimitConfig)  # the controller's
    resume_blend: bool = PipelineConfig.resume_blend  # the entry blend on (off: the raw law)
    step_limit: bool = PipelineConfig.step_limit  # the controller's step bound on
    plan: PlanCheckConfig = field(default_factory=PlanCheckConfig)  # the IK's check
    plan_rate: float = 100.0  # [Hz] the trajectory's workspace_plan points per second

    def __post_init__(self) -> None:
        """Check the rate; the parts validate themselves."""
        require_positive('rate_hz', self.rate_hz)
        require_positive('ik_max_step', self.ik_max_step)

    def pipeline(self) -> PipelineConfig:
        """The controller's law and protective stages, as the node builds them."""
        return PipelineConfig(controller=self.controller, gains=self.gains, rate=self.rate_hz,
                              resume_blend=self.resume_blend, blend_time=self.blend_time,
                              step_limit=self.step_limit,
                              max_torque_step=self.max_torque_step,
                              soft_limits=self.soft_limits)


def simulation_config(plan: GraphPlan) -> SimulationConfig:
    """The offline experiment of a graph plan: the nodes' configs, the plan's start."""
    controller = plan.config(CONTROLLER).for_joints(plan.anat.nq)
    ik = plan.config(IK).for_joints(plan.anat.nq)
    plant = plan.config(PLANT)
    return SimulationConfig(rate_hz=plan.rate, controller=controller.controller,
                            gains=controller.gains, ik=ik.ik, ik_max_step=ik.max_step,
                            rectangle=plan.config(TRAJECTORY).rectangle, plant=plant.plant,
                            seed=plant.seed, q_start=plan.q_start,
                            check_reach=plan.config(TRAJECTORY).check_reach,
                            blend_time=controller.blend_time,
                            max_torque_step=controller.max_torque_step,
                            soft_limits=controller.soft_limits,
                            resume_blend=controller.resume_blend,
                            step_limit=controller.step_limit, plan=ik.plan,
                            plan_rate=plan.config(TRAJECTORY).stream.plan_rate)


@dataclass(frozen=True)
class Trace:
    """Time series of a run, one row per control tick (for plots and tests).

    t [s]; q (true), q_d [m, rad] (joint 1 first); tau [N, N.m]; x (true), x_d tool
    positions [m].
    """

    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    x_d: np.ndarray
    task_error: np.ndarray  # [m] |x_d - f(q_d)| of the IK


def run_offline(anat: AnatModel, config: SimulationConfig | None = None
                ) -> tuple[Metrics, Trace]:
    """Run the closed loop over the hold and every lap; return its metrics and trace."""
    cfg = config if config is not None else SimulationConfig()
    rectangle = Rectangle(cfg.rectangle)
    if cfg.check_reach:
        rectangle.check_reachable(anat.workspace())
    ik = ClikIntegrator(anat, cfg.ik)
    pipeline = cfg.pipeline()
    core = ControllerCore(anat.model, pipeline)
    period_ns = int(round(1e9 / cfg.rate_hz))
    # The controller node's decisions in lockstep: each state answered at its stamp, the
    # first tick entering tracking through the blend (when it is on).
    policy = ControllerTickPolicy(anat.nq, 'lockstep', period_ns, period_ns,
                                  blend=resume_blend(anat.model, pipeline))
    plant = Plant(anat.model, cfg.plant)
    delay = CommandDelay(cfg.plant.command_delay)
    fk_data = anat.model.createData()
    rng = np.random.default_rng(cfg.seed)
    end_ns = int(round(rectangle.t_end * 1e9))
    steps = end_ns // period_ns + 1

    sample = rectangle.sample(0.0)
    if cfg.q_start is None:
        q_start = ClikIntegrator(anat, cfg.ik).start(sample.x, sample.x_dot, sample.x_ddot).q
    else:
        q_start = np.asarray(cfg.q_start, dtype=float)
    state = PlantState(q_start.copy(), np.zeros(anat.nq))
    q_m, v_m = plant.measure(state, rng)
    if cfg.plan.require_plan:
        check_plan(anat, cfg, rectangle, q_m)
    ref = ik.start(sample.x, sample.x_dot, sample.x_ddot, q_seed=q_m)
    last_tau: np.ndarray | None = None
    errors = ErrorAccumulator(anat.joint_names)
    n = anat.nq
    rows = {name: np.empty((steps, width)) for name, width in
            (('q', n), ('q_d', n), ('tau', n), ('x', 3), ('x_d', 3))}
    times, task_error = np.empty(steps), np.empty(steps)
    for k in range(steps):
        t_ns = k * period_ns
        if k > 0:
            last = (sample.x, sample.x_dot, sample.x_ddot)
            sample = rectangle.sample(t_ns * 1e-9)
            ref = ik.advance(ref, last, (sample.x, sample.x_dot, sample.x_ddot),
                             period_ns * 1e-9, cfg.ik_max_step)
            q_m, v_m = plant.measure(state, rng)
        policy.add_reference(ReferencePoint(t_ns, ref.q, ref.v, ref.a))
        tick = policy.on_state(t_ns, q_m, v_m)
        if tick is None or tick.kind is not TickKind.TRACK:
            raise AnatError(f'the offline controller did not track at t = {t_ns * 1e-9} s')
        tau = last_tau = core.step(tick, last_tau).tau
        x_m = anat.tool_position(fk_data, q_m)
        x = anat.tool_position(fk_data, state.q)
        errors.add_joint(ref.q - q_m)
        errors.add_true_joint(ref.q - state.q)
        errors.add_workspace(float(np.linalg.norm(sample.x - x_m)))
        errors.add_true_workspace(float(np.linalg.norm(sample.x - x)))
        times[k], task_error[k] = t_ns * 1e-9, ref.task_error
        for name, value in (('q', state.q), ('q_d', ref.q), ('tau', tau),
                            ('x', x), ('x_d', sample.x)):
            rows[name][k] = value
        state = plant.step(state, plant.saturate(delay.delayed(tau)), period_ns * 1e-9)
    metrics = errors.metrics(laps=cfg.rectangle.laps, mode='offline',
                             controller=cfg.controller, control_rate_hz=cfg.rate_hz,
                             duration_s=end_ns * 1e-9)
    return metrics, Trace(times, rows['q'], rows['q_d'], rows['tau'], rows['x'],
                          rows['x_d'], task_error)


def check_plan(anat: AnatModel, cfg: SimulationConfig, rectangle: Rectangle,
               q_seed: np.ndarray) -> None:
    """Check the motion as the IK node does (its plan at ``plan_rate``, from ``q_seed``).

    Raises InfeasibleTrajectory with the reason (joint, limit, time).
    """
    plan = cfg.plan
    step_ns = int(round(1e9 / cfg.plan_rate))
    end_ns = int(round(rectangle.t_end * 1e9))
    times = [t * 1e-9 for t in range(0, end_ns, step_ns)] + [end_ns * 1e-9]
    samples = [(s.x, s.x_dot, s.x_ddot) for s in map(rectangle.sample, times)]
    accelerations = plan.acceleration_limits or tuple(anat.acceleration_limits().tolist())
    limits = PlanLimits.of(anat, accelerations, plan.headroom, plan.position_margin,
                           plan.task_tolerance)
    verdict = PlanChecker(anat, ClikIntegrator(anat, cfg.ik), limits).check(
        times, samples, q_seed, cfg.ik_max_step)
    if not verdict.ok:
        raise InfeasibleTrajectory(verdict.reason())


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the offline rectangle experiment and print its error table."""
    parser = argparse.ArgumentParser(
        description='Offline ANAT rectangle experiment (no ROS): trajectory -> IK -> '
                    'hierarchical control -> simulated plant, on the lockstep timeline.')
    parser.add_argument('--laps', type=int, default=None, help='laps of the rectangle '
                        '(default: the parameter file, else 1)')
    parser.add_argument('--rate', type=float, default=None, help='control rate [Hz] '
                        '(default: the parameter file, else 1000)')
    parser.add_argument('--params', type=Path, default=None,
                        help="ROS parameters YAML, as anat_experiment's --params")
    parser.add_argument('--mass-scale', type=float, default=None,
                        help='plant masses and inertias relative to the model (overrides '
                        'the parameter file)')
    parser.add_argument('--friction-scale', type=float, default=None,
                        help='plant viscous friction relative to the model (overrides the '
                        'parameter file)')
    parser.add_argument('--urdf', type=Path, default=None,
                        help='URDF to load instead (urdf_path of every node)')
    parser.add_argument('--json', type=Path, default=None, help='write metrics here')
    args = parser.parse_args(argv)
    extra: dict[str, dict[str, object]] = {node.name: {} for node in NODES}
    if args.urdf is not None:
        for params in extra.values():
            params['urdf_path'] = str(args.urdf)
    for name, value in (('mass_scale', args.mass_scale),
                        ('friction_scale', args.friction_scale)):
        if value is not None:
            extra[PLANT][name] = value
    try:
        plan = plan_graph('lockstep', rate=args.rate, laps=args.laps,
                          params_file=args.params, extra=extra)
        metrics, _ = run_offline(plan.anat, simulation_config(plan))
    except AnatError as exc:
        print(f'anat_offline_sim: {exc}', file=sys.stderr)
        return 2
    print(format_table(metrics))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics.to_dict(), indent=2) + '\n', encoding='utf-8')
    return 0
