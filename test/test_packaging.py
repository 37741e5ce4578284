"""The workspace builds and tests with colcon, so `ros2 run` on a Jazzy install finds it."""

from __future__ import annotations

import ast
import json
import os
import shlex
import subprocess
import sys
import sysconfig
from importlib import metadata
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

#: One worker runs this module's tests: they share its module fixtures.
pytestmark = pytest.mark.xdist_group('packaging')

ROOT = Path(__file__).resolve().parent.parent
#: Commands of the system that are another Python, left off the clean PATH.
OTHER_PYTHONS = ('python', 'pip', 'pydoc', '2to3', 'idle', 'pyvenv')
PACKAGES = ('anat_description', 'anat_ros_util', 'anat_trajectory', 'anat_control',
            'anat_hw_bridge', 'anat_viz', 'anat_bringup', 'anat_experiment', 'anat_bench')


def console_scripts(package: str) -> list[str]:
    """Executable names the installed distribution ``package`` declares."""
    return [ep.name for ep in metadata.distribution(package).entry_points
            if ep.group == 'console_scripts']


def clean_interpreter(folder: Path) -> Path:
    """A Python that sees the venv's dependencies but none of the workspace's packages.

    A venv of the same base interpreter whose site-packages links every entry of this
    venv's but the workspace's own (``anat_*`` metadata and the editable ``__editable__``
    paths into the checkout), and whose lib/ and share/ link this venv's (the ROS
    libraries the wheels load from there). The workspace is importable only from an
    install's setup.bash, as on a machine where it was built with colcon.
    """
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(folder)], check=True,
                   timeout=120, env={**os.environ, 'PYTHONPATH': ''})
    site = Path(sysconfig.get_paths()['purelib'])
    clean_site = folder / site.relative_to(sys.prefix)
    for entry in site.iterdir():
        if not entry.name.startswith(('__editable__', 'anat_')):
            (clean_site / entry.name).symlink_to(entry)
    venv = Path(sys.prefix)
    for entry in (venv / 'lib').iterdir():
        if not (folder / 'lib' / entry.name).exists():
            (folder / 'lib' / entry.name).symlink_to(entry)
    if (venv / 'share').is_dir():
        (folder / 'share').symlink_to(venv / 'share')
    for tool in (venv / 'bin').iterdir():  # ruff for the lint tests; none of the workspace's
        if not tool.name.startswith(('anat_', 'python', 'activate', 'Activate')):
            if not (folder / 'bin' / tool.name).exists():
                (folder / 'bin' / tool.name).symlink_to(tool)
    # The system's commands for the shell and setup.bash, without its other Pythons.
    tools = folder / 'tools'
    tools.mkdir()
    for system in (Path('/usr/bin'), Path('/bin')):
        for tool in system.iterdir():
            if not tool.name.startswith(OTHER_PYTHONS) and not (tools / tool.name).exists():
                (tools / tool.name).symlink_to(tool)
    return folder / 'bin' / 'python'


def clean_env(python: Path) -> dict[str, str]:
    """A new user's environment: that interpreter the only Python on PATH, no checkout."""
    tools = python.parents[1] / 'tools'
    return {'HOME': str(python.parents[2]), 'PATH': f'{python.parent}:{tools}',
            'LANG': 'C.UTF-8', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': '97', 'MPLBACKEND': 'Agg'}


def colcon(base: Path, python: Path, verb: str, *extra: str) -> subprocess.CompletedProcess:
    """Run ``colcon VERB`` with ``python`` on the workspace, its folders under ``base``.

    Its temporary folder is its own (``base/tmp``), as on a new user's machine: the
    tests ``colcon test`` runs take their share of the machine there, not in this
    suite's locks (a starved test waiting for this one would keep them waiting).
    """
    tmp = base / 'tmp'
    tmp.mkdir(exist_ok=True)
    result = subprocess.run(
        [str(python), '-c', 'import sys; from colcon_core.command import main; '
         'sys.exit(main())', '--log-base', str(base / 'log'), verb, '--base-paths', str(ROOT),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         *extra], cwd=base, capture_output=True, text=True, timeout=300,
        env={**clean_env(python), 'COLCON_HOME': str(base / 'home'), 'TMPDIR': str(tmp)})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result


def sourced(base: Path, python: Path, command: str, timeout: float = 120.0
            ) -> subprocess.CompletedProcess:
    """``command`` in bash after ``source install/setup.bash``, in the clean environment."""
    return subprocess.run(['bash', '-c', f'source install/setup.bash && {command}'],
                          cwd=base, capture_output=True, text=True, timeout=timeout,
                          env=clean_env(python))


@pytest.fixture(scope='module')
def clean_python(tmp_path_factory) -> Path:
    """The interpreter of :func:`clean_interpreter`."""
    return clean_interpreter(tmp_path_factory.mktemp('venv') / 'clean')


@pytest.fixture(scope='module')
def colcon_base(tmp_path_factory, clean_python) -> Path:
    """Build every package with colcon, by the clean interpreter; return the folder."""
    base = tmp_path_factory.mktemp('colcon')
    colcon(base, clean_python, 'build')
    return base


@pytest.fixture(scope='module')
def colcon_install(colcon_base) -> Path:
    """The install/ folder of the colcon build."""
    return colcon_base / 'install'


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_is_format3_with_ament_python(package):
    """Each package.xml parses as format 3 and declares the ament_python build type."""
    pkg = parse_package(str(ROOT / package / 'package.xml'))
    assert pkg.package_format == 3
    assert pkg.name == package
    assert pkg.get_build_type() == 'ament_python'


@pytest.mark.parametrize('package', PACKAGES)
def test_colcon_install_layout(colcon_install, package):
    """Each package has its ament index marker and its executables in lib/<pkg>/."""
    marker = colcon_install / package / 'share/ament_index/resource_index/packages' / package
    assert marker.is_file()
    assert (colcon_install / package / 'share' / package / 'package.xml').is_file()
    for exe in console_scripts(package):
        path = colcon_install / package / 'lib' / package / exe
        assert path.is_file() and os.access(path, os.X_OK), path


def test_urdf_installed_to_share(colcon_install):
    """The robot model is installed where robot_state_publisher users look for it."""
    urdf = colcon_install / 'anat_description/share/anat_description/urdf/anat.urdf'
    assert urdf.read_text(encoding='utf-8').startswith('<?xml')


def test_launch_and_configs_installed_to_share(colcon_install):
    """The launch file and every node's config YAML are where ros2 launch looks."""
    share = colcon_install / 'anat_bringup/share/anat_bringup'
    assert (share / 'launch/anat_experiment.launch.py').is_file()
    assert (share / 'config/mismatch_and_sensors.yaml').is_file()
    assert (share / 'config/anat.rviz').is_file()
    for package, node in (('anat_control', 'anat_controller'), ('anat_control', 'anat_ik'),
                          ('anat_hw_bridge', 'anat_mock_plant'),
                          ('anat_trajectory', 'anat_rectangle_trajectory'),
                          ('anat_viz', 'anat_state_publisher')):
        assert (colcon_install / package / 'share' / package / 'config' /
                f'{node}.yaml').is_file()


def test_the_discovery_profiles_are_installed_and_found(colcon_base, clean_python):
    """Fast DDS's profiles come with anat_ros_util: beside its module, and in share/.

    From the install, sourced only, ``use_discovery_profile`` names an existing file
    (the one a node loads before ``rclpy.init``) for LOCALHOST and for SUBNET.
    """
    share = colcon_base / 'install/anat_ros_util/share/anat_ros_util'
    for name in ('fastdds_profile.xml', 'fastdds_localhost_profile.xml'):
        assert (share / name).read_text(encoding='utf-8').startswith('<?xml'), name
    script = ('import os, pathlib; from anat_ros_util.discovery import use_discovery_profile; '
              "paths = [use_discovery_profile({'ROS_AUTOMATIC_DISCOVERY_RANGE': r}, "
              "pathlib.Path('/')) for r in ('LOCALHOST', 'SUBNET')]; "
              'print([p for p in paths if p and os.path.isfile(p)])')
    result = sourced(colcon_base, clean_python, f'python3 -c {shlex.quote(script)}')
    assert result.returncode == 0, result.stdout + result.stderr
    found = ast.literal_eval(result.stdout.strip().splitlines()[-1])
    assert [Path(p).name for p in found] == ['fastdds_localhost_profile.xml',
                                             'fastdds_profile.xml'], found
    assert all(str(colcon_base / 'install') in p for p in found), found


def test_colcon_test_runs_each_packages_lint_test(colcon_base, clean_python):
    """`colcon test` runs a test in every package (here its ruff test) and all pass."""
    colcon(colcon_base, clean_python, 'test', '--pytest-args', '-k', 'lint')
    for package in PACKAGES:
        report = (colcon_base / 'build' / package / 'pytest.xml').read_text(encoding='utf-8')
        assert 'tests="1"' in report and 'failures="0"' in report and 'errors="0"' in report


def test_executable_names_are_unique():
    """No two packages declare the same executable (they share the venv's bin/)."""
    names = [exe for package in PACKAGES for exe in console_scripts(package)]
    assert len(names) == len(set(names)), names
    assert {'anat_urdf', 'anat_offline_sim'} <= set(names)


def test_the_clean_interpreter_does_not_see_the_checkout(clean_python):
    """The packaging tests' interpreter imports rclpy and pinocchio, no workspace package."""
    result = subprocess.run([str(clean_python), '-c', 'import rclpy, pinocchio\n'
                             'import importlib.util as u\n'
                             f'print([p for p in {PACKAGES!r} if u.find_spec(p)])'],
                            capture_output=True, text=True, timeout=60, cwd='/',
                            env=clean_env(clean_python))
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '[]'
    found = subprocess.run(['bash', '-c', 'type -ap python3 python'], capture_output=True,
                           text=True, timeout=60, env=clean_env(clean_python))
    assert found.stdout.split() == [str(clean_python.parent / 'python3'),
                                    str(clean_python)], found.stdout  # no other Python


@pytest.mark.parametrize('package', PACKAGES)
def test_every_installed_executable_runs_from_the_install(colcon_base, clean_python, package):
    """Each executable in install/<pkg>/lib/<pkg>/ answers --help with 0, sourced only.

    The way `ros2 run <pkg> <exe>` starts it: the file itself, after `source
    install/setup.bash`, with no checkout on the path. The executables are the ones the
    package declares.
    """
    folder = colcon_base / 'install' / package / 'lib' / package
    installed = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    assert installed == sorted(console_scripts(package))
    for name in installed:
        result = sourced(colcon_base, clean_python, f'{folder / name} --help')
        assert result.returncode == 0, f'{package}/{name}: {result.stdout}{result.stderr}'
        assert 'usage' in result.stdout.lower(), f'{package}/{name}: {result.stdout}'


def test_the_installed_launch_file_resolves_from_the_install(colcon_base, clean_python):
    """The launch file's imports resolve from the install; with launch, it describes a graph.

    Where the launch packages are installed (a Jazzy machine), the installed file is
    loaded and ``generate_launch_description()`` called; where they are not (the PyPI
    wheels), every other module it imports is found, and launch, launch_ros and
    ament_index_python are the package's declared dependencies.
    """
    launch_file = (colcon_base / 'install/anat_bringup/share/anat_bringup/launch/'
                   'anat_experiment.launch.py')
    script = f"""
import ast, importlib.util, json
tree = ast.parse(open({str(launch_file)!r}).read())
names = sorted({{(n.module if isinstance(n, ast.ImportFrom) else a.name)
                for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
                for a in n.names}})
def found(name):
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False
real_launch = found('launch') and hasattr(importlib.import_module('launch'), 'LaunchDescription')
described = None
if real_launch and found('launch_ros') and found('ament_index_python'):
    spec = importlib.util.spec_from_file_location('anat_launch', {str(launch_file)!r})
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    described = type(module.generate_launch_description()).__name__
print(json.dumps({{'missing': [n for n in names if not found(n)], 'described': described}}))
"""
    result = sourced(colcon_base, clean_python, f'python -c {shlex.quote(script)}')
    assert result.returncode == 0, result.stdout + result.stderr
    verdict = json.loads(result.stdout.splitlines()[-1])
    declared = {d.name for d in parse_package(str(ROOT / 'anat_bringup/package.xml'))
                .exec_depends}
    roots = {name.split('.')[0] for name in verdict['missing']}
    assert roots <= {'launch', 'launch_ros', 'ament_index_python'} & declared, verdict
    if not roots:
        assert verdict['described'] == 'LaunchDescription'
