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
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

# The tests here take these from this module, beside the others.
from anat_ros_util.processes import leftover_processes, processes_mentioning  # noqa: F401

HERE = Path(__file__).resolve().parent
_IDS = itertools.count()

#: The rates a real-time test may run at [Hz], each a whole number of microseconds.
RATES = (1000.0, 500.0, 400.0, 250.0, 200.0, 125.0, 100.0)
#: Whole ticks of the cores (``tick_wall_us``) a period must have room for, by the kind of
#: graph: the loop's nodes in one process; or in several processes (each of them wakes up,
#: takes and sends its messages every period). On a quiet 2-core machine (64 us a tick,
#: ``bench/results.md``) the composed loop held 99.5 % of the periods at 1 kHz (15.6
#: ticks a period), 95 % at 1250 Hz (12.5) and 72 % at 1500 Hz (10.4); the processes
#: layout 99 % at 500 Hz (31) and 93 % at 1 kHz (15.6).
TICKS_PER_PERIOD = {'composed': 12.0, 'processes': 24.0}


def realtime_rate(nominal: float, layout: str) -> float:
    """The rate of a real-time test: ``nominal``, or lower where the machine has no room.

    The highest of RATES up to ``nominal`` that the machine has room for now, not below
    100 Hz.

    A real-time test checks behaviour (it closes the loop, tracks, holds, reacts to a
    fault), and ``make bench`` the timing. A machine that runs the cores several times
    slower than usual has not the CPU for the nominal rate: the test runs at the rate
    whose period has room for
    ``TICKS_PER_PERIOD[layout]`` whole ticks of the cores, as measured now for 1 s.
    """
    from anat_experiment.core_tick import tick_wall_us  # pinocchio: only where it is needed

    tick = tick_wall_us(1.0)
    budget = TICKS_PER_PERIOD[layout] * tick * 1e-6
    rate = next((r for r in RATES if r <= nominal and 1.0 / r >= budget), RATES[-1])
    print(f'real-time test at {rate:g} Hz (nominal {nominal:g} Hz, {layout}): a whole tick '
          f'of the cores takes {tick:.0f} us now')
    return rate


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
               exported: bool = False, bag: bool = False
               ) -> tuple[subprocess.CompletedProcess, dict]:
    """Run ``anat_experiment`` and return its result and its metrics.json.

    The domain goes as ``--domain-id``, or with ``exported`` only as ROS_DOMAIN_ID.
    Without ``bag`` the run records no bag (``--no-bag``): the tests of the bag and the
    report record their own.
    """
    domain = [] if exported else ['--domain-id', str(domain_id)]
    recording = [] if bag else ['--no-bag']
    result = run(['-m', 'anat_experiment.experiment_cli', '--out', str(out), *domain,
                  *recording, *options], domain_id, timeout)
    path = out / 'metrics.json'
    metrics = json.loads(path.read_text()) if path.exists() else {}
    return result, metrics


def probe(domain_id: int, *args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the separate probe process (``ros_probe.py``)."""
    return run([str(HERE / 'ros_probe.py'), *args], domain_id, timeout)


# The follow probe's lines (ros_probe.py follow) ----------------------------------
#: path -> (bytes parsed so far, the lines parsed from them): a long run's probe file
#: grows to tens of MB, and a poll that parsed all of it again took seconds.
_PARSED: dict[Path, tuple[int, list[dict[str, Any]]]] = {}


def samples(path: Path) -> list[dict[str, Any]]:
    """The probe's lines so far (a last line still being written is left out).

    Read incrementally: only the bytes written since the last call are parsed.
    """
    if not path.is_file():  # the probe has not opened it yet
        return []
    offset, rows = _PARSED.get(path, (0, []))
    with path.open('rb') as stream:
        if stream.seek(0, 2) < offset:  # a new file at the same path
            offset, rows = 0, []
        stream.seek(offset)
        data = stream.read()
    complete = data[:data.rfind(b'\n') + 1]
    for line in complete.splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    _PARSED[path] = (offset + len(complete), rows)
    return list(rows)


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')


def status_since(path: Path, node: str, since: float, text: str,
                 level: int | None = None) -> bool:
    """Whether ``node`` reported a status containing ``text`` (at ``level``) after ``since``.

    By when the probe's middleware received it (``rx``): the probe itself may stall.
    """
    return any(s['rx'] > since and node in s['name'] and text in s['message']
               and (level is None or s['level'] == level)
               for s in samples(path) if 'name' in s)


def joint1_after(path: Path, since: float, until: float) -> list[float]:
    """The true position of joint 1 [m] received between the two monotonic times."""
    return [s['q'][0] for s in samples(path) if 'q' in s and since <= s['rx'] <= until]


def kill(proc: subprocess.Popen) -> float:
    """kill -9 the process group; the monotonic time of the kill."""
    t = time.monotonic()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10.0)
    return t
