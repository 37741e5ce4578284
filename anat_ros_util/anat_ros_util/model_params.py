"""The robot-model parameters every ANAT node declares, and the model they describe."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from anat_description.hold import HoldConfig
from anat_description.model import AnatModel, load_model_from_parameters
from anat_ros_util.params import ParamSpec

#: Declared by every node (all read-only): which URDF, which joints are locked where.
MODEL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('urdf_path', '', "robot model; '' = the URDF shipped in anat_description",
              read_only=True),
    ParamSpec('locked_joints', ['joint6', 'joint7'], 'joints held fixed', read_only=True),
    ParamSpec('locked_positions', [0.0, 0.0], 'their values [rad or m]', read_only=True),
)


def model_from_values(values: Mapping[str, Any]) -> AnatModel:
    """Load the robot model that the MODEL_PARAMS values describe."""
    return load_model_from_parameters(str(values['urdf_path']), list(values['locked_joints']),
                                      [float(p) for p in values['locked_positions']])


def hold_params(which: str) -> tuple[ParamSpec, ...]:
    """The gains of a :class:`anat_description.hold.GravityHold`, ``which`` naming it."""
    return (
        ParamSpec('hold_bandwidth', 50.0, f'{which} PD bandwidth w [rad/s]: Kp = m w^2, '
                  'Kd = 2 zeta m w, m the inertia each joint feels; plus gravity', 1.0, 500.0,
                  read_only=True),
        ParamSpec('hold_damping_ratio', 1.0, f'{which} PD damping ratio zeta', 0.1, 10.0,
                  read_only=True),
    )


def hold_from_values(values: Mapping[str, Any]) -> HoldConfig:
    """The HoldConfig that the :func:`hold_params` values describe."""
    return HoldConfig(bandwidth=float(values['hold_bandwidth']),
                      damping_ratio=float(values['hold_damping_ratio']))
