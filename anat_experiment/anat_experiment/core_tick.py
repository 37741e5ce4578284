"""One whole tick of the loop's cores, all allocated beforehand. Pure (no rclpy).

The benchmark times it and its parts (``anat_benchmark``, section 1).
"""

from __future__ import annotations

from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator
from anat_control.laws import TorqueOutput, make_law
from anat_description.model import AnatModel
from anat_hw_bridge.plant import Plant, PlantState
from anat_trajectory.rectangle import Rectangle, RectangleConfig


def gains_for(n: int) -> HierarchicalConfig:
    """The paper's gains for the 5-joint ANAT; for other chains joint 1's and joint 4's."""
    if n == len(HierarchicalConfig().kp):
        return HierarchicalConfig()
    return HierarchicalConfig((80.0,) + (25.0,) * (n - 1), (80.0,) + (12.0,) * (n - 1))


class CoreTick:
    """The loop's cores on ``anat`` along the default rectangle, ``count`` ticks of ``dt``.

    ``tick(k)``: one whole tick (the rectangle sample, the IK step, the checked law and
    its output stage, the plant step), with everything allocated beforehand.
    """

    def __init__(self, anat: AnatModel, count: int, dt: float = 1e-3) -> None:
        """The references along ``count`` + 300 ticks, the plant at the first."""
        self.model, self.n, self.dt = anat.model, anat.nq, dt
        self.rect = Rectangle(RectangleConfig(laps=100))
        self.ik = ClikIntegrator(anat)
        self.output = TorqueOutput(make_law('hierarchical', self.model, gains_for(self.n)),
                                   self.model)
        self.plant = Plant(self.model)
        s0 = self.rect.sample(0.0)
        self.refs = [self.ik.start(s0.x, s0.x_dot, s0.x_ddot)]
        self.samples = [self.rect.sample(k * dt) for k in range(count + 300)]
        for s in self.samples[1:]:
            self.refs.append(self.ik.step(self.refs[-1], s.x, s.x_dot, s.x_ddot, dt))
        self.state = PlantState(self.refs[0].q.copy(), self.refs[0].v.copy())

    def tick(self, k: int) -> None:
        """Tick ``k`` (0 <= k < count + 300)."""
        s = self.rect.sample(k * self.dt)
        r = self.ik.step(self.refs[k], s.x, s.x_dot, s.x_ddot, self.dt)
        command = self.output.compute(self.state.q, self.state.v, r.q, r.v, r.a)
        self.plant.step(self.state, command.tau, self.dt)
