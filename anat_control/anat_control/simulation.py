"""The offline closed loop, without ROS: rectangle -> IK -> torque law -> plant.

Everything runs at one control rate (1 kHz by default) with the torque held between
ticks, as the real set-up holds its PWM duty cycle. The run is deterministic.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator, IkConfig
from anat_control.laws import TorqueOutput, make_law
from anat_control.metrics import ErrorAccumulator, Metrics, format_table
from anat_description.errors import AnatError
from anat_description.model import AnatModel, load_model
from anat_description.validation import require_positive
from anat_hw_bridge.plant import Plant, PlantConfig, PlantState
from anat_trajectory.rectangle import Rectangle, RectangleConfig


@dataclass(frozen=True)
class SimulationConfig:
    """One offline experiment: the rectangle, the IK, the law and the plant."""

    rate_hz: float = 1000.0  # [Hz] control rate, also the IK and plant hold period
    controller: str = 'hierarchical'
    gains: HierarchicalConfig = field(default_factory=HierarchicalConfig)
    ik: IkConfig = field(default_factory=IkConfig)
    rectangle: RectangleConfig = field(default_factory=RectangleConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    seed: int = 0  # seed of the measurement noise

    def __post_init__(self) -> None:
        """Check the rate; the parts validate themselves."""
        require_positive('rate_hz', self.rate_hz)


@dataclass(frozen=True)
class Trace:
    """Time series of a run, one row per control tick (for plots and tests).

    t [s]; q, q_d [m, rad] (joint 1 first); tau [N, N.m]; x, x_d tool positions [m].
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
    """Run the closed loop over the whole rectangle and return its metrics and trace."""
    cfg = config if config is not None else SimulationConfig()
    rectangle = Rectangle(cfg.rectangle)
    rectangle.check_reachable(anat.workspace())
    ik = ClikIntegrator(anat, cfg.ik)
    output = TorqueOutput(make_law(cfg.controller, anat.model, cfg.gains), anat.model)
    plant = Plant(anat.model, cfg.plant)
    fk_data = anat.model.createData()
    rng = np.random.default_rng(cfg.seed)
    dt = 1.0 / cfg.rate_hz
    t0 = cfg.rectangle.t_start
    steps = int(math.ceil(rectangle.duration * cfg.rate_hz - 1e-9)) + 1

    sample = rectangle.sample(t0)
    ref = ik.start(sample.x, sample.x_dot, sample.x_ddot)
    state = PlantState(ref.q.copy(), ref.v.copy())
    errors = ErrorAccumulator(anat.joint_names)
    n = anat.nq
    rows = {name: np.empty((steps, width)) for name, width in
            (('q', n), ('q_d', n), ('tau', n), ('x', 3), ('x_d', 3))}
    times, task_error = np.empty(steps), np.empty(steps)
    for k in range(steps):
        t = t0 + k * dt
        if k > 0:
            sample = rectangle.sample(t)
            ref = ik.step(ref, sample.x, sample.x_dot, sample.x_ddot, dt)
        q_m, v_m = plant.measure(state, rng)
        command = output.compute(q_m, v_m, ref.q, ref.v, ref.a)
        x = anat.tool_position(fk_data, state.q)
        errors.add(ref.q - state.q, float(np.linalg.norm(sample.x - x)))
        times[k], task_error[k] = t, ref.task_error
        for name, value in (('q', state.q), ('q_d', ref.q), ('tau', command.tau),
                            ('x', x), ('x_d', sample.x)):
            rows[name][k] = value
        state = plant.step(state, command.tau, dt)
    metrics = errors.metrics(laps=cfg.rectangle.laps, mode='offline',
                             controller=cfg.controller, control_rate_hz=cfg.rate_hz,
                             duration_s=(steps - 1) * dt)
    return metrics, Trace(times, rows['q'], rows['q_d'], rows['tau'], rows['x'],
                          rows['x_d'], task_error)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the offline rectangle experiment and print its error table."""
    parser = argparse.ArgumentParser(
        description='Offline ANAT rectangle experiment (no ROS): trajectory -> IK -> '
                    'hierarchical control -> simulated plant.')
    parser.add_argument('--laps', type=int, default=1, help='laps of the rectangle')
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate [Hz]')
    parser.add_argument('--mass-scale', type=float, default=1.0,
                        help='plant masses and inertias relative to the model')
    parser.add_argument('--friction-scale', type=float, default=1.0,
                        help='plant viscous friction relative to the model')
    parser.add_argument('--urdf', type=Path, default=None, help='URDF to load instead')
    parser.add_argument('--json', type=Path, default=None, help='write metrics here')
    args = parser.parse_args(argv)
    try:
        anat = load_model(args.urdf)
        base = SimulationConfig()
        config = replace(
            base, rate_hz=args.rate,
            rectangle=replace(base.rectangle, laps=args.laps),
            plant=replace(base.plant, mass_scale=args.mass_scale,
                          friction_scale=args.friction_scale))
        metrics, _ = run_offline(anat, config)
    except AnatError as exc:
        print(f'anat_offline_sim: {exc}', file=sys.stderr)
        return 2
    print(format_table(metrics))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(metrics.to_dict(), indent=2) + '\n', encoding='utf-8')
    return 0
