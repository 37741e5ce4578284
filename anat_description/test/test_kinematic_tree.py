"""The URDF's tree as tf carries it: per joint, the child link's pose in its parent's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_description.errors import ConfigError
from anat_description.kinematic_tree import KinematicTree
from anat_description.model import default_urdf_path

#: A URDF with what the ANAT's has not: a continuous joint, a floating one, fixed joints
#: in a row, a fixed joint between two moving ones, joint origins with rotations.
BRANCHY = """<?xml version="1.0"?>
<robot name="branchy">
  <link name="base"/>
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="e"/>
  <link name="free"/>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="a"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="mount" type="fixed">
    <parent link="a"/><child link="b"/><origin xyz="0 0 0.5" rpy="0 0.4 0"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="b"/><child link="c"/><origin xyz="0.05 0 0" rpy="0.1 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="c"/><child link="d"/><origin xyz="0 0.1 0" rpy="0 0 0.7"/>
  </joint>
  <joint name="tip" type="fixed">
    <parent link="d"/><child link="e"/><origin xyz="0.2 0 0" rpy="0.5 0 0"/>
  </joint>
  <joint name="loose" type="floating">
    <parent link="base"/><child link="free"/>
  </joint>
</robot>
"""


def chained(tree: KinematicTree, positions: dict[str, float], link: str) -> pin.SE3:
    """``link``'s pose in the root's frame, the product of the tree's transforms."""
    parent_of = {j.child: (j.parent, pose) for j, pose in
                 (*tree.moving_transforms(positions), *tree.fixed_transforms())}
    pose = pin.SE3.Identity()
    while link != tree.root:
        link, step = parent_of[link]
        pose = step * pose
    return pose


def test_the_anat_tree_is_its_urdf():
    """Seven moving joints base_link -> link1 ... link7, the tool fixed on link7."""
    tree = KinematicTree.from_urdf(default_urdf_path().read_text(encoding='utf-8'))
    assert tree.root == 'base_link'
    assert [(j.name, j.parent, j.child) for j in tree.moving] == [
        (f'joint{i}', 'base_link' if i == 1 else f'link{i - 1}', f'link{i}')
        for i in range(1, 8)]
    assert [(j.name, j.parent, j.child) for j in tree.fixed] == [('tool_joint', 'link7',
                                                                   'tool')]
    assert tree.skipped == ()


def test_the_chained_transforms_are_the_models_frame_placements(rng):
    """At random q, every link's chained pose equals Pinocchio's oMf of it."""
    tree = KinematicTree.from_urdf(default_urdf_path().read_text(encoding='utf-8'))
    model = tree.model
    data = model.createData()
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        pin.framesForwardKinematics(model, data, q)
        positions = {f'joint{i + 1}': q[i] for i in range(7)}
        for link in tree.links:
            expected = data.oMf[model.getFrameId(link)]
            assert np.allclose(chained(tree, positions, link).homogeneous,
                               expected.homogeneous, atol=1e-12), link


def test_continuous_fixed_chains_and_floating_joints(rng):
    """A continuous joint takes its angle; fixed joints in a row compose; floating is left out.

    Each link's chained pose equals the model's frame placement at the q those
    positions give (the continuous joint as cos, sin).
    """
    tree = KinematicTree.from_urdf(BRANCHY)
    assert {j.name for j in tree.moving} == {'spin', 'slide'}
    assert {j.name for j in tree.fixed} == {'mount', 'flange', 'tip'}
    assert tree.skipped == ('loose',)
    model = tree.model
    data = model.createData()
    angle, slide = 2.5, 0.3
    q = pin.neutral(model)
    spin = model.joints[model.getJointId('spin')]
    q[spin.idx_q:spin.idx_q + 2] = np.cos(angle), np.sin(angle)
    q[model.joints[model.getJointId('slide')].idx_q] = slide
    pin.framesForwardKinematics(model, data, q)
    for link in ('a', 'b', 'c', 'd', 'e'):
        pose = chained(tree, {'spin': angle, 'slide': slide, 'unknown': 1.0}, link)
        assert np.allclose(pose.homogeneous, data.oMf[model.getFrameId(link)].homogeneous,
                           atol=1e-12), link


def test_only_the_named_joints_are_sent():
    """As robot_state_publisher: the joints a message names, no others."""
    tree = KinematicTree.from_urdf(default_urdf_path().read_text(encoding='utf-8'))
    sent = tree.moving_transforms({'joint3': 0.1, 'joint1': 0.2, 'tool_joint': 0.0})
    assert [j.name for j, _ in sent] == ['joint3', 'joint1']


@pytest.mark.parametrize('text', ['', '  ', '<robot>', 'not xml'])
def test_a_description_that_is_no_urdf_is_refused(text):
    """Empty or unreadable text: ConfigError saying so."""
    with pytest.raises(ConfigError, match='robot description'):
        KinematicTree.from_urdf(text)
