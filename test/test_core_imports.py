"""The math cores import neither rclpy nor message packages (pure core, thin node)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CORES = [
    'anat_description/anat_description/errors.py',
    'anat_description/anat_description/validation.py',
    'anat_description/anat_description/parameters.py',
    'anat_description/anat_description/model.py',
    'anat_description/anat_description/urdf_builder.py',
    'anat_description/anat_description/loop_monitor.py',
    'anat_description/anat_description/param_files.py',
    'anat_trajectory/anat_trajectory/rectangle.py',
    'anat_control/anat_control/ik.py',
    'anat_control/anat_control/hierarchical.py',
    'anat_control/anat_control/laws.py',
    'anat_control/anat_control/metrics.py',
    'anat_control/anat_control/benchmark.py',
    'anat_control/anat_control/reference_buffer.py',
    'anat_control/anat_control/simulation.py',
    'anat_hw_bridge/anat_hw_bridge/plant.py',
]


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split('.')[0])
    return names


@pytest.mark.parametrize('core', CORES)
def test_core_imports_no_ros(core):
    """A core module imports no rclpy and no *_msgs package."""
    ros = {m for m in imported_modules(ROOT / core) if m == 'rclpy' or m.endswith('_msgs')}
    assert not ros, f'{core} imports {sorted(ros)}'


def is_ros_adapter(path: Path) -> bool:
    """Nodes, command-line front ends and the node toolbox may import rclpy."""
    return path.name.endswith(('_node.py', '_cli.py')) or path.name == 'node_utils.py'


def test_every_non_node_module_is_listed():
    """Every package module that is not a ROS adapter is in CORES: none escapes the check."""
    found = {str(p.relative_to(ROOT)) for p in ROOT.glob('anat_*/anat_*/*.py')
             if p.name != '__init__.py' and not is_ros_adapter(p)}
    assert found == set(CORES)
