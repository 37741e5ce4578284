"""The workspace builds with colcon so that `ros2 run` on a real Jazzy install finds it."""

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
PACKAGES = ('anat_description', 'anat_trajectory', 'anat_control', 'anat_hw_bridge')


def console_scripts(package: str) -> list[str]:
    """Executable names the installed distribution ``package`` declares."""
    return [ep.name for ep in metadata.distribution(package).entry_points
            if ep.group == 'console_scripts']


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory) -> Path:
    """Build the four packages with colcon into a temporary folder; return install/."""
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent))
    assert colcon is not None, 'colcon is not installed next to this Python'
    base = tmp_path_factory.mktemp('colcon')
    result = subprocess.run(
        [colcon, '--log-base', str(base / 'log'), 'build', '--base-paths', str(ROOT),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'COLCON_HOME': str(base / 'home')})
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return base / 'install'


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


def test_executable_names_are_unique():
    """No two packages declare the same executable (they share the venv's bin/)."""
    names = [exe for package in PACKAGES for exe in console_scripts(package)]
    assert len(names) == len(set(names)), names
    assert {'anat_urdf', 'anat_offline_sim'} <= set(names)
