"""The Fast DDS profile choice of anat_ros_util.discovery, and the profiles themselves."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from anat_ros_util.discovery import (
    ANNOUNCEMENT_PERIOD_S,
    CWD_PROFILE,
    PROFILE_VARIABLES,
    PROFILES,
    profile_path,
    use_discovery_profile,
)

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


@pytest.mark.parametrize('discovery_range, name', [
    ('LOCALHOST', 'fastdds_localhost_profile.xml'), ('SUBNET', 'fastdds_profile.xml'),
    ('', 'fastdds_profile.xml'), ('SYSTEM_DEFAULT', 'fastdds_profile.xml')])
def test_the_profile_follows_the_discovery_range(tmp_path, discovery_range, name):
    """LOCALHOST takes the loopback profile; any other range the announcing one."""
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': discovery_range} if discovery_range else {}
    path = use_discovery_profile(env, cwd=tmp_path)
    assert path == str(profile_path(discovery_range)) and path.endswith(name)
    assert env[PROFILE_VARIABLES[0]] == path


@pytest.mark.parametrize('env', [
    {'FASTRTPS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'},
    {'FASTDDS_DEFAULT_PROFILES_FILE': '/etc/mine.xml'},
    {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}])
def test_a_users_choice_is_left_alone(tmp_path, env):
    """A profile named in the environment, or another RMW: nothing is set."""
    before = dict(env)
    assert use_discovery_profile(env, cwd=tmp_path) is None
    assert env == before


def test_a_profile_in_the_working_directory_is_left_alone(tmp_path):
    """Fast DDS loads DEFAULT_FASTRTPS_PROFILES.xml from there: it stays the choice."""
    (tmp_path / CWD_PROFILE).write_text('<profiles/>')
    env: dict[str, str] = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    assert use_discovery_profile(env, cwd=tmp_path) is None
    assert PROFILE_VARIABLES[0] not in env


def test_fast_dds_itself_is_the_default_rmw(tmp_path):
    """RMW_IMPLEMENTATION naming Fast DDS gets the profile."""
    env = {'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    assert use_discovery_profile(env, cwd=tmp_path) is not None


@pytest.mark.parametrize('name', sorted(set(PROFILES.values())))
def test_each_profile_announces_at_the_period_and_is_the_default(name):
    """Each file is a default participant profile announcing every 0.25 s."""
    root = ET.parse(profile_path('LOCALHOST').with_name(name)).getroot()
    participants = root.findall('p:participant', NS)
    assert len(participants) == 1 and participants[0].get('is_default_profile') == 'true'
    period = participants[0].find('p:rtps/p:builtin/p:discovery_config/'
                                  'p:leaseAnnouncement', NS)
    assert period is not None
    seconds = int(period.findtext('p:sec', '0', NS)) + \
        int(period.findtext('p:nanosec', '0', NS)) * 1e-9
    assert seconds == pytest.approx(ANNOUNCEMENT_PERIOD_S)
    # The lease is Fast DDS's own (20 s): a process stopped for seconds stays matched.
    assert participants[0].find('p:rtps/p:builtin/p:discovery_config/p:leaseDuration',
                                NS) is None


def test_the_localhost_profile_keeps_topic_data_on_the_loopback_interface():
    """Topic data on UDP at 127.0.0.1 only; discovery left to the RMW."""
    root = ET.parse(profile_path('LOCALHOST')).getroot()
    rtps = root.find('p:participant/p:rtps', NS)
    assert rtps is not None
    addresses = [a.text for a in rtps.findall('p:defaultUnicastLocatorList/p:locator/'
                                              'p:udpv4/p:address', NS)]
    assert addresses == ['127.0.0.1']
    assert len(rtps.findall('p:defaultUnicastLocatorList/p:locator', NS)) == 1
    # Discovery stays as the RMW sets it for LOCALHOST.
    assert rtps.find('p:builtin/p:metatrafficUnicastLocatorList', NS) is None
    assert rtps.find('p:builtin/p:initialPeersList', NS) is None
    assert ET.parse(profile_path('SUBNET')).getroot().find(
        'p:participant/p:rtps/p:defaultUnicastLocatorList', NS) is None
