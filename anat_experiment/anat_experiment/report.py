"""``anat_report BAG --out DIR``: the paper's Figures 5-7 and a report, from a bag alone.

The bag (``anat_record``'s, ``anat_experiment``'s or ``ros2 bag record``'s, MCAP or
sqlite3) is read back into the same :class:`anat_experiment.metrics.RunRecords` the
experiment fills from the live topics, so the report's numbers are those of
``metrics.json``. Written to DIR (matplotlib, headless):

- ``fig5_workspace.png``: the tool's path, desired vs actual, in the rectangle's plane,
  and x, y, z over time (the paper's Fig. 5);
- ``fig6_joints.png``: desired vs actual position of every active joint (Fig. 6);
- ``fig7_errors.png``: the joint tracking errors, with the paper's 0.075 bound (Fig. 7);
- ``report.md``: the run's parameters, the metrics table, the figures inline;
- ``report.json``: the metrics, with the keys of ``metrics.json``.

No rclpy: it runs wherever the bag is, a real robot's bag included (the measured
streams then, no true state). Run parameters come from the bag's ``custom_data``
(``anat_experiment`` stores them); a bag without them gets the rate from the stamps and
the controller from its /diagnostics.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from anat_description.errors import AnatError
from anat_description.model import AnatModel
from anat_experiment.bag import BagError, BagReader
from anat_experiment.metrics import PAPER_MAX_JOINT_ERROR, Metrics, RunRecords
from anat_ros_util.model_params import MODEL_PARAMS, model_from_values

#: The relative topic names the report reads (under the run's namespace).
TOPICS = {
    'error': 'anat_controller/tracking_error',
    'tool': 'tool_position',
    'true': 'anat_mock_plant/true_joint_states',
    'state': 'joint_states',
    'workspace_reference': 'workspace_reference',
    'joint_reference': 'joint_reference',
    'path': 'workspace_path',
    'diagnostics': '/diagnostics',
}
FIGURES = ('fig5_workspace.png', 'fig6_joints.png', 'fig7_errors.png')


@dataclass
class RunData:
    """A run read from a bag: the records of its metrics, the streams of its figures."""

    records: RunRecords
    info: dict[str, str]
    measured_q: dict[int, np.ndarray] = field(default_factory=dict)  # joint_states
    counts: dict[str, int] = field(default_factory=dict)
    controller_status: str = ''

    def metrics(self) -> tuple[Metrics, dict[str, Any]]:
        """The metrics of the motion, as ``anat_experiment`` computes them."""
        anat = self.records.anat
        return self.records.metrics(
            anat.joint_names, laps=int(self.info.get('laps', 0)),
            mode=self.info.get('mode', 'unknown'),
            controller=self.info.get('controller', self.controller_status or 'unknown'),
            rate=float(self.info.get('control_rate_hz') or self.rate_from_stamps()))

    def rate_from_stamps(self) -> float:
        """The control rate [Hz] from the tracking errors' median stamp spacing."""
        times = np.array(sorted(self.records.errors), dtype=np.int64)
        if len(times) < 2:
            raise AnatError('fewer than two tracking errors: no control rate')
        return 1e9 / float(np.median(np.diff(times)))


def _model(info: dict[str, str]) -> AnatModel:
    """The robot model of the run: its stored parameters, else the shipped defaults."""
    values: dict[str, Any] = {spec.name: spec.default for spec in MODEL_PARAMS}
    if info.get('urdf_path') is not None:
        values['urdf_path'] = info['urdf_path']
    if info.get('locked_joints') is not None:
        values['locked_joints'] = [j for j in info['locked_joints'].split(',') if j]
        values['locked_positions'] = [float(p) for p in
                                      info.get('locked_positions', '').split(',') if p]
    return model_from_values(values)


def _topic(available: dict[str, str], namespace: str, relative: str) -> str | None:
    """The bag's name of ``relative`` under ``namespace`` (absolute names as they are)."""
    if relative.startswith('/'):
        return relative if relative in available else None
    name = f"/{namespace.strip('/')}/{relative}".replace('//', '/')
    return name if name in available else None


def load_run(bag: Path) -> RunData:
    """Read the run in ``bag``; AnatError (BagError) if it cannot be read."""
    with BagReader(bag) as reader:
        info = reader.custom_data
        anat = _model(info)
        data = RunData(RunRecords(anat), info, counts=reader.counts)
        names = {key: _topic(reader.topics, info.get('namespace', ''), rel)
                 for key, rel in TOPICS.items()}
        by_topic = {topic: key for key, topic in names.items() if topic is not None}
        if names['error'] is None:
            raise AnatError(f'{bag} has no {TOPICS["error"]} topic: not a run of the ANAT '
                            f'controller (topics: {sorted(reader.topics)})')
        records = data.records
        controller = f"/{info.get('namespace', '').strip('/')}/anat_controller".replace(
            '//', '/')
        adders: dict[str, Callable[[Any], object]] = {
            'error': records.add_error, 'tool': records.add_tool, 'true': records.add_true,
            'workspace_reference': records.add_workspace_reference,
            'joint_reference': records.add_joint_reference, 'path': records.add_path}
        for item in reader.messages(list(by_topic)):
            key, msg = by_topic[item.topic], item.msg
            if key in adders:
                adders[key](msg)
            elif key == 'state':
                t, q = records.joint_state(msg)
                data.measured_q[t] = q
            elif key == 'diagnostics':
                for status in msg.status:
                    if status.name == controller and status.message:
                        data.controller_status = status.message.split(' control')[0]
    return data


def _window(series: dict[int, np.ndarray], begin: int, end: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """(times [s] from ``begin``, values as rows) of the samples within [begin, end]."""
    times = sorted(t for t in series if begin <= t <= end)
    if not times:
        return np.zeros(0), np.zeros((0, 0))
    return ((np.array(times, dtype=np.int64) - begin) * 1e-9,
            np.array([series[t] for t in times]))


def _desired(series: Any, begin: int, end: int) -> tuple[np.ndarray, np.ndarray]:
    """The same for an interpolated reference :class:`anat_experiment.metrics.Series`."""
    return _window({t: series.values[t] for t in series.times}, begin, end)


def path_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The desired path's plane: its centre [m] and two unit axes (rows).

    The rectangle may lie in a tilted plane (the default is tilted 45 degrees about
    the base y axis): drawn in its own axes it keeps its shape. The plane is the
    points' best fit (SVD); within it the axes are those of the smallest bounding box
    among the directions the path runs along (the sides, for a rectangle), the first
    along the longer side; each axis's largest component is positive, so the drawing
    is the same from run to run.
    """
    if len(points) < 3 or float(np.ptp(points, axis=0).max()) <= 0.0:
        return (points[0].copy() if len(points) else np.zeros(3)), np.eye(3)[:2]
    _, _, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    flat = (points - points.mean(axis=0)) @ vt[:2].T
    steps = np.diff(flat, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    moving = lengths > 1e-12
    angles = np.mod(np.arctan2(steps[moving, 1], steps[moving, 0]), np.pi / 2)
    keys, where = np.unique(np.round(angles, 6), return_inverse=True)
    weight = np.bincount(where, weights=lengths[moving])
    best, best_area = 0.0, np.inf
    for angle in keys[np.argsort(weight)[::-1][:20]]:
        c, s_ = np.cos(angle), np.sin(angle)
        turned = flat @ np.array([[c, -s_], [s_, c]])
        area = float(np.prod(np.ptp(turned, axis=0)))
        if area < best_area:
            best, best_area = float(angle), area
    c, s_ = np.cos(best), np.sin(best)
    axes = np.array([[c, s_], [-s_, c]]) @ vt[:2]
    turned = (points - points.mean(axis=0)) @ axes.T
    if np.ptp(turned[:, 1]) > np.ptp(turned[:, 0]):
        axes = axes[::-1].copy()
    for row in axes:
        if row[np.argmax(np.abs(row))] < 0.0:
            row *= -1.0
    center = points.mean(axis=0)
    flat = (points - center) @ axes.T
    center = center + (0.5 * (flat.min(axis=0) + flat.max(axis=0))) @ axes
    return center, axes


def in_plane(points: np.ndarray, center: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Points [m] as coordinates [m] along the plane's two axes, from its centre."""
    return (points - center) @ axes.T if len(points) else np.zeros((0, 2))


def _desired_vs_actual(ax: Any, k: int, desired: tuple[np.ndarray, np.ndarray],
                       actual: tuple[np.ndarray, np.ndarray], label: str, ylabel: str
                       ) -> None:
    """Column ``k`` of the desired (dashed) and actual (solid) series over time."""
    for (times, values), style, name in ((desired, dict(ls='--', color='tab:blue'),
                                          'desired'),
                                         (actual, dict(color='tab:red', lw=1.0), label)):
        if len(values):
            ax.plot(times, values[:, k], label=name, **style)
    ax.set(ylabel=ylabel)
    if k == 0:
        ax.legend(loc='upper right')


def draw_figures(run: RunData) -> dict[str, Any]:
    """The three figures (matplotlib Figures, Agg) by file name."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    records = run.records
    if records.t_begin is None or records.t_end is None:
        raise AnatError('no workspace_path in the bag: the run has no timeline')
    begin, end = records.t_begin, records.t_end
    names = records.anat.joint_names
    units = ['m'] + ['rad'] * (len(names) - 1)
    figures: dict[str, Any] = {}

    # Figure 5: the workspace path.
    t_d, x_d = _desired(records.desired_x, begin, end)
    t_a, x_a = _window(records.tool, begin, end)
    fig = plt.figure(figsize=(12, 6), layout='constrained')
    grid = fig.add_gridspec(3, 2)
    plane = fig.add_subplot(grid[:, 0])
    center, axes2 = path_plane(x_d)
    axis = 'xyz'
    d_2, a_2 = in_plane(x_d, center, axes2), in_plane(x_a, center, axes2)
    if len(x_d):
        plane.plot(d_2[:, 0], d_2[:, 1], '--', color='tab:blue', label='desired')
    if len(x_a):
        plane.plot(a_2[:, 0], a_2[:, 1], color='tab:red', lw=1.0, label='actual')
    u, v = ('(' + ', '.join(f'{c:+.2f}' for c in a) + ')' for a in axes2)
    plane.set(xlabel=f'along {u} [m]', ylabel=f'along {v} [m]',
              title="tool path in the rectangle's plane (from its centre)")
    plane.set_aspect('equal', adjustable='datalim')
    plane.legend()
    for k in range(3):
        ax = fig.add_subplot(grid[k, 1])
        _desired_vs_actual(ax, k, (t_d, x_d), (t_a, x_a), 'actual', f'{axis[k]} [m]')
        if k == 2:
            ax.set(xlabel='time [s]')
    fig.suptitle('Figure 5: workspace trajectory, desired vs actual')
    figures[FIGURES[0]] = fig

    # Figure 6: desired vs actual joint positions.
    tq_d, q_d = _desired(records.desired_q, begin, end)
    tq_a, q_a = _window(run.measured_q, begin, end)
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.0 * len(names)), sharex=True,
                             layout='constrained')
    for k, ax in enumerate(np.atleast_1d(axes)):
        _desired_vs_actual(ax, k, (tq_d, q_d), (tq_a, q_a), 'actual (measured)',
                           f'{names[k]} [{units[k]}]')
    np.atleast_1d(axes)[-1].set(xlabel='time [s]')
    fig.suptitle('Figure 6: joint positions, desired vs actual')
    figures[FIGURES[1]] = fig

    # Figure 7: tracking errors with the paper's bound.
    te, e = _window(records.errors, begin, end)
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.0 * len(names)), sharex=True,
                             layout='constrained')
    for k, ax in enumerate(np.atleast_1d(axes)):
        if len(e):
            ax.plot(te, e[:, k], color='tab:red', lw=1.0, label='q_d - q')
        for sign in (1.0, -1.0):
            ax.axhline(sign * PAPER_MAX_JOINT_ERROR, color='k', ls=':', lw=0.8,
                       label='paper: 0.075' if sign > 0 else None)
        # The errors at their own scale; the bound says where it lies when off the scale.
        worst = float(np.max(np.abs(e[:, k]))) if len(e) else 0.0
        if worst < 0.5 * PAPER_MAX_JOINT_ERROR:
            limit = max(1.2 * worst, 1e-9)
            ax.set_ylim(-limit, limit)
            ax.text(0.01, 0.92, f'paper bound +-{PAPER_MAX_JOINT_ERROR}: '
                    f'{PAPER_MAX_JOINT_ERROR / max(worst, 1e-12):.0f} x the largest error',
                    transform=ax.transAxes, fontsize=8, va='top')
        ax.set(ylabel=f'e {names[k]} [{units[k]}]')
        if k == 0:
            ax.legend(loc='upper right')
    np.atleast_1d(axes)[-1].set(xlabel='time [s]')
    fig.suptitle("Figure 7: joint tracking errors (the paper's bound dotted)")
    figures[FIGURES[2]] = fig
    return figures


def metrics_document(metrics: Metrics, extra: dict[str, Any], true_state: bool
                     ) -> dict[str, Any]:
    """The keys ``metrics.json`` has for the same numbers.

    Not the run's pace (real_time_factor) nor how many reference points had arrived by
    the end (reference_points: the IK runs ahead, the bag keeps what came after).
    """
    document = {**metrics.to_dict(), **{k: v for k, v in extra.items()
                                        if k not in ('real_time_factor', 'reference_points')}}
    if not true_state:
        document = {k: v for k, v in document.items()
                    if '_true_' not in k and k not in ('true_samples', 'reference_points')}
    return document


def markdown(run: RunData, document: dict[str, Any], bag: Path) -> str:
    """report.md: parameters, the metrics table, the figures."""
    lines = [f'# ANAT run report: {document["controller"]} control', '',
             f'From the bag `{bag.name}` alone (`anat_report`).', '', '## The run', '',
             '| parameter | value |', '| --- | --- |']
    params = {'laps': document['laps'], 'mode': document['mode'],
              'control rate [Hz]': f'{document["control_rate_hz"]:g}',
              'motion [s]': f'{document["duration_s"]:.3f}',
              **{k: v for k, v in sorted(run.info.items())
                 if k not in ('laps', 'mode', 'control_rate_hz', 'controller',
                              'anat_experiment')}}
    lines += [f'| {k} | {v} |' for k, v in params.items()]
    lines += [f'| messages | {sum(run.counts.values())} on {len(run.counts)} topics |', '',
              '## Tracking', '',
              f'Control ticks recorded: {document["ticks"]} of {document["expected_ticks"]}.',
              '', '| joint | max abs(e) | RMS e | paper bound | within |',
              '| --- | ---: | ---: | ---: | --- |']
    for k, name in enumerate(document['joints']):
        unit = 'm' if k == 0 else 'rad'
        worst = document['max_abs_joint_error_rad'][k]
        within = 'yes' if worst < PAPER_MAX_JOINT_ERROR else 'NO'
        lines.append(f'| {name} | {worst:.4e} {unit} | '
                     f'{document["rms_joint_error_rad"][k]:.4e} {unit} | '
                     f'{PAPER_MAX_JOINT_ERROR} | {within} |')
    lines += ['', f'Workspace error: max {document["max_workspace_error_m"] * 1e3:.4f} mm, '
              f'RMS {document["rms_workspace_error_m"] * 1e3:.4f} mm.']
    if 'max_abs_joint_error_true_rad' in document:
        true = ', '.join(f'{e:.4e}' for e in document['max_abs_joint_error_true_rad'])
        lines += ['', f'True state (simulation): max abs(e) {true}; workspace max '
                  f'{document["max_workspace_error_true_m"] * 1e3:.4f} mm, RMS '
                  f'{document["rms_workspace_error_true_m"] * 1e3:.4f} mm.']
    lines += ['', '## Figures', '',
              '![Figure 5: workspace path](fig5_workspace.png)', '',
              '![Figure 6: joint positions](fig6_joints.png)', '',
              '![Figure 7: tracking errors](fig7_errors.png)', '']
    return '\n'.join(lines)


def write_report(bag: Path, out: Path, run: RunData | None = None) -> dict[str, Any]:
    """Read ``bag``, write the figures, report.md and report.json to ``out``; the metrics.

    ``run``: the bag as :func:`load_run` read it already.
    """
    if run is None:
        run = load_run(bag)
    metrics, extra = run.metrics()
    document = metrics_document(metrics, extra, true_state=bool(run.records.true_q))
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt
    for name, fig in draw_figures(run).items():
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
    (out / 'report.md').write_text(markdown(run, document, bag), encoding='utf-8')
    (out / 'report.json').write_text(json.dumps(document, indent=2) + '\n', encoding='utf-8')
    return document


def main(argv: Sequence[str] | None = None) -> int:
    """Command line of ``anat_report``."""
    parser = argparse.ArgumentParser(prog='anat_report',
                                     description=__doc__.splitlines()[0].strip('`'))
    parser.add_argument('bag', type=Path, help='the bag folder (metadata.yaml inside)')
    parser.add_argument('--out', type=Path, default=None,
                        help='folder for the figures and report.md (default: BAG/../report)')
    args = parser.parse_args(argv)
    out = args.out if args.out is not None else args.bag.resolve().parent / 'report'
    try:
        write_report(args.bag, out)
    except (AnatError, BagError, OSError) as exc:
        print(f'anat_report: {exc}', file=sys.stderr)
        return 2
    print(f'report written to {out / "report.md"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
