"""anat_experiment's own choices, before any process starts."""

from __future__ import annotations

import pytest

from anat_description.errors import ConfigError
from anat_experiment.experiment_cli import END_LINGER_NS, choose_domain_id, run_over


def test_domain_id_comes_from_the_option_the_environment_or_is_picked():
    """--domain-id wins, then an exported ROS_DOMAIN_ID; only without both is one picked."""
    assert choose_domain_id(7, {'ROS_DOMAIN_ID': '9'}) == (7, False)
    assert choose_domain_id(None, {'ROS_DOMAIN_ID': '9'}) == (9, False)
    domain, picked = choose_domain_id(None, {})
    assert picked and 10 <= domain < 100
    assert choose_domain_id(None, {'ROS_DOMAIN_ID': ' '})[1]
    with pytest.raises(ConfigError, match="ROS_DOMAIN_ID = 'x' must be an integer"):
        choose_domain_id(None, {'ROS_DOMAIN_ID': 'x'})


def test_the_run_is_over_when_every_stream_reached_the_end():
    """Each recorded stream at the end; a stream not recorded is not waited for."""
    end = 10_000
    assert not run_over(None, 20_000, 20_000, 20_000)  # no timeline yet
    assert run_over(end, end, end, end)
    assert not run_over(end, end - 1, end, end)
    assert not run_over(end, end, end, end - 1)
    assert run_over(end, end, None, None)


def test_a_controller_that_held_through_the_end_still_ends_the_run():
    """No tracking error up to the end (it held for want of a reference): still over.

    Once the tool stream is END_LINGER_NS past the end, whether some errors came or none.
    """
    end = 10_000
    for error in (-1, end // 2):
        assert not run_over(end, end, error, end)
        assert not run_over(end, end + END_LINGER_NS - 1, error, end)
        assert run_over(end, end + END_LINGER_NS, error, end)
