"""The graph tests' fixtures: ``host``, the host as it is or starved (ros_helpers)."""

from ros_helpers import host  # noqa: F401 - a fixture, found by its name
