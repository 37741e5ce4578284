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


def starved_test(request: pytest.FixtureRequest) -> bool:
    """Whether the test runs on a deliberately starved host (its ``host`` or ``starved``)."""
    callspec = getattr(request.node, 'callspec', None)
    params = callspec.params if callspec is not None else {}
    return params.get('host') == 'starved' or params.get('starved') is True


@pytest.fixture(autouse=True)
def machine_share(request: pytest.FixtureRequest) -> Iterator[None]:
    """A starved test has the machine to itself and its busy processes; others share it.

    Under pytest-xdist tests run side by side: every test holds a shared lock on
    MACHINE_LOCK, a starved one an exclusive lock, so it starts when no other test runs
    and none starts beside it. The starved host is then exactly the test's own (its
    busy processes beside its graph, docs/testing.md), not theirs on top of another
    test's.
    """
    path = Path(tempfile.gettempdir()) / MACHINE_LOCK
    with path.open('a') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX if starved_test(request) else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
