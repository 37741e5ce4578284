"""Read ROS 2 parameter YAML files (``node: ros__parameters: ...``) without ROS.

The experiment uses this to plan a run (initial state, timeline) with the same values
the nodes will load. Keys are matched as rcl does for the layouts used here: ``/**``,
``/**/<node>``, ``<node>``, ``/<node>`` and ``/<namespace>/<node>``, later entries in
the file overriding earlier ones.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from anat_description.errors import ConfigError


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Return ``{node key: {parameter: value}}``; raise ConfigError if malformed."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'parameter file {str(path)!r} cannot be read: {exc}') from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f'parameter file {str(path)!r} must map node names to '
                          "'ros__parameters'")
    out: dict[str, dict[str, Any]] = {}
    for key, body in data.items():
        if not isinstance(body, dict) or not isinstance(body.get('ros__parameters'), dict):
            raise ConfigError(f"parameter file {str(path)!r}: entry {key!r} needs a "
                              "'ros__parameters' mapping")
        out[str(key)] = _flatten(body['ros__parameters'])
    return out


def _flatten(params: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested mappings become dotted names, as ROS 2 parameters are named."""
    flat: dict[str, Any] = {}
    for name, value in params.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{name}.'))
        else:
            flat[f'{prefix}{name}'] = value
    return flat


def node_parameters(files: dict[str, dict[str, Any]], node: str, namespace: str = ''
                    ) -> dict[str, Any]:
    """The parameters a node named ``node`` in ``namespace`` gets from ``files``."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    keys = {'/**', '/**/' + node, node if not ns else None, '/' + node if not ns else None,
            f'{ns}/{node}' if ns else None, (ns + '/' + node).lstrip('/') if ns else None}
    values: dict[str, Any] = {}
    for key, params in files.items():
        if key in keys:
            values.update(params)
    return values
