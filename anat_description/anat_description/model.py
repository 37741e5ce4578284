"""Load the ANAT Pinocchio model, lock joints, and describe the reachable workspace.

The active (unlocked) joints keep their chain order in ``q``; every joint is 1-DOF, so
``nq == nv`` and a joint's index in ``q`` equals its index in ``v``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from anat_description.errors import ConfigError, InvalidInput
from anat_description.parameters import AnatParameters

#: The experiment's set-up: the wrist joints 6 and 7 locked at 0 [rad].
DEFAULT_LOCKED: Mapping[str, float] = {'joint6': 0.0, 'joint7': 0.0}
TOOL_FRAME = 'tool'


def default_urdf_path() -> Path:
    """Return the path of the URDF shipped with the package (also in share/ when built)."""
    return Path(str(resources.files('anat_description').joinpath('urdf/anat.urdf')))


@dataclass(frozen=True)
class Workspace:
    """Where the tool of a planar-trunk ANAT can go: a cylindrical shell around joint 2.

    ``axis_xy`` [m] is joint 2's vertical axis in the base frame; the tool's horizontal
    distance from it must lie in [r_min, r_max] and its height in [z_min, z_max] [m].
    The bounds are conservative: r_max stays short of the stretched-out singularity.
    """

    axis_xy: tuple[float, float]
    r_min: float
    r_max: float
    z_min: float
    z_max: float

    def violation(self, p: np.ndarray) -> str | None:
        """Return why point ``p`` [m] (base frame) is out of reach, or None if it is not."""
        r = math.hypot(p[0] - self.axis_xy[0], p[1] - self.axis_xy[1])
        if r > self.r_max:
            return f'{r:.4f} m from the joint-2 axis, beyond the reach {self.r_max:.4f} m'
        if r < self.r_min:
            return f'{r:.4f} m from the joint-2 axis, inside the dead zone {self.r_min:.4f} m'
        if not self.z_min <= p[2] <= self.z_max:
            return f'height {p[2]:.4f} m outside [{self.z_min:.4f}, {self.z_max:.4f}] m'
        return None


@dataclass(frozen=True)
class AnatModel:
    """A Pinocchio model of the ANAT with some joints locked, and its name maps.

    ``joint_names`` lists the active joints in ``q`` order; ``locked`` holds the lock
    values [rad or m] of the others. ``tool_frame_id`` is the frame of eq. (4)'s point.
    """

    model: pin.Model
    joint_names: tuple[str, ...]
    locked: Mapping[str, float]
    tool_frame_id: int
    urdf_path: Path
    #: name order of a message -> where each active joint's value sits in it (checked
    #: once per order: a node sees the same order every message).
    _orders: dict[tuple[str, ...], np.ndarray] = field(default_factory=dict, compare=False,
                                                       repr=False)

    @property
    def nq(self) -> int:
        """Number of active joints."""
        return int(self.model.nq)

    @property
    def name_to_index(self) -> dict[str, int]:
        """Map an active joint name to its index in ``q`` and ``v``."""
        return {name: i for i, name in enumerate(self.joint_names)}

    def index(self, name: str) -> int:
        """Return the ``q`` index of joint ``name``; raise InvalidInput naming the choices."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise InvalidInput(
                f'unknown joint {name!r}; the active joints are {list(self.joint_names)}',
                'names') from None

    def reorder(self, names: list[str] | tuple[str, ...], values: np.ndarray) -> np.ndarray:
        """Return ``values`` (given per ``names``) in model order; reject unknown or missing.

        Matching is by name, never by position: a message may list joints in any order
        and may carry locked joints, which are ignored. A name given twice is refused.
        """
        if len(names) != len(values):
            raise InvalidInput(f'{len(names)} names but {len(values)} values', 'length')
        return np.asarray(values, dtype=float)[self.order(names)]

    def order(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Where each active joint's value sits in a message listing ``names``.

        ``values[order]`` is then in model order. Checked (unknown, missing, twice) once
        per name order and cached: a node sees the same order every message.
        """
        key = tuple(names)
        cached = self._orders.get(key)
        return cached if cached is not None else self._order(key)

    def _order(self, names: tuple[str, ...]) -> np.ndarray:
        """Check the name order ``names`` and remember where each active joint is in it."""
        seen: dict[str, int] = {}
        for k, name in enumerate(names):
            if name in seen:
                raise InvalidInput(f'joint {name!r} is given twice (at {seen[name]} and {k})',
                                   'names')
            seen[name] = k
            if name not in self.locked:
                self.index(name)  # raises for an unknown name, naming the choices
        missing = [n for n in self.joint_names if n not in seen]
        if missing:
            raise InvalidInput(f'missing joints {missing}; expected {list(self.joint_names)}',
                               'names')
        order = np.array([seen[n] for n in self.joint_names], dtype=np.intp)
        if len(self._orders) < 16:  # a few orders per run; a sender that varies is not cached
            self._orders[names] = order
        return order

    def tool_position(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Tool position [m] in the base frame at ``q``, eq. (4); updates ``data``."""
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.tool_frame_id].translation.copy()

    def prismatic(self) -> np.ndarray:
        """Per active joint, whether it is prismatic (else revolute)."""
        model = self.model
        return np.array([model.joints[model.getJointId(name)].shortname().startswith(
            'JointModelP') for name in self.joint_names])

    def acceleration_limits(self, params: AnatParameters | None = None) -> np.ndarray:
        """The assumed acceleration limits [m/s^2, rad/s^2] per active joint, by type.

        A URDF carries none; they are :class:`anat_description.parameters.AnatParameters`'
        ``prismatic_acceleration`` and ``revolute_acceleration``.
        """
        p = params if params is not None else AnatParameters()
        return np.where(self.prismatic(), p.prismatic_acceleration, p.revolute_acceleration)

    def neutral(self) -> np.ndarray:
        """Mid-range configuration of the active joints [m, rad]."""
        return 0.5 * (self.model.lowerPositionLimit + self.model.upperPositionLimit)

    def workspace(
        self,
        outer_margin: float = 0.05,
        inner_fraction: float = 0.2,
        height_margin: float = 0.01,
    ) -> Workspace:
        """Return the conservative reachable :class:`Workspace` of the tool.

        ``outer_margin`` is the fraction of the reach kept clear of the stretched-out
        singularity, ``inner_fraction`` the fraction of the reach around the joint-2 axis
        treated as out of reach (folded postures run into the joint limits there), and
        ``height_margin`` [m] the clearance from both ends of the joint-1 stroke.
        Assumes the ANAT layout: joint 1 prismatic along z, then revolute joints about
        parallel vertical axes.
        """
        model = self.model
        if model.nq < 2 or self.joint_names[0] != 'joint1':
            raise ConfigError('workspace() needs joint1 and at least one planar joint active')
        data = model.createData()
        q = np.zeros(model.nq)
        q[0] = model.lowerPositionLimit[0]
        pin.framesForwardKinematics(model, data, q)
        axis = data.oMi[2].translation
        low = data.oMf[self.tool_frame_id].translation.copy()
        q[0] = model.upperPositionLimit[0]
        high = self.tool_position(data, q)
        reach = math.hypot(low[0] - axis[0], low[1] - axis[1])
        return Workspace(
            axis_xy=(float(axis[0]), float(axis[1])),
            r_min=inner_fraction * reach,
            r_max=(1.0 - outer_margin) * reach,
            z_min=float(low[2]) + height_margin,
            z_max=float(high[2]) - height_margin,
        )


def load_model(
    urdf_path: str | Path | None = None,
    locked: Mapping[str, float] | None = None,
) -> AnatModel:
    """Load the ANAT URDF into Pinocchio and lock the joints named in ``locked``.

    ``urdf_path`` defaults to the shipped model; ``locked`` maps joint names to the
    value they are held at [rad or m] and defaults to :data:`DEFAULT_LOCKED`
    (joints 6 and 7 at 0, as in the experiment). Pass ``{}`` for the full 7-DOF model.
    Viscous friction F_i is read from the URDF's ``<dynamics damping>`` into
    ``model.damping``.
    """
    path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
    if not path.is_file():
        raise ConfigError(f'urdf_path = {str(path)!r} is not a readable file')
    locks = dict(DEFAULT_LOCKED if locked is None else locked)
    full = pin.buildModelFromUrdf(str(path))
    if not full.existFrame(TOOL_FRAME):
        raise ConfigError(f'the URDF {path} has no frame named {TOOL_FRAME!r}')
    names = [str(n) for n in full.names[1:]]
    for name, value in locks.items():
        if name not in names:
            raise ConfigError(f'locked joint {name!r} is not in the model; joints: {names}')
        if not math.isfinite(float(value)):
            raise ConfigError(f'locked[{name!r}] = {value} must be finite')
    if any(full.joints[j].nq != 1 or full.joints[j].nv != 1 for j in range(1, full.njoints)):
        raise ConfigError('every joint of the model must have one degree of freedom')
    q_lock = pin.neutral(full)
    for name, value in locks.items():
        q_lock[full.joints[full.getJointId(name)].idx_q] = float(value)
    if locks:
        model = pin.buildReducedModel(full, [full.getJointId(n) for n in locks], q_lock)
    else:
        model = full
    active = tuple(str(n) for n in model.names[1:])
    return AnatModel(
        model=model,
        joint_names=active,
        locked=locks,
        tool_frame_id=int(model.getFrameId(TOOL_FRAME)),
        urdf_path=path,
    )


def load_model_from_parameters(urdf_path: str, locked_joints: list[str] | tuple[str, ...],
                               locked_positions: list[float] | tuple[float, ...]
                               ) -> AnatModel:
    """:func:`load_model` from node parameters: '' means the shipped URDF.

    ``locked_joints`` and ``locked_positions`` [rad or m] are parallel lists.
    """
    if len(locked_joints) != len(locked_positions):
        raise ConfigError(f'locked_joints has {len(locked_joints)} names but '
                          f'locked_positions has {len(locked_positions)} values')
    locks = {str(n): float(p) for n, p in zip(locked_joints, locked_positions, strict=True)}
    return load_model(urdf_path or None, locks)
