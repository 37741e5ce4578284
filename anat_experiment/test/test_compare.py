"""anat_compare: every law under every scenario, deterministic, the graph and the core agree."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from anat_control.laws import LAWS
from anat_experiment.bag import BagReader
from anat_experiment.compare import LAW_ORDER, SCENARIO_NAMES, main

from ros_helpers import new_domain_id

NUMBERS = ('max_joint_error', 'rms_joint_error', 'workspace_rms_mm', 'peak_torque_fraction')


def short_lap(tmp_path: Path) -> Path:
    """A 4 s lap (the default is 16 s) with a short hold at the start corner."""
    path = tmp_path / 'lap.yaml'
    path.write_text(json.dumps({'/**/anat_rectangle_trajectory': {
        'ros__parameters': {'lap_duration': 4.0, 'start_delay': 0.5}}}))
    return path


def cells(out: Path) -> dict[tuple[str, str], dict]:
    """The cells of a run's compare.json by (law, scenario)."""
    data = json.loads((out / 'compare.json').read_text())
    return {(c['law'], c['scenario']): c for c in data['cells']}


def test_every_cell_is_measured_and_the_table_is_the_same_twice(tmp_path):
    """Three laws x five scenarios on a short lap, every cell filled; the noisy ones twice.

    The seeded-noise column (``sensors``) run again gives the same numbers to the bit, so
    the same table (the other columns have no random input).

    Each scenario changes what it should: the heavier plant and the delay raise the
    hierarchical law's error, the noisy encoders its RMS; PD + gravity is the worst law
    on the nominal plant; the model-based laws track within the paper's 0.075 rad where
    the model is right (nominal, sensors, delay) and 10 x worse or more where it is not
    (on this 4 s lap, friction x 2 takes the hierarchical law to 0.11 rad).
    """
    params = short_lap(tmp_path)
    outs = [tmp_path / 'one', tmp_path / 'two']
    assert main(['--offline', '--params', str(params), '--out', str(outs[0])]) == 0
    assert main(['--offline', '--params', str(params), '--scenarios', 'sensors',
                 '--out', str(outs[1])]) == 0
    first, second = cells(outs[0]), cells(outs[1])
    assert set(second) == {(law, 'sensors') for law in LAW_ORDER}
    for key, cell in second.items():  # the noise's seed is fixed: the same numbers
        assert cell == first[key], key
    assert set(LAW_ORDER) == set(LAWS)  # the table covers every law the controller has
    assert set(first) == {(law, s) for law in LAW_ORDER for s in SCENARIO_NAMES}
    for key, cell in first.items():
        for name in NUMBERS:
            assert math.isfinite(cell[name]) and cell[name] > 0.0, (key, name, cell)
        assert cell['ticks'] > 4000 and 0 <= cell['saturated_ticks'] <= cell['ticks'], cell
    h = {s: first['hierarchical', s] for s in SCENARIO_NAMES}
    assert h['mass_1.2']['max_joint_error'] > 1.5 * h['nominal']['max_joint_error']
    assert h['delay_1']['max_joint_error'] > 1.5 * h['nominal']['max_joint_error']
    assert h['sensors']['rms_joint_error'] > h['nominal']['rms_joint_error']
    assert h['friction_2'] != h['nominal']
    nominal = {law: first[law, 'nominal']['max_joint_error'] for law in LAW_ORDER}
    assert nominal['pd_gravity'] > 10 * max(nominal['hierarchical'],
                                            nominal['computed_torque'])
    for law in ('hierarchical', 'computed_torque'):  # the model is right: within the bound
        for s in ('nominal', 'sensors', 'delay_1'):
            assert first[law, s]['max_joint_error'] < 0.075, (law, s)
        for s in ('mass_1.2', 'friction_2'):  # the model is wrong: 10-150 x nominal
            assert first[law, s]['max_joint_error'] > 10 * first[law, 'nominal'][
                'max_joint_error'], (law, s)
    table = (outs[0] / 'compare.md').read_text()
    assert sum(line.startswith('| ') and ' | ' in line for line in table.splitlines()) == 17
    assert (outs[0] / 'compare.png').stat().st_size > 10_000


def test_a_graph_cell_equals_the_core_and_keeps_its_bag(tmp_path):
    """The delay scenario through the ROS graph in lockstep: the core's numbers, a bag.

    The mock plant's ``command_delay`` acts in the graph as in the offline core: the
    cells of two laws agree with ``--offline`` to 1e-9, and the bag holds an
    effort_command for every tick counted.
    """
    params = short_lap(tmp_path)
    subset = ['--laws', 'hierarchical,pd_gravity', '--scenarios', 'delay_1', '--params',
              str(params)]
    assert main([*subset, '--offline', '--out', str(tmp_path / 'core')]) == 0
    assert main([*subset, '--out', str(tmp_path / 'graph'),
                 '--domain-id', str(new_domain_id())]) == 0
    # PD + gravity too: its gains are fixed when the law is made, not at the first state
    # (which the controller node's warm-up would set).
    for law in ('hierarchical', 'pd_gravity'):
        core = cells(tmp_path / 'core')[law, 'delay_1']
        graph = cells(tmp_path / 'graph')[law, 'delay_1']
        for name in NUMBERS:
            assert graph[name] == pytest.approx(core[name], rel=1e-9, abs=1e-12), (law, name)
        assert graph['saturated_ticks'] == core['saturated_ticks']
        assert graph['ticks'] == core['ticks']  # a command in the bag for each tick
    cell = tmp_path / 'graph' / 'cells' / 'hierarchical__delay_1' / 'run'
    with BagReader(cell / 'bag') as reader:
        info = reader.custom_data  # the run's parameters: the cell's law and scenario
    assert info['controller'] == 'hierarchical' and info['command_delay'] == '1', info
    assert (cell / 'fig7_errors.png').stat().st_size > 10_000


def test_unknown_law_or_scenario_is_refused(tmp_path, capsys):
    """A name outside the lists: exit 2 and the valid names, nothing run."""
    assert main(['--offline', '--laws', 'pid', '--out', str(tmp_path)]) == 2
    assert "choose from ['hierarchical', 'computed_torque', 'pd_gravity']" in (
        capsys.readouterr().err)
    assert main(['--offline', '--scenarios', 'nominal,wind', '--out', str(tmp_path)]) == 2
    assert 'wind' in capsys.readouterr().err
    assert not (tmp_path / 'compare.md').exists()
