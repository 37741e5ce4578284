"""The robot-model parameters every ANAT node declares, and the model they describe."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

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
