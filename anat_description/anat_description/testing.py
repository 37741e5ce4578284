"""The robot's pytest fixtures, shared by every package's tests (a pytest plugin).

Registered as the ``pytest11`` entry point ``anat_description``, as launch_testing
registers its own: any test of the workspace asks for ``anat``, ``anat_full`` or ``rng``
by name, and every test shares the machine through ``machine_share``. Pure (no rclpy).
"""

from __future__ import annotations

import fcntl
import tempfile
from collections.abc import Iterator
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


#: The machine-wide lock the tests share, in the system's temporary folder.
MACHINE_LOCK = 'anat-tests-machine.lock'


def alone_test(request: pytest.FixtureRequest) -> bool:
    """Whether the test runs alone: a real-time safety test, quiet or starved.

    Those take the ``host`` fixture or a ``starved`` parameter (docs/testing.md, rule 3):
    quiet means the host as it is, starved two busy processes beside its graph, neither
    another test's graph.
    """
    callspec = getattr(request.node, 'callspec', None)
    params = callspec.params if callspec is not None else {}
    return 'host' in params or 'starved' in params


@pytest.fixture(autouse=True)
def machine_share(request: pytest.FixtureRequest) -> Iterator[None]:
    """A real-time safety test has the machine to itself; the others share it.

    Under pytest-xdist tests run side by side: every test holds a shared lock on
    MACHINE_LOCK, a real-time safety test (:func:`alone_test`) an exclusive lock, so it
    starts when no other test runs and none starts beside it. Its host is then exactly
    the one it asks for: as it is, or starved by its own busy processes.
    """
    path = Path(tempfile.gettempdir()) / MACHINE_LOCK
    with path.open('a') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX if alone_test(request) else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
