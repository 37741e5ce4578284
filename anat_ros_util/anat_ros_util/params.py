"""One declarative parameter spec per node, without rclpy.

A :class:`NodeSpec` lists a node's parameters (:class:`ParamSpec`: name, default,
description, range, read-only) and the function that turns their values into the node's
validated config dataclass. Everything else is produced from it: the descriptors the node
declares (:mod:`anat_ros_util.node_params`), the range checks, the shipped ``config/``
YAML (:meth:`NodeSpec.yaml`) and the parameter table of docs/parameters.md
(:meth:`NodeSpec.markdown`). A test fails when the shipped files drift from the spec,
as ros2_controllers' generate_parameter_library does for its YAML.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from anat_description.errors import ConfigError

C = TypeVar('C')
#: Types a parameter may have, as rclpy declares them from the default.
_SCALARS = (bool, int, float, str)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its default (which fixes its type), meaning, range and mutability.

    ``low``/``high`` bound a scalar number (both inclusive); ``read_only`` parameters
    are structural and take effect only at start-up.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def __post_init__(self) -> None:
        """Check that the default has a ROS parameter type and lies in the range."""
        value = self.default
        if isinstance(value, list):
            if not value or not all(isinstance(v, type(value[0])) for v in value):
                raise ConfigError(f'parameter {self.name}: a list default must be non-empty '
                                  'and of one type')
        elif not isinstance(value, _SCALARS):
            raise ConfigError(f'parameter {self.name}: default {value!r} has no ROS type')
        if (self.low is None) != (self.high is None):
            raise ConfigError(f'parameter {self.name}: give both ends of the range or none')
        self.check(value)

    @property
    def is_integer(self) -> bool:
        """True for an integer parameter (bool is not one)."""
        return isinstance(self.default, int) and not isinstance(self.default, bool)

    def check(self, value: Any) -> Any:
        """Return ``value``; raise ConfigError if a number is outside the range or NaN."""
        if (self.low is None or self.high is None or isinstance(value, bool)
                or not isinstance(value, (int, float))):
            return value
        number = float(value)
        if not (math.isfinite(number) and self.low <= number <= self.high):
            raise ConfigError(f'{self.name} = {value} must be within '
                              f'[{_number(self.low)}, {_number(self.high)}]')
        return value

    def comment(self) -> str:
        """The one-line description used in the YAML and the parameter table."""
        return self.description + (' (read-only)' if self.read_only else '')

    def range_text(self) -> str:
        """The range as the parameter table shows it, or '' when there is none."""
        if self.low is None or self.high is None:
            return ''
        return f'[{_number(self.low)}, {_number(self.high)}]'


@dataclass(frozen=True)
class NodeSpec(Generic[C]):
    """A node's parameters and the builder of its validated config.

    ``build(values)`` gets every parameter (defaults filled in, ranges checked) and
    returns the config; it raises ConfigError naming field, value and rule.
    """

    node: str
    title: str
    params: tuple[ParamSpec, ...]
    build: Callable[[Mapping[str, Any]], C]

    def __post_init__(self) -> None:
        """Refuse a spec that names a parameter twice."""
        names = [p.name for p in self.params]
        if len(names) != len(set(names)):
            raise ConfigError(f'{self.node}: parameters named twice in {names}')

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, in declaration order."""
        return tuple(p.name for p in self.params)

    @property
    def live(self) -> tuple[str, ...]:
        """Names of the parameters that may be set while the node runs."""
        return tuple(p.name for p in self.params if not p.read_only)

    def defaults(self) -> dict[str, Any]:
        """Every parameter at its default."""
        return {p.name: p.default for p in self.params}

    def resolve(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Defaults updated by the known names of ``overrides``, each range-checked.

        Names the spec does not know (``use_sim_time``, another node's) are ignored.
        """
        values = self.defaults()
        for spec in self.params:
            if overrides is not None and spec.name in overrides:
                values[spec.name] = spec.check(overrides[spec.name])
        return values

    def config(self, overrides: Mapping[str, Any] | None = None) -> C:
        """The validated config for ``overrides`` on top of the defaults."""
        return self.build(self.resolve(overrides))

    def yaml(self) -> str:
        """The shipped ``config/<node>.yaml``: every parameter at its default, commented."""
        lines = [f'# {self.title}',
                 '# Defaults of every parameter; `ros2 run ... --ros-args --params-file` this '
                 'file',
                 '# (or a copy) to change them. Values marked read-only take effect at '
                 'start-up.',
                 "# Generated from the node's spec by `make params`; do not edit by hand.",
                 f'/**/{self.node}:', '  ros__parameters:']
        for spec in self.params:
            lines.append(f'    # {spec.comment()}')
            lines.append(f'    {spec.name}: {yaml_value(spec.default)}')
        return '\n'.join(lines) + '\n'

    def markdown(self, skip: Collection[str] = ()) -> str:
        """The node's parameter table (docs/parameters.md), those named in ``skip`` left out."""
        return markdown_table([p for p in self.params if p.name not in skip])


def markdown_table(params: Collection[ParamSpec]) -> str:
    """A markdown table of ``params``: name, default, range, meaning."""
    rows = ['| parameter | default | range | meaning |', '| --- | --- | --- | --- |']
    for spec in params:
        rows.append(f'| `{spec.name}` | `{yaml_value(spec.default)}` | '
                    f'{spec.range_text()} | {spec.comment().replace("|", "/")} |')
    return '\n'.join(rows)


def yaml_value(value: Any) -> str:
    """``value`` in YAML flow style that rcl's parser and PyYAML read back the same."""
    if isinstance(value, list):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, int):
        return str(value)
    return json.dumps(str(value))


def _float(value: float) -> str:
    """A float that YAML 1.1 reads as a float: '1e-06' would be a string there."""
    text = repr(float(value))
    if 'e' in text and '.' not in text.split('e')[0]:
        mantissa, exponent = text.split('e')
        text = f'{mantissa}.0e{exponent}'
    return text


def _number(value: float) -> str:
    """A range end as written in messages: 1.0 -> '1', 0.5 -> '0.5'."""
    return f'{value:g}'

