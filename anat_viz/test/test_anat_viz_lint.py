"""anat_viz passes the workspace's ruff rules; `colcon test` runs this."""

import subprocess
from pathlib import Path

from ruff.__main__ import find_ruff_bin


def test_ruff():
    """Ruff finds nothing in the package: 99 columns, single quotes, pep257 docstrings."""
    package = Path(__file__).resolve().parents[1]
    result = subprocess.run([find_ruff_bin(), 'check', str(package)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
