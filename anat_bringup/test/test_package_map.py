"""The package picture's floors and arrows, on small graphs."""

from __future__ import annotations

import pytest

from anat_bringup.package_map import floors, reduced, svg
from anat_description.errors import ConfigError

CHAIN = {'robot': set(), 'toolbox': {'robot'}, 'control': {'robot', 'toolbox'},
         'app': {'control', 'robot', 'toolbox'}}


def test_a_floor_is_the_longest_chain_of_imports_below():
    """Floor 0 imports none of ours; every other sits one above its highest import."""
    assert floors(CHAIN) == {'robot': 0, 'toolbox': 1, 'control': 2, 'app': 3}


def test_a_cycle_is_refused_by_name():
    """Two packages importing each other have no floors: ConfigError names the cycle."""
    with pytest.raises(ConfigError, match='import cycle a -> b -> a'):
        floors({'a': {'b'}, 'b': {'a'}})


def test_only_the_imports_no_chain_implies_are_drawn():
    """The transitive reduction: app -> control -> toolbox -> robot, one arrow each."""
    assert reduced(CHAIN) == {'robot': set(), 'toolbox': {'robot'}, 'control': {'toolbox'},
                              'app': {'control'}}
    drawing = svg(CHAIN)
    assert drawing.count('<line ') == 3 and drawing.count('>floor ') == 4
