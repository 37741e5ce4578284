"""ANAT robot description: parameters, URDF and the Pinocchio model."""

from anat_description.errors import (
    AnatError,
    ConfigError,
    InvalidInput,
    ProtocolError,
    UnreachableTarget,
)
from anat_description.model import (
    DEFAULT_LOCKED,
    AnatModel,
    Workspace,
    default_urdf_path,
    load_model,
)
from anat_description.parameters import AnatParameters

__all__ = [
    'DEFAULT_LOCKED',
    'AnatError',
    'AnatModel',
    'AnatParameters',
    'ConfigError',
    'InvalidInput',
    'ProtocolError',
    'UnreachableTarget',
    'Workspace',
    'default_urdf_path',
    'load_model',
]
