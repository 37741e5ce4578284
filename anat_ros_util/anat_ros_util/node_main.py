"""The Jazzy ``main()`` of every ANAT node."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from anat_description.errors import AnatError


def run_node(name: str, factory: Callable[[], Node], args: Sequence[str] | None = None
             ) -> int:
    """Init, build, spin, clean up; 2 if the configuration is refused.

    ``name`` labels the fatal message of a refused configuration.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal can shut the context down in the middle of taking a message; that is
        # a shutdown, not a fault. Anything else is.
        if rclpy.ok():
            raise
    except (AnatError, ParameterException) as exc:
        # A refused configuration at start-up: say why and exit non-zero.
        print(f'[FATAL] [{name}]: {exc}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
