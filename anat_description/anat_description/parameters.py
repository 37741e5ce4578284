"""The physical numbers of the ANAT model: the one place where they live.

**Every number in this file is an assumption.** The paper (Table 1, eq. (4)) gives the
kinematic structure and the symbols L, L1..L4, but no lengths, masses, inertias, friction
or limits. The defaults below describe a plausible table-top modular trunk: a vertical
carriage on a 0.5 m stroke (joint 1, prismatic, q1 = d1), four modules of 0.15 m whose
joints (2-5) turn about parallel vertical axes, and a two-axis wrist (joints 6-7) that
the experiment locks. Aluminium modules with a geared DC motor each weigh about 1 kg.

Change a number here, then regenerate the shipped URDF with ``anat_urdf`` (a test fails
while ``urdf/anat.urdf`` and this file disagree). Frames follow Craig's modified
Denavit-Hartenberg convention of Table 1: frame i sits on joint i's axis, z along it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from anat_description.errors import ConfigError
from anat_description.validation import require_positive, require_vector


@dataclass(frozen=True)
class AnatParameters:
    """Geometry, inertia, friction and limits of an ANAT with ``n_modules`` planar joints.

    Lengths in [m], masses in [kg], angles in [rad], viscous friction F_i in [N.s/m] for
    the prismatic joint and [N.m.s/rad] for revolute joints, efforts in [N] / [N.m].
    """

    # Kinematics, Table 1 and eq. (4).
    L: float = 0.15  # [m] module length: a2 = a3 = a4
    L1: float = 0.10  # [m] a1: carriage axis to joint 2 axis
    L2: float = 0.05  # [m] d5: height of the wrist above the module plane
    L3: float = 0.08  # [m] a5: joint 5 axis to joint 6 axis
    L4: float = 0.06  # [m] -d7: joint 6 axis to the tool point
    n_modules: int = 4  # revolute joints on parallel axes (joints 2..n_modules+1)

    # Inertia. Links are modelled as solid boxes of the given section.
    carriage_mass: float = 2.5  # [kg] link 1, moved by the prismatic joint
    module_mass: float = 1.0  # [kg] each module link of length L
    last_module_mass: float = 0.6  # [kg] the module link that carries the wrist (length L3)
    wrist_mass: float = 0.2  # [kg] link 6
    tool_mass: float = 0.1  # [kg] link 7 with the tool
    section: float = 0.06  # [m] square cross-section of the links, for their inertia

    # Limits and viscous friction (the F of eq. (1)).
    stroke: tuple[float, float] = (0.0, 0.5)  # [m] joint 1 travel
    prismatic_velocity: float = 0.5  # [m/s]
    prismatic_effort: float = 250.0  # [N], ~4x the weight it lifts
    prismatic_damping: float = 5.0  # [N.s/m]
    module_limit: float = 2.6  # [rad] symmetric, joints 2..n_modules+1
    module_velocity: float = 2.0  # [rad/s]
    # [N.m], joint 2 first; the joints near the base carry the longest lever.
    module_effort: tuple[float, ...] = (20.0, 15.0, 10.0, 5.0)
    module_damping: tuple[float, ...] = (0.5, 0.4, 0.3, 0.2)  # [N.m.s/rad]
    wrist_limit: float = 1.57  # [rad] symmetric, joints 6 and 7
    wrist_velocity: float = 2.0  # [rad/s]
    wrist_effort: float = 3.0  # [N.m]
    wrist_damping: float = 0.05  # [N.m.s/rad]
    gravity: tuple[float, float, float] = field(default=(0.0, 0.0, -9.81))  # [m/s^2]
    # Acceleration limits: a URDF has none (ros2_control keeps them in joint_limits
    # YAML); the plan check of anat_control uses these, per joint type.
    prismatic_acceleration: float = 5.0  # [m/s^2] joint 1, half of g
    revolute_acceleration: float = 30.0  # [rad/s^2] every revolute joint

    def __post_init__(self) -> None:
        """Check every field; raise ConfigError naming the field, value and rule."""
        if int(self.n_modules) != self.n_modules or self.n_modules < 1:
            raise ConfigError(f'n_modules = {self.n_modules} must be an integer >= 1')
        for name in ('L', 'L1', 'L3', 'carriage_mass', 'module_mass', 'last_module_mass',
                     'wrist_mass', 'tool_mass', 'section', 'prismatic_velocity',
                     'prismatic_effort', 'module_limit', 'module_velocity', 'wrist_limit',
                     'wrist_velocity', 'wrist_effort', 'prismatic_acceleration',
                     'revolute_acceleration'):
            require_positive(name, getattr(self, name))
        for name in ('L2', 'L4', 'prismatic_damping', 'wrist_damping'):
            require_positive(name, getattr(self, name), allow_zero=True)
        lower, upper = require_vector('stroke', self.stroke, 2)
        if not lower < upper:
            raise ConfigError(f'stroke = {self.stroke} must have lower < upper')
        require_vector('module_effort', self.module_effort, self.n_modules, positive=True)
        require_vector('module_damping', self.module_damping, self.n_modules,
                       positive=True, allow_zero=True)
        require_vector('gravity', self.gravity, 3)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """All joint names in chain order: joint1 (prismatic) .. joint{n_modules+3}."""
        return tuple(f'joint{i}' for i in range(1, self.n_modules + 4))
