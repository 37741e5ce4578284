"""One declarative parameter spec per node: the shipped YAML, README and configs follow it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from anat_bringup.param_docs import DOCUMENTED, PARAMETERS_DOC, config_files, parameters_doc
from anat_control.controller_params import CONTROLLER_SPEC
from anat_control.ik_params import IK_SPEC
from anat_description.errors import ConfigError
from anat_hw_bridge.mock_plant_params import MOCK_PLANT_SPEC
from anat_ros_util.param_files import node_parameters, read_parameter_file
from anat_ros_util.params import NodeSpec, ParamSpec, yaml_value
from anat_trajectory.rectangle import RectangleConfig
from anat_trajectory.trajectory_params import TRAJECTORY_SPEC

ROOT = Path(__file__).resolve().parent.parent


def test_parameter_file_merges_wildcards_and_namespaces(tmp_path):
    """/** applies to all, /**/node to that node anywhere, /ns/node only in /ns."""
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'use_sim_time': True, 'rate': 1.0}},
        '/**/anat_controller': {'ros__parameters': {'rate': 2.0, 'gains': {'kp': 3.0}}},
        '/anat1/anat_controller': {'ros__parameters': {'rate': 4.0}},
    }))
    files = read_parameter_file(path)
    assert node_parameters(files, 'anat_controller') == {'use_sim_time': True, 'rate': 2.0,
                                                         'gains.kp': 3.0}
    assert node_parameters(files, 'anat_controller', '/anat1')['rate'] == 4.0
    assert node_parameters(files, 'anat_ik', '/anat1') == {'use_sim_time': True, 'rate': 1.0}


def test_bad_parameter_file_is_refused(tmp_path):
    """A file without ros__parameters is refused with its name."""
    path = tmp_path / 'bad.yaml'
    path.write_text('anat_controller: {kp: 1}\n')
    with pytest.raises(ConfigError, match="needs a 'ros__parameters' mapping"):
        read_parameter_file(path)


@pytest.mark.parametrize('path', sorted(config_files(ROOT)), ids=lambda p: p.name)
def test_shipped_config_is_the_spec(path):
    """Each node's config/ YAML is exactly what its spec produces (run make params)."""
    assert path.read_text(encoding='utf-8') == config_files(ROOT)[path]


def test_the_parameter_tables_are_the_specs():
    """docs/parameters.md is exactly what the specs produce (make params); README links it."""
    tables = (ROOT / PARAMETERS_DOC).read_text(encoding='utf-8')
    assert tables == parameters_doc()
    for node in DOCUMENTED:
        for spec in node.spec.params:
            assert f'| `{spec.name}` |' in tables
    assert '(docs/parameters.md)' in (ROOT / 'README.md').read_text(encoding='utf-8')


@pytest.mark.parametrize('node', DOCUMENTED, ids=lambda n: n.name)
def test_shipped_config_loads_back_to_the_defaults(node):
    """The YAML parses back (as rcl would read it) to every parameter at its default."""
    path = ROOT / node.package / 'config' / f'{node.name}.yaml'
    values = node_parameters(read_parameter_file(path), node.name)
    assert values == node.spec.defaults()
    for spec in node.spec.params:
        assert type(values[spec.name]) is type(spec.default), spec.name


def test_shipped_values_build_valid_configs():
    """The defaults build the nodes' validated configs, with the paper's gains."""
    assert CONTROLLER_SPEC.config().for_joints(5).gains.kp[0] == 80.0
    assert IK_SPEC.config().ik.joint_weights is None
    assert MOCK_PLANT_SPEC.config().plant.encoder_resolution is None
    assert TRAJECTORY_SPEC.config().rectangle == RectangleConfig(t_start=1.0)


def test_range_is_checked_from_the_spec():
    """A value outside a spec's range is refused with the name, value and range."""
    with pytest.raises(ConfigError, match=r'rate = 0.0 must be within \[1, 10000\]'):
        CONTROLLER_SPEC.config({'rate': 0.0})
    with pytest.raises(ConfigError, match=r'mass_scale = -1.0 must be within \[0.01, 100\]'):
        MOCK_PLANT_SPEC.config({'mass_scale': -1.0})
    with pytest.raises(ConfigError, match='kp\\[2\\] = -1.0 must be > 0'):
        CONTROLLER_SPEC.config({'kp': [80.0, 35.0, -1.0, 25.0, 20.0]})


@pytest.mark.parametrize('values, message', [
    ({'command_timeout': 0.0}, r'command_timeout = 0.0 must be within'),
    ({'rate': 10.0, 'command_timeout': 0.1}, r'command_timeout = 0.1 s must be at least two '
     r'periods \(2 / rate = 0.2 s\)'),
    ({'on_command_loss': 'coast'}, r"on_command_loss = 'coast' must be one of \['hold', "
     r"'brake', 'zero'\]"),
    ({'stamp_tolerance': 0.0}, r'stamp_tolerance = 0.0 must be within'),
    ({'hold_bandwidth': 0.0}, r'hold_bandwidth = 0.0 must be within'),
])
def test_plant_watchdog_settings_are_checked_against_each_other(values, message):
    """A timeout of 0, one shorter than two periods, an unknown reaction: refused."""
    with pytest.raises(ConfigError, match=message):
        MOCK_PLANT_SPEC.config(values)


@pytest.mark.parametrize('values, message', [
    ({'state_timeout': 0.0}, r'state_timeout = 0.0 must be within'),
    ({'rate': 10.0, 'state_timeout': 0.05}, r'state_timeout = 0.05 s must be at least two '
     r'periods \(2 / rate = 0.2 s\)'),
    ({'stamp_tolerance': 0.0}, r'stamp_tolerance = 0.0 must be within'),
])
def test_controller_watchdog_settings_are_checked_against_each_other(values, message):
    """A state timeout of 0 or shorter than two periods, no stamp tolerance: refused."""
    with pytest.raises(ConfigError, match=message):
        CONTROLLER_SPEC.config(values)


def test_unknown_names_are_ignored_and_known_ones_override():
    """resolve() keeps the node's own names only (use_sim_time is rclpy's)."""
    values = IK_SPEC.resolve({'kp': 10.0, 'use_sim_time': True, 'rate': 5.0})
    assert values['kp'] == 10.0 and 'use_sim_time' not in values and 'rate' not in values


def test_live_parameters_are_the_gains_and_timeouts():
    """Structural parameters are read-only; the controller's gains and timeouts are live."""
    assert set(CONTROLLER_SPEC.live) == {'kp', 'kd', 'reference_timeout', 'state_timeout'}
    assert not MOCK_PLANT_SPEC.live and not TRAJECTORY_SPEC.live


def test_a_spec_refuses_bad_declarations():
    """A duplicate name, a default outside its range or an untyped default is refused."""
    with pytest.raises(ConfigError, match='named twice'):
        NodeSpec('n', 't', (ParamSpec('a', 1.0, 'x'), ParamSpec('a', 2.0, 'y')), dict)
    with pytest.raises(ConfigError, match='must be within'):
        ParamSpec('rate', 0.0, 'x', 1.0, 2.0)
    with pytest.raises(ConfigError, match='no ROS type'):
        ParamSpec('p', None, 'x')


@pytest.mark.parametrize('value', [1e-06, 0.0005, 2.5, -3.0, 1e20, 7, True, 'a "q"',
                                   [0.0, 1e-9], ['joint6']])
def test_yaml_values_read_back_the_same(value):
    """yaml_value writes what a YAML 1.1 reader reads back with the same type and value."""
    back = yaml.safe_load(f'x: {yaml_value(value)}')['x']
    assert back == value and type(back) is type(value)
