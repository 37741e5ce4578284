"""Pure cores and one-way package arrows, checked on the imports of every module."""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

from anat_bringup.package_map import floors as package_floors
from anat_bringup.package_map import import_graph, reachable, reduced, svg

ROOT = Path(__file__).resolve().parent.parent
#: Which workspace packages each package may import: the arrows run one way.
ALLOWED = {
    'anat_description': set(),
    'anat_ros_util': {'anat_description'},
    'anat_trajectory': {'anat_description', 'anat_ros_util'},
    'anat_control': {'anat_description', 'anat_ros_util'},
    'anat_hw_bridge': {'anat_description', 'anat_ros_util'},
    'anat_viz': {'anat_description', 'anat_ros_util'},
    'anat_bringup': {'anat_description', 'anat_ros_util', 'anat_trajectory', 'anat_control',
                     'anat_hw_bridge', 'anat_viz'},
    'anat_experiment': {'anat_description', 'anat_ros_util', 'anat_trajectory',
                        'anat_control', 'anat_hw_bridge', 'anat_viz', 'anat_bringup'},
    'anat_bench': {'anat_description', 'anat_ros_util', 'anat_trajectory', 'anat_control',
                   'anat_hw_bridge', 'anat_viz', 'anat_bringup', 'anat_experiment'},
}
#: The toolbox's rclpy adapters; every other module outside nodes and CLIs is pure.
ROS_TOOLBOX = {'qos.py', 'node_params.py', 'diagnostics.py', 'node_main.py', 'executors.py'}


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


def modules(package: str) -> list[Path]:
    """The Python modules of a package (its launch files included)."""
    return sorted([*(ROOT / package / package).glob('*.py'),
                   *(ROOT / package / 'launch').glob('*.py')])


def is_ros_adapter(path: Path) -> bool:
    """Nodes, command-line front ends, launch files and the toolbox's adapters."""
    return (path.name.endswith(('_node.py', '_cli.py', '.launch.py'))
            or (path.parent.name == 'anat_ros_util' and path.name in ROS_TOOLBOX))


CORES = [p for package in ALLOWED for p in modules(package) if not is_ros_adapter(p)]


@pytest.mark.parametrize('core', CORES, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_imports_no_ros(core):
    """A core module imports no rclpy, launch or *_msgs package."""
    ros = {m for m in imported_modules(core)
           if m in ('rclpy', 'launch', 'launch_ros') or m.endswith(('_msgs', '_interfaces'))}
    assert not ros, f'{core} imports {sorted(ros)}'


def test_the_cores_are_the_expected_ones():
    """The math, the policies and the specs are among the pure modules checked above."""
    names = {p.name for p in CORES}
    assert {'ik.py', 'hierarchical.py', 'laws.py', 'tick_policy.py', 'plant.py',
            'plant_policy.py', 'rectangle.py', 'model.py', 'params.py', 'graph.py',
            'simulation.py', 'controller_params.py', 'mock_plant_params.py'} <= names


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_package_arrows_run_one_way(package):
    """No arrow from control to hw_bridge, none into anat_bringup, description imports none."""
    ours = set(ALLOWED)
    for path in modules(package):
        used = (imported_modules(path) & ours) - {package}
        assert used <= ALLOWED[package], f'{path.relative_to(ROOT)} imports {sorted(used)}'


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_package_xml_declares_what_it_imports(package):
    """Each package.xml names the workspace packages its modules import, and no more."""
    declared = {d.name for d in parse_package(str(ROOT / package / 'package.xml')).exec_depends}
    used = set()
    for path in modules(package):
        used |= (imported_modules(path) & set(ALLOWED)) - {package}
    assert declared & set(ALLOWED) == used


def package_tests(package: str) -> list[Path]:
    """The Python files of a package's own test/ folder."""
    return sorted((ROOT / package / 'test').glob('*.py'))


@pytest.mark.parametrize('package', sorted(ALLOWED))
def test_package_tests_import_only_the_package_and_its_dependencies(package):
    """A package's tests import it and what its package.xml names (exec or test), no more.

    So `colcon test` of one package, which sees only its dependencies, can run them.
    """
    pkg = parse_package(str(ROOT / package / 'package.xml'))
    declared = {d.name for d in pkg.exec_depends + pkg.test_depends} | {package}
    assert package_tests(package), f'{package}/test holds no test'
    for path in package_tests(package):
        used = imported_modules(path) & set(ALLOWED)
        assert used <= declared, f'{path.relative_to(ROOT)} imports {sorted(used - declared)}'


def test_the_root_suite_spans_packages():
    """Root test/ keeps what spans packages: the imports, packaging, specs, the MCU suite.

    And the interface packages third_party/ generates, which no package of ours owns.
    """
    names = {p.name for p in (ROOT / 'test').glob('test_*.py')}
    assert names == {'test_core_imports.py', 'test_packaging.py', 'test_params.py',
                     'test_mcu_conformance.py', 'test_mcu_emulator.py', 'test_firmware.py',
                     'test_interfaces.py'}


def test_description_has_no_middleware_dependency():
    """anat_description's package.xml names no rclpy and no message package."""
    pkg = parse_package(str(ROOT / 'anat_description/package.xml'))
    names = {d.name for d in pkg.exec_depends + pkg.build_depends}
    assert not {n for n in names if n == 'rclpy' or n.endswith(('_msgs', '_interfaces'))}


def test_description_loads_where_rclpy_cannot_be_imported():
    """In a process where importing rclpy or any message package fails, the model loads."""
    script = textwrap.dedent("""
        import importlib.abc, sys

        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                top = name.split('.')[0]
                if top in ('rclpy', 'launch', 'launch_ros') or top.endswith('_msgs'):
                    raise ImportError(f'{name} is blocked in this test')
                return None

        sys.meta_path.insert(0, Block())
        try:
            import rclpy  # noqa: F401
        except ImportError:
            pass
        else:
            raise SystemExit('the block does not work')
        import numpy as np
        import anat_description
        from anat_description.urdf_builder import make_urdf
        anat = anat_description.load_model()
        print(anat.joint_names, anat.tool_position(anat.model.createData(), anat.neutral()))
        print(len(make_urdf(anat_description.AnatParameters())))
        print(sorted(m for m in sys.modules if m.startswith('rclpy')))
    """)
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "'joint1'" in lines[0] and lines[-1] == '[]'


def test_the_package_picture_is_the_code_and_points_one_way():
    """docs/packages.svg is drawn from today's imports; each import goes a floor down."""
    graph = import_graph(ROOT)
    assert set(graph) == set(ALLOWED)
    floor = package_floors(graph)
    for package, deps in graph.items():
        assert deps <= ALLOWED[package], package
        assert all(floor[package] > floor[dep] for dep in deps), (package, floor)
    drawn = reduced(graph)
    assert all(reachable(drawn, p) == reachable(graph, p) for p in graph)  # nothing lost
    assert (ROOT / 'docs' / 'packages.svg').read_text(encoding='utf-8') == svg(graph), (
        'docs/packages.svg is not the code: run make docs')


#: What the project's history sounds like; it belongs in commit messages, not in the tree.
HISTORY_PHRASES = ('earlier version', 'CI run', 'once, on this machine', 'a CI machine',
                   'in CI', 'seen here', 'before the split')


def test_readme_docs_code_and_tests_tell_no_incident_stories():
    """README, docs, code and tests state rules and reasons, not what happened once."""
    tracked = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                             timeout=60, check=True).stdout.split()
    this = Path(__file__).resolve().relative_to(ROOT).as_posix()
    found = []
    for name in tracked:
        if name == this or not name.endswith(('.py', '.md', '.c', '.h', '.S', '.yaml')):
            continue
        text = (ROOT / name).read_text(encoding='utf-8', errors='replace')
        found += [f'{name}: {p!r}' for p in HISTORY_PHRASES if p.lower() in text.lower()]
    assert not found, found
