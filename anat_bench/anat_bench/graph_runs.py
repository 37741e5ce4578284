"""Sections 2-5 of the benchmark: the middleware ping-pong and the graph's runs.

Real time at 1 kHz, the highest rate per layout, lockstep speed; each run a process on
its own ROS domain.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from anat_bringup.graph import LAYOUTS

ON_TIME_FLOOR = 0.995  # composed, 1 kHz
P99_FLOOR_MS = 1.0
LOCKSTEP_FLOOR = 1.0  # composed, simulated s per wall s
#: composed with the run's default recording (the bag), simulated s per wall s
RECORDED_LOCKSTEP_FLOOR = 1.5
#: [rad] composed at 1 kHz in real time: the paper's hardware bound on every joint
TRACKING_FLOOR_RAD = 0.075


class Domains:
    """A fresh ROS_DOMAIN_ID per run, so that runs never see each other."""

    def __init__(self) -> None:
        """Start from a pid-based offset."""
        self.next = 110 + os.getpid() % 60

    def env(self) -> dict[str, str]:
        """The environment of one run: localhost only, its own domain."""
        self.next = 110 + (self.next - 109) % 120
        return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                'ROS_DOMAIN_ID': str(self.next), 'PYTHONUNBUFFERED': '1'}


def run_json(args: list[str], env: dict[str, str], timeout: float) -> dict[str, Any]:
    """Run ``python -m args`` and return the JSON it printed last; {'error'} on failure."""
    try:
        result = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                                timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {'error': f'timed out after {timeout:g} s'}
    lines = [line for line in result.stdout.splitlines() if line.startswith('{')]
    if result.returncode != 0 or not lines:
        return {'error': (result.stderr or result.stdout)[-500:]}
    return json.loads(lines[-1])


#: The layouts the ping-pong has: both nodes in one process, or one each.
PINGPONG_LAYOUTS = ('composed', 'processes')


def run_pingpong(quick: bool, domains: Domains, layouts: Sequence[str] = LAYOUTS
                 ) -> list[dict[str, Any]]:
    """Section 2, for those of ``layouts`` it has (the quick variant: EventsExecutor only)."""
    seconds = 1.5 if quick else 5.0
    out = []
    for layout in (layout for layout in PINGPONG_LAYOUTS if layout in layouts):
        for executor in (('events',) if quick else ('events', 'single')):
            out.append(run_json(['anat_bench.pingpong_cli', '--layout', layout,
                                 '--executor', executor, '--seconds', str(seconds)],
                                domains.env(), 60.0 + seconds))
    return out


def lap_file(folder: Path, lap: float) -> Path:
    """A parameter file with a shorter lap and start delay."""
    path = folder / f'lap_{lap:g}.yaml'
    path.write_text(yaml.safe_dump({'/**/anat_rectangle_trajectory': {'ros__parameters': {
        'lap_duration': lap, 'start_delay': 0.5}}}), encoding='utf-8')
    return path


def experiment(folder: Path, domains: Domains, mode: str, layout: str, rate: float,
               lap: float, *extra: str, bag: bool = False) -> dict[str, Any]:
    """One ``anat_experiment`` run (``extra``: more options); its metrics.json, or {'error'}.

    Without ``bag`` (``--no-bag``): the figures are those of the loop alone; a recorder
    in real time takes a share of the same two cores. With it, the run records its
    default bag, as ``make run`` does.
    """
    out = folder / '_'.join((mode, layout, f'{rate:g}', *(e.strip('-') for e in extra),
                             *(['bag'] if bag else [])))
    args = ['anat_experiment.experiment_cli', '--mode', mode, '--layout', layout, '--rate',
            str(rate), '--laps', '1', '--params', str(lap_file(folder, lap)), '--out', str(out),
            *([] if bag else ['--no-bag']), *extra]
    env = domains.env()
    try:
        result = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                                timeout=120.0 + 5 * lap, env=env)
    except subprocess.TimeoutExpired:
        return {'error': 'timed out'}
    metrics = out / 'metrics.json'
    if result.returncode != 0 or not metrics.exists():
        return {'error': result.stderr[-500:]}
    return json.loads(metrics.read_text(encoding='utf-8'))


def loop_figures(metrics: dict[str, Any]) -> dict[str, Any]:
    """The loop part of a real-time run's metrics."""
    if 'error' in metrics:
        return metrics
    return {**metrics.get('loop', {}), 'ticks_recorded': metrics['ticks'],
            'ticks_expected': metrics['expected_ticks'], 'cpu': metrics['cpu_fraction'],
            'max_joint_error_rad': max(metrics['max_abs_joint_error_rad'])}


#: The quick variant's closed loop runs at this rate [Hz], not 1 kHz: it is a smoke test
#: of the machinery on whatever machine runs it, and one process per node at 1 kHz
#: starves the reference pipeline of a slow 2-core machine (the controller then holds
#: the whole run and there is no tracking to measure).
QUICK_LOOP_RATE = 250.0
#: [s] The quick variant's lap (after a 0.5 s start delay): about the shortest within the
#: joint limits (the IK refuses a 1.5 s lap before motion).
QUICK_LAP = 2.0


def run_loop(quick: bool, folder: Path, domains: Domains, layouts: Sequence[str] = LAYOUTS
             ) -> dict[str, Any]:
    """Section 3, per layout (at QUICK_LOOP_RATE in the quick variant)."""
    lap, rate = (QUICK_LAP, QUICK_LOOP_RATE) if quick else (8.0, 1000.0)
    return {layout: {**loop_figures(experiment(folder, domains, 'realtime', layout, rate,
                                               lap)), 'rate_hz': rate}
            for layout in layouts}


def run_rates(quick: bool, folder: Path, domains: Domains, layouts: Sequence[str] = LAYOUTS,
              loop: dict[str, Any] | None = None) -> dict[str, Any]:
    """Section 4: the highest rate of a sweep with < 1 % of the periods missed.

    The quick variant's sweep is one rate, QUICK_LOOP_RATE: section 3's run of the
    layout when ``loop`` holds it (the quick loop runs at that rate), else a run of its
    own.
    """
    rates = (QUICK_LOOP_RATE,) if quick else (500.0, 750.0, 1000.0, 1250.0, 1500.0, 2000.0)
    lap = QUICK_LAP if quick else 2.0
    out: dict[str, Any] = {}
    for layout in layouts:
        sweep = {}
        for rate in rates:
            done = (loop or {}).get(layout, {})
            figures = (done if quick and done.get('rate_hz') == rate else loop_figures(
                experiment(folder, domains, 'realtime', layout, rate, lap)))
            sweep[f'{rate:g}'] = figures.get('on_time_fraction')
        held = [float(r) for r, f in sweep.items() if f is not None and f >= 0.99]
        out[layout] = {'on_time_by_rate': sweep, 'highest_rate_hz': max(held, default=None)}
    return out


def run_lockstep(quick: bool, folder: Path, domains: Domains,
                 layouts: Sequence[str] = LAYOUTS) -> dict[str, Any]:
    """Section 5, per layout, and 'composed_recorded': composed with the default bag."""
    lap = QUICK_LAP if quick else 8.0
    out = {}
    for layout in (*layouts, 'composed_recorded'):
        recorded = layout == 'composed_recorded'
        metrics = experiment(folder, domains, 'lockstep', 'composed' if recorded else layout,
                             1000.0, lap, bag=recorded)
        out[layout] = metrics if 'error' in metrics else {
            'real_time_factor': metrics['real_time_factor'], 'cpu': metrics['cpu_fraction'],
            'ticks': metrics['ticks'], 'expected_ticks': metrics['expected_ticks']}
    return out


def stop_process(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """SIGTERM, then SIGKILL after ``timeout`` [s]; waits for it."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


