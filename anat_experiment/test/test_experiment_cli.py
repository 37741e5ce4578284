"""anat_experiment's own choices, before any process starts."""

from __future__ import annotations

import pytest

from anat_description.errors import ConfigError
from anat_experiment.experiment_cli import choose_domain_id


def test_domain_id_comes_from_the_option_the_environment_or_is_picked():
    """--domain-id wins, then an exported ROS_DOMAIN_ID; only without both is one picked."""
    assert choose_domain_id(7, {'ROS_DOMAIN_ID': '9'}) == (7, False)
    assert choose_domain_id(None, {'ROS_DOMAIN_ID': '9'}) == (9, False)
    domain, picked = choose_domain_id(None, {})
    assert picked and 10 <= domain < 100
    assert choose_domain_id(None, {'ROS_DOMAIN_ID': ' '})[1]
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID = 'x' must be an integer"):
        choose_domain_id(None, {'ROS_DOMAIN_ID': 'x'})
