"""The URDF's joints as parent-link -> child-link transforms, as tf carries them.

What ``robot_state_publisher`` sends: per joint of the URDF, the pose of its child link
in its parent link's frame; a moving joint's at the joint's position (``/tf``), a fixed
joint's once (``/tf_static``). Pure: built on the Pinocchio model of the whole URDF
(no joint locked), whose frames keep the URDF's tree (a link is a BODY frame, a joint a
JOINT or FIXED_JOINT frame, each with its ``parentFrame``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError


@dataclass(frozen=True)
class TreeJoint:
    """One URDF joint between two links; ``joint_id`` is Pinocchio's (0 when fixed)."""

    name: str
    parent: str  # the parent link
    child: str  # the child link
    joint_id: int


class KinematicTree:
    """The moving and fixed joints of a URDF, and the transforms tf publishes for them.

    Every 1-DOF joint (revolute, continuous, prismatic) is a moving one; floating and
    planar joints are left out, as ``robot_state_publisher`` leaves floating ones
    (``skipped`` names them).
    """

    def __init__(self, model: pin.Model) -> None:
        """Read the tree from ``model``'s frames (a model of the whole URDF)."""
        self.model = model
        self.data = model.createData()
        frames = model.frames
        bodies = {int(f.parentFrame): f for f in frames if f.type == pin.FrameType.BODY}
        if not bodies:
            raise ConfigError('the URDF has no link')
        self.root = str(frames[1].name) if len(frames) > 1 else ''
        moving, fixed, skipped = [], [], []
        for index, frame in enumerate(frames):
            if index == 0 or frame.type not in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT):
                continue
            child = bodies.get(index)
            if child is None:
                continue
            joint = TreeJoint(str(frame.name), str(frames[frame.parentFrame].name),
                              str(child.name), int(frame.parentJoint)
                              if frame.type == pin.FrameType.JOINT else 0)
            if frame.type == pin.FrameType.FIXED_JOINT:
                fixed.append(joint)
            elif model.joints[joint.joint_id].nv == 1:
                moving.append(joint)
            else:
                skipped.append(joint.name)
        self.moving: tuple[TreeJoint, ...] = tuple(moving)
        self.fixed: tuple[TreeJoint, ...] = tuple(fixed)
        self.skipped: tuple[str, ...] = tuple(skipped)
        self._by_name = {j.name: j for j in moving}
        self._frame_id = {str(f.name): i for i, f in enumerate(frames)
                          if f.type == pin.FrameType.BODY}
        self.q = pin.neutral(model)

    @classmethod
    def from_urdf(cls, urdf_xml: str) -> KinematicTree:
        """The tree of the URDF text ``urdf_xml``; ConfigError when it does not parse."""
        if not urdf_xml.strip():
            raise ConfigError('the robot description is empty')
        try:
            model = pin.buildModelFromXML(urdf_xml)
        except (RuntimeError, ValueError) as exc:
            raise ConfigError(f'the robot description is not a URDF Pinocchio reads: {exc}'
                              ) from None
        return cls(model)

    @property
    def links(self) -> tuple[str, ...]:
        """Every link, the root first."""
        return (self.root, *(j.child for j in (*self.moving, *self.fixed)))

    def _link_placement(self, link: str) -> pin.SE3:
        """The link's frame in the frame of the joint that carries it."""
        return self.model.frames[self._frame_id[link]].placement

    def fixed_transforms(self) -> list[tuple[TreeJoint, pin.SE3]]:
        """Per fixed joint, its child link's pose in its parent link's frame."""
        return [(j, self._link_placement(j.parent).actInv(self._link_placement(j.child)))
                for j in self.fixed]

    def moving_transforms(self, positions: Mapping[str, float]
                          ) -> list[tuple[TreeJoint, pin.SE3]]:
        """Per moving joint named in ``positions`` [m or rad], its child link's pose.

        As robot_state_publisher does: the joints the message names, in the message's
        order; names that are not moving joints of the URDF are ignored.
        """
        model, q = self.model, self.q
        named = [(self._by_name[name], float(value)) for name, value in positions.items()
                 if name in self._by_name]
        for joint, value in named:
            jmodel = model.joints[joint.joint_id]
            if jmodel.nq == 2:  # continuous: (cos, sin) of the angle
                q[jmodel.idx_q:jmodel.idx_q + 2] = (np.cos(value), np.sin(value))
            else:
                q[jmodel.idx_q] = value
        pin.forwardKinematics(model, self.data, q)
        out = []
        for joint, _ in named:
            # parent link -> parent joint -> this joint (at q) -> child link
            pose = self._link_placement(joint.parent).actInv(
                self.data.liMi[joint.joint_id].act(self._link_placement(joint.child)))
            out.append((joint, pose))
        return out
