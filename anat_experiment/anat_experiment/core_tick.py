"""One whole tick of the loop's cores, and what it costs on this machine now. Pure (no rclpy).

The benchmark times its parts (``anat_benchmark``, section 1); the real-time graph tests
read the machine's speed from :func:`tick_wall_us`.
"""

from __future__ import annotations

import time

from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator
from anat_control.laws import TorqueOutput, make_law
from anat_description.model import AnatModel, load_model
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


def tick_wall_us(seconds: float = 1.0, anat: AnatModel | None = None) -> float:
    """The mean wall-clock time of a whole tick of the cores, now, on this machine [us].

    Ticks in a loop for ``seconds`` of wall clock, beside whatever else the machine runs:
    the mean (wall time / ticks), not the median of the benchmark's rows, so that the time
    the process did not get the CPU (other processes, a host that steals the vCPU) counts.
    About 64 us on a quiet 2-core EPYC machine (``bench/results.md``); the real-time tests
    choose their rate from it (``ros_helpers.realtime_rate``).
    """
    cores = CoreTick(anat or load_model(), 1000)
    for k in range(50):
        cores.tick(k)
    ticks, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        k = ticks % 1000
        if k == 0:  # from the start of the references, the plant with them
            cores.state = PlantState(cores.refs[0].q.copy(), cores.refs[0].v.copy())
        cores.tick(k)
        ticks += 1
    return elapsed / ticks * 1e6
