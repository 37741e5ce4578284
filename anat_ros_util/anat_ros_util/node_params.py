"""Declare a node's :class:`~anat_ros_util.params.NodeSpec` in rclpy; validate and apply.

Start-up: every parameter is declared with a descriptor made from its spec (description,
range, read-only) and the config is built once; a refused value raises ConfigError
(``run_node`` then exits with code 2 and the message). Live sets follow Jazzy's idiom
(ros2/demos ``set_parameters_callback.py``): the on-set callback validates, by building
the config from the would-be values, and refuses with the reason; the post-set callback
applies the config built from the values now in force.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from anat_description.errors import AnatError
from anat_ros_util.params import NodeSpec, ParamSpec

C = TypeVar('C')


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The rclpy descriptor of ``spec``: description, read-only flag and range."""
    out = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.low is not None and spec.high is not None:
        if spec.is_integer:
            out.integer_range = [IntegerRange(from_value=int(spec.low),
                                              to_value=int(spec.high), step=1)]
        elif isinstance(spec.default, float):
            out.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                           to_value=float(spec.high),
                                                           step=0.0)]
    return out


class NodeParameters(Generic[C]):
    """A node's declared parameters, their current values and the config built from them."""

    def __init__(self, node: Node, spec: NodeSpec[C]) -> None:
        """Declare every parameter of ``spec`` on ``node`` and build the config."""
        self.node = node
        self.spec = spec
        self._check: Callable[[C], C] | None = None
        for p in spec.params:
            node.declare_parameter(p.name, p.default, descriptor(p))
        self.values: dict[str, Any] = self._current()
        self.config: C = self.build(self.values)

    def require(self, check: Callable[[C], C]) -> C:
        """Add a check only the node can make (e.g. against its model's joint count).

        ``check(config)`` returns the config, refined, or raises ConfigError; it applies
        to the current config now and to every live set from then on.
        """
        self._check = check
        self.config = check(self.config)
        return self.config

    def build(self, values: dict[str, Any]) -> C:
        """The validated config for ``values``; raises AnatError when refused."""
        config = self.spec.config(values)
        return self._check(config) if self._check is not None else config

    def on_change(self, apply: Callable[[C], None]) -> None:
        """Validate live sets of the spec's parameters on-set; ``apply`` the config post-set."""
        names = set(self.spec.names)

        def validate(params: Sequence[Parameter]) -> SetParametersResult:
            ours = {p.name: p.value for p in params if p.name in names}
            if not ours:
                return SetParametersResult(successful=True)
            try:
                self.build({**self._current(), **ours})
            except AnatError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            return SetParametersResult(successful=True)

        def commit(params: Sequence[Parameter]) -> None:
            if not any(p.name in names for p in params):
                return
            self.values = self._current()
            self.config = self.build(self.values)
            apply(self.config)

        self.node.add_on_set_parameters_callback(validate)
        self.node.add_post_set_parameters_callback(commit)

    def _current(self) -> dict[str, Any]:
        return {name: self.node.get_parameter(name).value for name in self.spec.names}
