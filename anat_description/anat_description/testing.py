"""The robot's pytest fixtures, shared by every package's tests (a pytest plugin).

Registered as the ``pytest11`` entry point ``anat_description``, as launch_testing
registers its own: any test of the workspace asks for ``anat``, ``anat_full`` or ``rng``
by name. Pure (no rclpy).
"""

from __future__ import annotations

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
