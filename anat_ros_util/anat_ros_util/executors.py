"""The executor a node process spins, by name, and the one way to spin it.

'single' is rclpy's SingleThreadedExecutor. 'events' is
``rclpy.experimental.EventsExecutor``, which dispatches from C++ and cuts the round trip
by about a third here; on rclpy 7.1 its ``spin()`` busy-loops without delivering, so it
is spun in slices (:func:`spin_for`), which works. One process may hold several nodes
(composition): they share the executor, and a message between them never leaves the
process's DDS participant.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from anat_description.errors import ConfigError

#: The executor names a node process accepts (``--executor``).
EXECUTORS = ('single', 'events')
DEFAULT_EXECUTOR = 'events'


def make_executor(name: str, context: Context | None = None) -> Executor:
    """The executor called ``name``; ConfigError listing the names otherwise."""
    if name == 'single':
        return SingleThreadedExecutor(context=context)
    if name == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    raise ConfigError(f'executor {name!r} is not one of {list(EXECUTORS)}')


#: [s] the longest a spin slice runs before the loop looks at its stop flag again.
SLICE_S = 0.1


def spin_for(executor: Executor, timeout_sec: float = SLICE_S) -> None:
    """Run every callback that comes within ``timeout_sec`` [s], then return.

    ``spin_once`` runs one callback and comes back to Python, which cost the
    EventsExecutor a third of a small message's handling here (34 against 24 us, a
    recorder's raw subscriptions); spinning until a future that never completes runs
    them in C++ until the timeout. A fresh future each slice: the executor attaches its
    wake-up to it.
    """
    executor.spin_until_future_complete(Future(), timeout_sec=timeout_sec)


def spin_until(executor: Executor, done: Callable[[], bool], what: str,
               timeout_sec: float = 30.0) -> None:
    """Spin ``executor`` until ``done()``; TimeoutError naming ``what`` after ``timeout_sec``.

    For tests and tools that wait on an event (a match, a message, a result), never on
    a fixed sleep.
    """
    deadline = time.monotonic() + timeout_sec
    while not done():
        if time.monotonic() > deadline:
            raise TimeoutError(f'no {what} within {timeout_sec:g} s')
        spin_for(executor, 0.02)


def spin(executor: Executor, nodes: Sequence[Node], stop: threading.Event | None = None,
         context: Context | None = None) -> None:
    """Add ``nodes`` and spin until ``stop`` is set or the context shuts down."""
    for node in nodes:
        executor.add_node(node)
    ok_context = context if context is not None else rclpy.get_default_context()
    stop = stop if stop is not None else threading.Event()
    try:
        while ok_context.ok() and not stop.is_set():
            spin_for(executor)
    finally:
        for node in nodes:
            executor.remove_node(node)
