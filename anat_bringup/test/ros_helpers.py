"""Start and stop ROS 2 processes for the integration tests, on localhost-only DDS.

Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the test's own
ROS_DOMAIN_ID, is started in its own session, and is stopped by its pid (its whole
process group) when the test ends, passed or failed.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

HERE = Path(__file__).resolve().parent
_IDS = itertools.count()


def new_domain_id() -> int:
    """A domain id in 20..99 that no other test of this session uses."""
    return 20 + (os.getpid() * 13 + next(_IDS)) % 80


def ros_env(domain_id: int) -> dict[str, str]:
    """The environment of a test's ROS process."""
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_DOMAIN_ID': str(domain_id), 'PYTHONUNBUFFERED': '1'}


def stop(proc: subprocess.Popen, grace: float = 8.0) -> None:
    """SIGINT the process group, then SIGKILL it if it is still there."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGKILL, 5.0)):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    # Children that outlived their parent in the same group.
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@contextmanager
def started(args: Sequence[str], domain_id: int, log: Path) -> Iterator[subprocess.Popen]:
    """Run ``python args...`` in the background for the duration of the block."""
    with log.open('wb') as out:
        proc = subprocess.Popen([sys.executable, *args], stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=ros_env(domain_id),
                                start_new_session=True)
    try:
        yield proc
    finally:
        stop(proc)


def node_args(module: str, *ros_args: str) -> list[str]:
    """``-m module --ros-args ...``."""
    return ['-m', module, '--ros-args', *ros_args]


def run(args: Sequence[str], domain_id: int, timeout: float) -> subprocess.CompletedProcess:
    """Run ``python args...`` to completion; kill its whole group on a timeout."""
    proc = subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            env=ros_env(domain_id), start_new_session=True, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(proc, grace=2.0)
        out, err = proc.communicate()
        raise AssertionError(f'{args} timed out after {timeout} s\n{out}\n{err}') from None
    finally:
        stop(proc, grace=1.0)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def experiment(out: Path, domain_id: int, *options: str, timeout: float = 240.0,
               exported: bool = False) -> tuple[subprocess.CompletedProcess, dict]:
    """Run ``anat_experiment`` and return its result and its metrics.json.

    The domain goes as ``--domain-id``, or with ``exported`` only as ROS_DOMAIN_ID.
    """
    domain = [] if exported else ['--domain-id', str(domain_id)]
    result = run(['-m', 'anat_bringup.experiment_cli', '--out', str(out), *domain, *options],
                 domain_id, timeout)
    path = out / 'metrics.json'
    metrics = json.loads(path.read_text()) if path.exists() else {}
    return result, metrics


def probe(domain_id: int, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the separate probe process (``ros_probe.py``)."""
    return run([str(HERE / 'ros_probe.py'), *args], domain_id, timeout)


def leftover_processes(marker: str) -> list[str]:
    """Command lines of running processes that mention ``marker`` (a run's folder)."""
    found = []
    for cmdline in Path('/proc').glob('[0-9]*/cmdline'):
        try:
            args = cmdline.read_bytes().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if marker in args:
            found.append(args)
    return found
