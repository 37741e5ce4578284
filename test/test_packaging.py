"""The workspace builds and tests with colcon, so `ros2 run` on a Jazzy install finds it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ('anat_description', 'anat_ros_util', 'anat_trajectory', 'anat_control',
            'anat_hw_bridge', 'anat_bringup')


def console_scripts(package: str) -> list[str]:
    """Executable names the installed distribution ``package`` declares."""
    return [ep.name for ep in metadata.distribution(package).entry_points
            if ep.group == 'console_scripts']


def colcon(base: Path, verb: str, *extra: str) -> subprocess.CompletedProcess:
    """Run ``colcon VERB`` on the workspace with its folders under ``base``."""
    exe = shutil.which('colcon', path=str(Path(sys.executable).parent))
    assert exe is not None, 'colcon is not installed next to this Python'
    result = subprocess.run(
        [exe, '--log-base', str(base / 'log'), verb, '--base-paths', str(ROOT),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         *extra], cwd=base, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'COLCON_HOME': str(base / 'home')})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result


@pytest.fixture(scope='module')
def colcon_base(tmp_path_factory) -> Path:
    """Build every package with colcon into a temporary folder; return that folder."""
    base = tmp_path_factory.mktemp('colcon')
    colcon(base, 'build')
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
    for package, node in (('anat_control', 'anat_controller'), ('anat_control', 'anat_ik'),
                          ('anat_hw_bridge', 'anat_mock_plant'),
                          ('anat_trajectory', 'anat_rectangle_trajectory')):
        assert (colcon_install / package / 'share' / package / 'config' /
                f'{node}.yaml').is_file()


def test_colcon_test_runs_each_packages_lint_test(colcon_base):
    """`colcon test` runs a test in every package (here its ruff test) and all pass."""
    colcon(colcon_base, 'test', '--pytest-args', '-k', 'lint')
    for package in PACKAGES:
        report = (colcon_base / 'build' / package / 'pytest.xml').read_text(encoding='utf-8')
        assert 'tests="1"' in report and 'failures="0"' in report and 'errors="0"' in report


def test_executable_names_are_unique():
    """No two packages declare the same executable (they share the venv's bin/)."""
    names = [exe for package in PACKAGES for exe in console_scripts(package)]
    assert len(names) == len(set(names)), names
    assert {'anat_urdf', 'anat_offline_sim'} <= set(names)
