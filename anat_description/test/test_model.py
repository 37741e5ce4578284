"""The URDF and the Pinocchio model follow Table 1 and eq. (4)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from anat_description.errors import ConfigError, InvalidInput
from anat_description.model import default_urdf_path, load_model
from anat_description.parameters import AnatParameters
from anat_description.testing import random_q
from anat_description.urdf_builder import make_urdf


def eq4(q: np.ndarray, p: AnatParameters) -> np.ndarray:
    """Eq. (4) of the paper, written out, for the 7 joint values q1..q7."""
    q1, q2, q3, q4, q5, q6, _ = q
    c2, s2 = math.cos(q2), math.sin(q2)
    c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
    c234, s234 = math.cos(q2 + q3 + q4), math.sin(q2 + q3 + q4)
    c2345, s2345 = math.cos(q2 + q3 + q4 + q5), math.sin(q2 + q3 + q4 + q5)
    s6, c6 = math.sin(q6), math.cos(q6)
    return np.array([
        p.L4 * c2345 * s6 + p.L3 * c2345 + p.L * (c234 + c23 + c2) + p.L1,
        p.L4 * s2345 * s6 + p.L3 * s2345 + p.L * (s234 + s23 + s2),
        -p.L4 * c6 + p.L2 + q1,
    ])


def test_full_model_tool_matches_eq4(anat_full, rng):
    """At random 7-joint configurations the tool frame sits where eq. (4) says, to 1e-9."""
    data = anat_full.model.createData()
    p = AnatParameters()
    assert anat_full.joint_names == p.joint_names
    for _ in range(200):
        q = random_q(anat_full, rng)
        np.testing.assert_allclose(anat_full.tool_position(data, q), eq4(q, p), atol=1e-9)


def test_locked_model_tool_matches_eq4(rng):
    """With joints 6 and 7 locked (at 0 or elsewhere) the 5-DOF model still obeys eq. (4)."""
    p = AnatParameters()
    for locks in ({'joint6': 0.0, 'joint7': 0.0}, {'joint6': 0.7, 'joint7': -1.1}):
        anat = load_model(locked=locks)
        assert anat.joint_names == ('joint1', 'joint2', 'joint3', 'joint4', 'joint5')
        data = anat.model.createData()
        for _ in range(100):
            q = random_q(anat, rng)
            full_q = np.concatenate([q, [locks['joint6'], locks['joint7']]])
            np.testing.assert_allclose(anat.tool_position(data, q), eq4(full_q, p),
                                       atol=1e-9)


def test_default_lock_is_the_experiment(anat):
    """By default joints 6 and 7 are locked at 0 and five joints remain active."""
    assert dict(anat.locked) == {'joint6': 0.0, 'joint7': 0.0}
    assert anat.nq == 5
    assert anat.model.names[1] == 'joint1'


def test_shipped_urdf_is_generated_from_parameters():
    """The shipped URDF is exactly what the parameters generate (one source of numbers)."""
    assert default_urdf_path().read_text(encoding='utf-8') == make_urdf(AnatParameters())


def test_model_carries_friction_and_limits(anat_full):
    """F_i, effort, velocity and position limits in the model come from the parameters."""
    p = AnatParameters()
    m = anat_full.model
    np.testing.assert_allclose(m.damping, [p.prismatic_damping, *p.module_damping,
                                           p.wrist_damping, p.wrist_damping])
    np.testing.assert_allclose(m.effortLimit, [p.prismatic_effort, *p.module_effort,
                                               p.wrist_effort, p.wrist_effort])
    np.testing.assert_allclose(m.lowerPositionLimit[:2], [p.stroke[0], -p.module_limit])
    np.testing.assert_allclose(m.velocityLimit[0], p.prismatic_velocity)
    total = p.carriage_mass + 3 * p.module_mass + p.last_module_mass + p.wrist_mass \
        + p.tool_mass
    assert sum(inertia.mass for inertia in m.inertias) == pytest.approx(total)


def test_joint_types_follow_table1():
    """Joint 1 is prismatic, joints 2-7 revolute, all about their local z axes."""
    root = ET.fromstring(make_urdf())
    joints = [j for j in root.iter('joint') if j.get('type') != 'fixed']
    assert [j.get('type') for j in joints] == ['prismatic'] + ['revolute'] * 6
    assert all(j.find('axis').get('xyz') == '0 0 1' for j in joints)


def test_parameters_are_validated():
    """A bad parameter is refused with its name and the rule."""
    with pytest.raises(ConfigError, match=r'L = -0.1 must be > 0'):
        AnatParameters(L=-0.1)
    with pytest.raises(ConfigError, match=r'module_effort has 2 values, expected 4'):
        AnatParameters(module_effort=(1.0, 2.0))
    with pytest.raises(ConfigError, match=r'stroke'):
        AnatParameters(stroke=(0.5, 0.1))
    with pytest.raises(ConfigError, match=r'module_mass = nan must be a finite'):
        AnatParameters(module_mass=float('nan'))


def test_more_modules_generate_a_longer_chain(tmp_path):
    """An ANAT of 6 modules has 9 joints and its tool reaches 6 modules out."""
    p = AnatParameters(n_modules=6, module_effort=(5.0,) * 6, module_damping=(0.1,) * 6)
    path = tmp_path / 'anat6.urdf'
    path.write_text(make_urdf(p), encoding='utf-8')
    anat = load_model(path, locked={'joint8': 0.0, 'joint9': 0.0})
    assert anat.nq == 7
    tool = anat.tool_position(anat.model.createData(), np.zeros(7))
    np.testing.assert_allclose(tool, [p.L1 + 5 * p.L + p.L3, 0.0, p.L2 - p.L4], atol=1e-12)


def test_bad_lock_and_path_are_refused(tmp_path):
    """Locking an unknown joint or loading a missing file names the problem."""
    with pytest.raises(ConfigError, match=r"locked joint 'joint9' is not in the model"):
        load_model(locked={'joint9': 0.0})
    with pytest.raises(ConfigError, match=r'is not a readable file'):
        load_model(tmp_path / 'missing.urdf')


def test_reorder_matches_by_name(anat):
    """Values given in any order, with locked joints mixed in, come back in model order."""
    names = ['joint5', 'joint7', 'joint1', 'joint3', 'joint2', 'joint4']
    values = np.array([5.0, 7.0, 1.0, 3.0, 2.0, 4.0])
    np.testing.assert_array_equal(anat.reorder(names, values), [1, 2, 3, 4, 5])
    assert anat.name_to_index == {f'joint{i + 1}': i for i in range(5)}
    with pytest.raises(InvalidInput, match=r"missing joints \['joint4'\]"):
        anat.reorder(names[:-1], values[:-1])
    with pytest.raises(InvalidInput, match=r"unknown joint 'elbow'"):
        anat.reorder(['elbow'] + names[1:], values)
    # The same order again (now from the cache), other values: still by name.
    np.testing.assert_array_equal(anat.reorder(names, values * 2), [2, 4, 6, 8, 10])
    with pytest.raises(InvalidInput, match=r'2 names but 3 values'):
        anat.reorder(names[:2], values[:3])
    np.testing.assert_array_equal(anat.order(names), [2, 4, 3, 5, 0])  # where each sits


def test_reorder_refuses_a_joint_given_twice(anat):
    """A duplicated name would let one value overwrite another: refused, naming it."""
    names = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint1']
    with pytest.raises(InvalidInput, match=r"joint 'joint1' is given twice \(at 0 and 5\)"):
        anat.reorder(names, np.arange(6.0))
    with pytest.raises(InvalidInput, match='given twice'):  # and again: never cached
        anat.reorder(names, np.arange(6.0))


def test_workspace_reach_is_the_stretched_arm(anat):
    """The workspace's outer radius is the stretched-out reach less the margin."""
    p = AnatParameters()
    ws = anat.workspace(outer_margin=0.0)
    assert ws.axis_xy == pytest.approx((p.L1, 0.0))
    assert ws.r_max == pytest.approx(3 * p.L + p.L3)
    assert ws.violation(np.array([p.L1 + 0.3, 0.0, 0.2])) is None
    assert 'beyond the reach' in ws.violation(np.array([p.L1 + 0.6, 0.0, 0.2]))
    assert 'height' in ws.violation(np.array([p.L1 + 0.3, 0.0, 0.9]))
