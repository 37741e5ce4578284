"""Write each node's shipped config YAML and docs/parameters.md from the specs.

    make params            # rewrite them (python -m anat_bringup.param_docs)
    python -m anat_bringup.param_docs --check   # exit 1 if any file drifted

The node specs (``*_params.py`` of each package) are the one source; the files this
writes are derived, and a test fails when they disagree.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from anat_bringup.graph import MARKERS_NODE, NODES, SERIAL_BRIDGE, STATE_PUBLISHER_NODE
from anat_ros_util.model_params import MODEL_PARAMS
from anat_ros_util.params import markdown_table

#: Every node with a spec: the graph's, the hardware link, the state publisher, the
#: markers.
DOCUMENTED = (*NODES, SERIAL_BRIDGE, STATE_PUBLISHER_NODE, MARKERS_NODE)

#: The parameter reference, generated whole; README links it.
PARAMETERS_DOC = Path('docs') / 'parameters.md'


def config_files(root: Path) -> dict[Path, str]:
    """Each node's ``<package>/config/<node>.yaml`` and the text it must have."""
    return {root / node.package / 'config' / f'{node.name}.yaml': node.spec.yaml()
            for node in DOCUMENTED}


def parameters_doc() -> str:
    """docs/parameters.md: the model's parameters once, then one table per node."""
    model = {spec.name for spec in MODEL_PARAMS}
    parts = ['# Parameters', '',
             "Every node's parameters: default, range, meaning. Generated from the nodes' "
             'specs by `make params`; do not edit by hand (a test fails when it drifts).',
             '', '## Every node: the robot model', '', markdown_table(MODEL_PARAMS)]
    for node in DOCUMENTED:
        parts += ['', f'## `{node.name}` (package `{node.package}`)', '',
                  node.spec.markdown(skip=model)]
    return '\n'.join(parts) + '\n'


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite (or with --check, compare) the derived files under --root."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--root', type=Path, default=Path.cwd(), help='workspace root')
    parser.add_argument('--check', action='store_true', help='only report drift')
    args = parser.parse_args(argv)
    wanted = config_files(args.root)
    wanted[args.root / PARAMETERS_DOC] = parameters_doc()
    drifted = [path for path, text in wanted.items()
               if not path.is_file() or path.read_text(encoding='utf-8') != text]
    if args.check:
        for path in drifted:
            print(f'{path} differs from the parameter specs; run make params', file=sys.stderr)
        return 1 if drifted else 0
    for path in drifted:
        path.write_text(wanted[path], encoding='utf-8')
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
