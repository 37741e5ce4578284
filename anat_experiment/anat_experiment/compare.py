"""``anat_compare``: the rectangle with each torque law under each plant scenario.

Every law of ``anat_control.laws.LAWS`` (the paper's hierarchical law, computed torque,
PD + gravity) runs the same rectangle under each of SCENARIOS: the nominal plant; masses
and inertias +20 %; viscous friction x 2; 4096-count encoders with seeded position and
velocity noise; one extra control period of transport delay. Each cell runs on the
lockstep timeline, so the table is the same on every run, noise included (its seed is
fixed).

- By default each cell is an ``anat_experiment --mode lockstep`` run of the ROS graph:
  its folder under ``OUT/cells/<law>__<scenario>/`` holds its bag (``bag/``), its
  Figures 5-7, ``report.md`` and ``metrics.json``; the peak torque and the saturated
  ticks are read from the bag's ``effort_command``.
- ``--offline`` runs the same cells on the offline core (``anat_offline_sim``'s loop,
  which agrees with the lockstep graph to the printed digits): seconds, not minutes,
  and no bags.

Writes ``OUT/compare.md`` (the table), ``OUT/compare.json`` (the same numbers) and
``OUT/compare.png`` (a bar plot of the worst joint error and the workspace RMS error).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from anat_bringup.graph import CONTROLLER, NODES, PLANT, plan_graph
from anat_description.errors import AnatError
from anat_experiment.bag import BagReader
from anat_experiment.simulation import run_offline, simulation_config
from anat_ros_util.stamps import stamp_ns

#: The laws in the table's order: the paper's, the one it sets itself against, the
#: industrial baseline.
LAW_ORDER = ('hierarchical', 'computed_torque', 'pd_gravity')
#: 4096 counts a turn on the revolute joints, 10 um on the carriage.
ENCODERS = [1e-5] + [2 * np.pi / 4096] * 4


@dataclass(frozen=True)
class Scenario:
    """A plant scenario: its name, what it is, the mock plant's parameters for it."""

    name: str
    title: str
    plant: Mapping[str, Any]


SCENARIOS = (
    Scenario('nominal', 'the plant is the model', {}),
    Scenario('mass_1.2', 'plant masses and inertias +20 %', {'mass_scale': 1.2}),
    Scenario('friction_2', 'plant viscous friction x 2', {'friction_scale': 2.0}),
    Scenario('sensors', '4096-count encoders, position noise 2e-5, velocity noise 1e-3, '
             'seed 7', {'encoder_resolution': ENCODERS, 'position_noise': 2e-5,
                        'velocity_noise': 1e-3, 'seed': 7}),
    Scenario('delay_1', 'one extra control period of delay', {'command_delay': 1}),
)
SCENARIO_NAMES = tuple(s.name for s in SCENARIOS)


@dataclass(frozen=True)
class Cell:
    """One law under one scenario: the figures of the table.

    Joint errors [rad] (joint 1: [m]) of the worst joint and which; workspace RMS error
    [mm]; peak |torque| as a fraction of the joint's effort limit and which joint;
    saturated ticks: commands with a joint at its effort limit.
    """

    law: str
    scenario: str
    max_joint_error: float
    max_joint: str
    rms_joint_error: float
    rms_joint: str
    workspace_rms_mm: float
    peak_torque_fraction: float
    peak_joint: str
    saturated_ticks: int
    ticks: int


def cell_of(law: str, scenario: str, metrics: Mapping[str, Any], efforts: np.ndarray,
            limits: np.ndarray) -> Cell:
    """The table's figures from a run's metrics and its commands (rows of efforts)."""
    joints = list(metrics['joints'])
    max_e = np.asarray(metrics['max_abs_joint_error_rad'])
    rms_e = np.asarray(metrics['rms_joint_error_rad'])
    peak = np.abs(efforts).max(axis=0) / limits
    saturated = np.any(np.abs(efforts) >= limits * (1.0 - 1e-12), axis=1)
    return Cell(law, scenario, float(max_e.max()), joints[int(max_e.argmax())],
                float(rms_e.max()), joints[int(rms_e.argmax())],
                float(metrics['rms_workspace_error_m']) * 1e3, float(peak.max()),
                joints[int(peak.argmax())], int(saturated.sum()), len(efforts))


def cell_overrides(law: str, scenario: Scenario) -> dict[str, dict[str, Any]]:
    """The nodes' parameters of a cell: the controller's law, the plant's scenario."""
    return {CONTROLLER: {'controller': law}, PLANT: dict(scenario.plant)}


def run_cell_offline(law: str, scenario: Scenario, laps: int | None,
                     params: Path | None) -> Cell:
    """A cell on the offline core."""
    extra: dict[str, dict[str, Any]] = {node.name: {} for node in NODES}
    extra.update(cell_overrides(law, scenario))
    plan = plan_graph('lockstep', laps=laps, params_file=params, extra=extra)
    metrics, trace = run_offline(plan.anat, simulation_config(plan))
    return cell_of(law, scenario.name, metrics.to_dict(), trace.tau,
                   np.asarray(plan.anat.model.effortLimit))


def cell_params_file(path: Path, law: str, scenario: Scenario, params: Path | None) -> Path:
    """The user's parameter file with the cell's law and scenario on top."""
    data: dict[str, Any] = {}
    if params is not None:
        data = yaml.safe_load(params.read_text(encoding='utf-8')) or {}
    for node, values in cell_overrides(law, scenario).items():
        key = f'/**/{node}'
        section = data.setdefault(key, {}).setdefault('ros__parameters', {})
        section.update(values)
        for other, node_data in data.items():  # a narrower key of the file wins: set it too
            if other != key and other.rstrip('/').endswith('/' + node):
                node_data.setdefault('ros__parameters', {}).update(values)
    path.write_text(yaml.safe_dump(data), encoding='utf-8')
    return path


def bag_efforts(bag: Path, end_s: float, namespace: str = '') -> np.ndarray:
    """The efforts commanded at each tick from 0 to ``end_s`` [s] in ``bag`` (rows).

    One row per control tick, in the model's joint order: the first effort_command
    stamped with the tick's time (in lockstep the plant sends a state again while it
    waits, and the run goes on past the end of the motion until the graph stops).
    """
    topic = f"/{namespace.strip('/')}/effort_command".replace('//', '/')
    end_ns = int(round(end_s * 1e9))
    rows: dict[int, np.ndarray] = {}
    with BagReader(bag) as reader:
        for item in reader.messages([topic]):
            t_ns = stamp_ns(item.msg.header.stamp)
            if 0 <= t_ns <= end_ns and t_ns not in rows:
                rows[t_ns] = np.asarray(item.msg.effort, dtype=float)
    if not rows:
        raise AnatError(f'{bag} has no {topic} within 0..{end_s:g} s: no command to measure')
    return np.array([rows[t] for t in sorted(rows)])


def run_cell_graph(law: str, scenario: Scenario, laps: int | None, params: Path | None,
                   folder: Path, domain_id: int | None, timeout: float) -> Cell:
    """A cell as an ``anat_experiment --mode lockstep`` run into ``folder``, with its bag."""
    folder.mkdir(parents=True, exist_ok=True)
    cell_params = cell_params_file(folder / 'cell_params.yaml', law, scenario, params)
    command = [sys.executable, '-m', 'anat_experiment.experiment_cli', '--mode', 'lockstep',
               '--out', str(folder / 'run'), '--params', str(cell_params),
               '--timeout', f'{timeout:g}']
    if laps is not None:
        command += ['--laps', str(laps)]
    if domain_id is not None:
        command += ['--domain-id', str(domain_id)]
    result = subprocess.run(command, capture_output=True, text=True, check=False,
                            timeout=timeout + 120.0)
    (folder / 'experiment.log').write_text(result.stdout + result.stderr, encoding='utf-8')
    metrics_path = folder / 'run' / 'metrics.json'
    if result.returncode != 0 or not metrics_path.exists():
        raise AnatError(f'{law} under {scenario.name}: anat_experiment exited with '
                        f'{result.returncode}: {result.stderr.strip()[-400:]}')
    metrics = json.loads(metrics_path.read_text(encoding='utf-8'))
    plan = plan_graph('lockstep', params_file=cell_params)
    efforts = bag_efforts(folder / 'run' / 'bag', float(metrics['duration_s']))
    return cell_of(law, scenario.name, metrics, efforts,
                   np.asarray(plan.anat.model.effortLimit))


def markdown(cells: Sequence[Cell], how: str) -> str:
    """The table, one row per law and scenario."""
    titles = {s.name: s.title for s in SCENARIOS}
    lines = [
        '# Torque laws compared (anat_compare)', '',
        f'The default rectangle, {how}. Joint errors: the worst joint (joint 1 in m, the '
        'others in rad), measured; the paper bounds its hardware at 0.075 rad. Peak '
        'torque: |command| / effort limit, the worst joint. Saturated: commands with a '
        'joint at its effort limit.', '',
        '| law | scenario | max joint error | RMS joint error | workspace RMS [mm] '
        '| peak torque | saturated ticks |',
        '| --- | --- | ---: | ---: | ---: | ---: | ---: |',
    ]
    for c in cells:
        lines.append(
            f'| {c.law} | {c.scenario} | {c.max_joint_error:.2e} ({c.max_joint}) '
            f'| {c.rms_joint_error:.2e} ({c.rms_joint}) | {c.workspace_rms_mm:.3f} '
            f'| {100 * c.peak_torque_fraction:.1f} % ({c.peak_joint}) '
            f'| {c.saturated_ticks} / {c.ticks} |')
    lines += ['', 'Scenarios:', '']
    lines += [f'- `{name}`: {title}' for name, title in titles.items()]
    return '\n'.join(lines) + '\n'


def bar_plot(cells: Sequence[Cell], path: Path) -> None:
    """Worst joint error and workspace RMS error per scenario, a bar per law (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    laws = [law for law in LAW_ORDER if any(c.law == law for c in cells)]
    scenarios = [s for s in SCENARIO_NAMES if any(c.scenario == s for c in cells)]
    by = {(c.law, c.scenario): c for c in cells}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    x = np.arange(len(scenarios))
    width = 0.8 / max(len(laws), 1)
    for i, law in enumerate(laws):
        offset = x + (i - (len(laws) - 1) / 2) * width
        axes[0].bar(offset, [by[law, s].max_joint_error for s in scenarios], width,
                    label=law)
        axes[1].bar(offset, [by[law, s].workspace_rms_mm for s in scenarios], width,
                    label=law)
    axes[0].axhline(0.075, color='k', linestyle='--', linewidth=1, label='0.075 (paper)')
    axes[0].set_ylabel('max joint error, worst joint [rad; m on joint 1]')
    axes[1].set_ylabel('workspace RMS error [mm]')
    for ax in axes:
        ax.set_yscale('log')
        ax.set_xticks(x, scenarios)
        ax.grid(True, axis='y', which='both', alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle('ANAT rectangle: torque laws under plant scenarios (lockstep)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _choose(given: str | None, known: Sequence[str], what: str) -> list[str]:
    """The comma-separated subset ``given`` of ``known`` (all if None), in known's order."""
    if given is None:
        return list(known)
    wanted = [w.strip() for w in given.split(',') if w.strip()]
    unknown = sorted(set(wanted) - set(known))
    if unknown or not wanted:
        raise AnatError(f'{what} {unknown or given!r} unknown; choose from {list(known)}')
    return [k for k in known if k in wanted]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the cells, write the table, its JSON and the bar plot."""
    parser = argparse.ArgumentParser(
        prog='anat_compare', description='The rectangle with each torque law under each '
        'plant scenario (lockstep): a markdown table, a bar plot and, per cell, a bag.')
    parser.add_argument('--out', type=Path, default=Path('out/compare'),
                        help='output folder (default out/compare)')
    parser.add_argument('--laps', type=int, default=None,
                        help='laps of the rectangle (default: the parameter file, else 1)')
    parser.add_argument('--params', type=Path, default=None,
                        help="ROS parameters YAML (the rectangle, gains), as anat_experiment's "
                        "--params; each cell's law and scenario override it")
    parser.add_argument('--laws', default=None, help=f'comma-separated subset of {LAW_ORDER}')
    parser.add_argument('--scenarios', default=None,
                        help=f'comma-separated subset of {SCENARIO_NAMES}')
    parser.add_argument('--offline', action='store_true',
                        help='the offline core instead of the ROS graph: no bags, seconds')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the graph runs (default: the environment)')
    parser.add_argument('--timeout', type=float, default=900.0,
                        help='wall-clock limit of each graph run [s]')
    args = parser.parse_args(argv)
    try:
        laws = _choose(args.laws, LAW_ORDER, 'laws')
        scenarios = [s for s in SCENARIOS
                     if s.name in _choose(args.scenarios, SCENARIO_NAMES, 'scenarios')]
        args.out.mkdir(parents=True, exist_ok=True)
        cells = []
        for law in laws:
            for scenario in scenarios:
                if args.offline:
                    cell = run_cell_offline(law, scenario, args.laps, args.params)
                else:
                    cell = run_cell_graph(law, scenario, args.laps, args.params,
                                          args.out / 'cells' / f'{law}__{scenario.name}',
                                          args.domain_id, args.timeout)
                print(f'{law:16s} {scenario.name:11s} max {cell.max_joint_error:.2e} '
                      f'({cell.max_joint}), workspace RMS {cell.workspace_rms_mm:.3f} mm, '
                      f'peak {100 * cell.peak_torque_fraction:.1f} %, saturated '
                      f'{cell.saturated_ticks}', flush=True)
                cells.append(cell)
    except (AnatError, OSError, subprocess.TimeoutExpired) as exc:
        print(f'anat_compare: {exc}', file=sys.stderr)
        return 2
    how = ('on the offline core (the lockstep timeline)' if args.offline
           else 'each cell a lockstep run of the ROS graph (bags in cells/)')
    (args.out / 'compare.md').write_text(markdown(cells, how), encoding='utf-8')
    (args.out / 'compare.json').write_text(json.dumps(
        {'offline': args.offline, 'laps': args.laps,
         'params': os.fspath(args.params) if args.params else None,
         'scenarios': {s.name: {'title': s.title, 'plant': dict(s.plant)} for s in scenarios},
         'cells': [asdict(c) for c in cells]}, indent=2) + '\n', encoding='utf-8')
    bar_plot(cells, args.out / 'compare.png')
    print(f'wrote {args.out / "compare.md"}, compare.json, compare.png')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
