"""The rclpy-free pieces behind the nodes: reference buffer, loop monitor, parameter files."""

from __future__ import annotations

import ast
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import yaml

from anat_control.controller_node import SPECS as CONTROLLER_SPECS
from anat_control.controller_node import controller_config
from anat_control.ik_node import IK_SPECS, ik_config
from anat_control.reference_buffer import ReferenceBuffer, ReferencePoint
from anat_description.errors import ConfigError, InvalidInput
from anat_description.loop_monitor import LoopMonitor
from anat_description.node_utils import MODEL_SPECS
from anat_description.param_files import node_parameters, read_parameter_file
from anat_hw_bridge.mock_plant_node import SPECS as PLANT_SPECS
from anat_hw_bridge.mock_plant_node import plant_config
from anat_trajectory.rectangle import RectangleConfig, rectangle_config
from anat_trajectory.trajectory_node import SPECS as TRAJECTORY_SPECS

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = {
    'anat_trajectory/config/anat_rectangle_trajectory.yaml':
        ('anat_rectangle_trajectory', TRAJECTORY_SPECS),
    'anat_control/config/anat_ik.yaml': ('anat_ik', {**MODEL_SPECS, **IK_SPECS}),
    'anat_control/config/anat_controller.yaml': ('anat_controller', CONTROLLER_SPECS),
    'anat_hw_bridge/config/anat_mock_plant.yaml': ('anat_mock_plant', PLANT_SPECS),
}


def point(t_ns: int, value: float) -> ReferencePoint:
    """A reference point whose q, v, a all equal ``value``."""
    return ReferencePoint(t_ns, np.full(2, value), np.full(2, value), np.full(2, value))


def test_buffer_interpolates_between_points():
    """Between two points the reference is their linear interpolation."""
    buffer = ReferenceBuffer(timeout_ns=10)
    buffer.add(point(100, 1.0))
    buffer.add(point(200, 3.0))
    np.testing.assert_allclose(buffer.at(150).q, 2.0)
    np.testing.assert_allclose(buffer.at(200).a, 3.0)
    assert buffer.at(50) is None  # before the reference began


def test_buffer_times_out_beyond_the_newest_point():
    """Shortly after the newest point it holds that point; past the timeout there is none."""
    buffer = ReferenceBuffer(timeout_ns=50)
    buffer.add(point(100, 1.0))
    np.testing.assert_allclose(buffer.at(140).q, 1.0)
    assert buffer.at(151) is None
    assert buffer.covers(100) and not buffer.covers(101)


def test_buffer_prunes_and_refuses_nan():
    """Old points go, one stays for interpolation; a non-finite point is refused."""
    buffer = ReferenceBuffer(timeout_ns=10, keep_ns=100)
    for t in range(0, 1000, 10):
        buffer.add(point(t, float(t)))
    buffer.prune(990)
    assert len(buffer) == 11 and buffer.at(890) is not None
    with pytest.raises(InvalidInput, match='non-finite q'):
        buffer.add(ReferencePoint(5, np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2)))


def test_loop_monitor_reports_rate_jitter_and_overruns():
    """Ticks every 1 ms with one 3 ms gap: 1 overrun, rate near 1 kHz, max period 3 ms."""
    monitor = LoopMonitor(1e-3)
    t = 0.0
    for k in range(1000):
        t += 3e-3 if k == 500 else 1e-3
        monitor.tick(t)
    report = monitor.report()
    assert report.overruns == 1
    assert report.period_max_s == pytest.approx(3e-3)
    assert report.rate_hz == pytest.approx(999 / (t - 1e-3), rel=1e-9)
    assert report.period_std_s > 0.0
    assert monitor.report().ticks == 0  # a new window starts empty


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


@pytest.mark.parametrize('config', sorted(CONFIGS))
def test_shipped_config_lists_every_parameter_with_its_default(config):
    """Each node's config/ YAML loads, names every declared parameter, at its default."""
    node, specs = CONFIGS[config]
    values = node_parameters(read_parameter_file(ROOT / config), node)
    assert set(values) == set(specs)
    for name, (default, _) in specs.items():
        assert values[name] == default, name


def test_shipped_configs_build_valid_configs():
    """The shipped values build the nodes' validated configs."""
    load = {node: node_parameters(read_parameter_file(ROOT / path), node)
            for path, (node, _) in CONFIGS.items()}
    assert controller_config(load['anat_controller'], 5).gains.kp[0] == 80.0
    assert ik_config(load['anat_ik']).joint_weights is None
    assert plant_config(load['anat_mock_plant']).encoder_resolution is None
    assert rectangle_config(load['anat_rectangle_trajectory']) == RectangleConfig()


def test_launch_file_names_real_executables_and_configs():
    """The launch file starts executables that exist, with config files that exist."""
    tree = ast.parse((ROOT / 'anat_control/launch/anat_experiment.launch.py').read_text())
    nodes = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, 'id', '') == 'Node':
            kw = {k.arg: k.value.value for k in call.keywords
                  if isinstance(k.value, ast.Constant)}
            nodes.append((kw['package'], kw['executable'], kw['name']))
    assert len(nodes) == 4
    for package, executable, name in nodes:
        scripts = [ep.name for ep in metadata.distribution(package).entry_points
                   if ep.group == 'console_scripts']
        assert executable in scripts, (package, executable)
        assert (ROOT / package / 'config' / f'{name}.yaml').is_file()

