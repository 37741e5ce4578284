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

import pytest

# The tests here take these from this module, beside the others.
from anat_ros_util.processes import leftover_processes, processes_mentioning  # noqa: F401

HERE = Path(__file__).resolve().parent
#: Busy processes beside a starved test: as many as the cores of the machines this suite
#: runs on (2), at the normal priority of the graph's processes.
HOGS = 2
_IDS = itertools.count()

def drive_efforts(bag: Path) -> dict[str, Any]:
    """Each effort commanded and applied in ``bag`` (a row per message, joints 1-5).

    Reading the whole bag checks it: every topic has as many messages as its metadata
    counts.
    """
    import numpy as np

    from anat_experiment.bag import BagReader
    out: dict[str, list[list[float]]] = {'/effort_command': [], '/joint_states': []}
    read: dict[str, int] = {}
    with BagReader(bag) as reader:
        counts = reader.counts
        for m in reader.messages():
            read[m.topic] = read.get(m.topic, 0) + 1
            if m.topic in out:
                out[m.topic].append(list(m.msg.effort)[:5])
    assert read == {t: n for t, n in counts.items() if n}, (read, counts)
    return {topic: np.array(rows, dtype=float).reshape(-1, 5) for topic, rows in out.items()}


def assert_efforts_safe(bag: Path) -> dict[str, float]:
    """Every effort commanded and applied in ``bag`` is finite and within the limits.

    Returns each topic's largest |effort| / limit (the margin to the bound).
    """
    import numpy as np

    from anat_description.model import load_model
    limit = np.asarray(load_model().model.effortLimit) + 1e-9
    margins = {}
    for topic, values in drive_efforts(bag).items():
        assert len(values) > 0, topic
        assert np.isfinite(values).all(), topic
        assert (np.abs(values) <= limit).all(), (topic, np.abs(values).max(axis=0))
        margins[topic] = margin(f'|effort| on {topic}', np.abs(values), limit)
    return margins


def margin(name: str, value: Any, bound: Any) -> float:
    """Print how much of ``bound`` the checked ``value`` used (the worst element); return it.

    One ``MARGIN`` line per check, for the figures of a run (docs/testing.md): 0.4 is 40
    % of the bound, over 1 a failed check (the test's assertion says so).
    """
    import numpy as np
    used = float(np.max(np.asarray(value, dtype=float) / np.asarray(bound, dtype=float)))
    print(f'MARGIN {name}: {used:.3f} of the bound')
    return used


def busy_processes(count: int = HOGS) -> list[subprocess.Popen]:
    """``count`` processes that spin a core each at normal priority, until stopped."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                             stdin=subprocess.DEVNULL, start_new_session=True)
            for _ in range(count)]


@contextmanager
def starving(count: int = HOGS) -> Iterator[None]:
    """``count`` busy processes for the duration of the block (rule 3's starved host)."""
    hogs = busy_processes(count)
    try:
        yield
    finally:
        for proc in hogs:
            stop(proc, grace=0.0)


@pytest.fixture(params=['quiet', 'starved'])
def host(request: pytest.FixtureRequest) -> Iterator[str]:
    """The host as it is, or starved: HOGS busy processes beside the test (rule 3).

    The test's assertions are the same either way (docs/testing.md): what must hold on
    a starved host is checked on one.
    """
    if request.param == 'starved':
        with starving():
            yield request.param
    else:
        yield request.param


#: The domains the graph tests take theirs from; 90-99 are left to the tests that fix one
#: (the packaging test's 97).
DOMAINS = range(20, 90)


def new_domain_id() -> int:
    """A domain id of DOMAINS that no other test of the pytest run uses at the same time.

    Under pytest-xdist each worker has its own share of DOMAINS, and walks through it.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')  # gw0, gw1, ... under xdist
    workers = max(1, int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1')))
    share = len(DOMAINS) // workers
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    return DOMAINS[index * share + (os.getpid() * 13 + next(_IDS)) % share]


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


def wait_samples(path: Path, since: float, count: int, what: str, key: str = 'q',
                 timeout: float = 30.0) -> list[dict[str, Any]]:
    """Wait until the probe has ``count`` samples carrying ``key`` received after ``since``.

    Returns the first ``count`` of them: a window measured in messages seen, not in wall
    clock, so that a slow host lengthens it instead of thinning it.
    """
    def got() -> list[dict[str, Any]]:
        return [s for s in samples(path) if key in s and s['rx'] > since][:count]
    wait_for(lambda: len(got()) >= count, timeout, f'{count} samples ({key}) of {what}')
    return got()


def wait_watched_past(path: Path, t: float, what: str, timeout: float = 30.0) -> None:
    """Wait until the probe received something after monotonic time ``t``.

    Then it was watching until ``t`` at least: the absence of a message before ``t`` is
    news, not a probe that fell behind.
    """
    wait_for(lambda: any(s['rx'] > t for s in samples(path)), timeout,
             f'the probe to hear anything after {what}')


def wait_probe_ready(path: Path, timeout: float = 30.0) -> None:
    """Wait until the follow probe has its subscriptions (its first line says so)."""
    wait_for(lambda: any('ready' in s for s in samples(path)), timeout,
             'the follow probe to subscribe')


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
