"""The robot's pytest fixtures, shared by every package's tests (a pytest plugin).

Registered as the ``pytest11`` entry point ``anat_description``, as launch_testing
registers its own: any test of the workspace asks for ``anat``, ``anat_full`` or ``rng``
by name, and every test shares the machine (``pytest_runtest_protocol``). Pure (no
rclpy).
"""

from __future__ import annotations

import fcntl
import tempfile
from collections.abc import Generator, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np
import pytest

from anat_description.model import AnatModel, load_model


@pytest.fixture(scope='session')
def anat() -> AnatModel:
    """The experiment's model: joints 6 and 7 locked at 0, five active joints."""
    return load_model()


@pytest.fixture(scope='session')
def anat_full() -> AnatModel:
    """The full 7-DOF model, nothing locked."""
    return load_model(locked={})


@pytest.fixture()
def rng() -> np.random.Generator:
    """A seeded generator, so every random test is reproducible."""
    return np.random.default_rng(20261213)


def random_q(anat: AnatModel, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random configuration [m, rad] within the joint limits."""
    model = anat.model
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)


#: The machine-wide lock the tests share, in the system's temporary folder: a starved
#: real-time safety test holds it alone, every other test shares it.
MACHINE_LOCK = 'anat-tests-machine.lock'
#: The lock of the real-time safety tests: one of them at a time.
REALTIME_LOCK = 'anat-tests-realtime.lock'
#: The gate a test passes to take its share of MACHINE_LOCK; a starved test waiting for
#: the machine holds it closed, so no test starts while it waits.
GATE_LOCK = 'anat-tests-gate.lock'
#: The pytest-xdist group of the real-time safety tests: one worker runs them in turn,
#: first, while the others run the rest of the suite.
REALTIME_GROUP = 'realtime'


def _host_params(item: object) -> dict[str, object]:
    callspec = getattr(item, 'callspec', None)
    params = callspec.params if callspec is not None else {}
    return {k: params[k] for k in ('host', 'starved') if k in params}


def realtime_test(item: object) -> bool:
    """Whether ``item`` is a real-time safety test, quiet or starved.

    Those take the ``host`` fixture or a ``starved`` parameter (docs/testing.md, rule 3).
    """
    return bool(_host_params(item))


def starved_test(item: object) -> bool:
    """Whether ``item`` is a real-time safety test on a starved host (its own busy processes)."""
    params = _host_params(item)
    return params.get('host') == 'starved' or params.get('starved') is True


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The real-time safety tests first, in one pytest-xdist group (REALTIME_GROUP).

    One worker runs them in turn from the start while the others take the rest, so no
    worker waits for another's real-time test (:func:`machine_shared`) but during a
    starved one. The starved ones come first, one after another: the machine is taken
    from the rest of the suite once, at the start, while the other workers run the
    shortest tests, and it is theirs again for the rest of the run.
    """
    starved = [item for item in items if starved_test(item)]
    quiet = [item for item in items if realtime_test(item) and not starved_test(item)]
    for item in starved + quiet:
        item.add_marker(pytest.mark.xdist_group(REALTIME_GROUP))
    items[:] = starved + quiet + [item for item in items if not realtime_test(item)]


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None
                            ) -> Generator[None, object, object]:
    """The test's share of the machine (:func:`machine_shared`), around all of it.

    Setup, call and teardown: a module's or a session's fixture (a colcon build, a
    recorded run) is set up in its first test's setup and torn down in its last's
    teardown, so it too runs within a share, never beside a starved test. ``nextitem``
    is the test that runs next in this process.
    """
    with machine_shared(item, Path(tempfile.gettempdir()), nextitem):
        return (yield)


#: Per lock folder, the exclusive hold of the machine of the starved test running here,
#: kept open for the next one when it follows at once.
_EXCLUSIVE: dict[Path, ExitStack] = {}


@contextmanager
def machine_shared(item: object, folder: Path, next_item: object = None) -> Iterator[None]:
    """One real-time safety test at a time; a starved one has the machine to itself.

    Under pytest-xdist tests run side by side. A real-time safety test
    (:func:`realtime_test`) holds REALTIME_LOCK exclusively, so no other one runs beside
    it. Quiet, it shares MACHINE_LOCK with the rest of the suite: its host is the
    host as it is, other tests running. Starved (:func:`starved_test`), it holds
    MACHINE_LOCK exclusively: it starts when no other test runs and none starts beside
    it, so its load is its own busy processes, as rule 3 sets it. A test takes its share
    through GATE_LOCK, which a starved test holds closed while it waits and runs:
    ``flock`` favours no waiter, and the tests starting one after another beside it
    would otherwise keep the machine shared for minutes. When ``next_item``, the test
    that runs next in this process, is starved too, the machine stays held for it: the
    starved tests wait for the rest of the suite once, not each. The locks are files in
    ``folder`` (the fixture's: the system's temporary folder).
    """
    with ExitStack() as stack:
        if realtime_test(item):
            stack.enter_context(_flocked(folder / REALTIME_LOCK, fcntl.LOCK_EX))
        if starved_test(item):
            if folder not in _EXCLUSIVE:
                with ExitStack() as exclusive:
                    exclusive.enter_context(_flocked(folder / GATE_LOCK, fcntl.LOCK_EX))
                    exclusive.enter_context(_flocked(folder / MACHINE_LOCK, fcntl.LOCK_EX))
                    _EXCLUSIVE[folder] = exclusive.pop_all()
            stack.callback(_release_unless_starved, folder, next_item)
        else:
            with _flocked(folder / GATE_LOCK, fcntl.LOCK_SH):
                stack.enter_context(_flocked(folder / MACHINE_LOCK, fcntl.LOCK_SH))
        yield


def _release_unless_starved(folder: Path, next_item: object) -> None:
    """Give the machine back after a starved test, unless ``next_item`` is starved too."""
    if not starved_test(next_item):
        _EXCLUSIVE.pop(folder).close()


@contextmanager
def _flocked(path: Path, how: int) -> Iterator[None]:
    """``flock(how)`` on ``path`` for the block (created if missing)."""
    with path.open('a') as lock:
        fcntl.flock(lock, how)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
