"""Per-call cost of the control-loop cores, printed against the 1 kHz tick budget.

Figures vary run to run on a shared machine; compare the rows of one run as ratios.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

import numpy as np

from anat_control.hierarchical import HierarchicalConfig
from anat_control.ik import ClikIntegrator
from anat_control.laws import TorqueOutput, make_law
from anat_description.model import load_model
from anat_hw_bridge.plant import Plant, PlantState
from anat_trajectory.rectangle import Rectangle, RectangleConfig


def time_calls(fn: Callable[[int], object], count: int) -> np.ndarray:
    """Call ``fn(k)`` for k = 0..count-1 after a warm-up; return each call's time [us]."""
    for k in range(min(100, count)):
        fn(k)
    out = np.empty(count)
    for k in range(count):
        start = time.perf_counter_ns()
        fn(k)
        out[k] = (time.perf_counter_ns() - start) * 1e-3
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Time each core on the default rectangle and print median, p99 and max [us]."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--count', type=int, default=3000, help='calls per row')
    parser.add_argument('--rate', type=float, default=1000.0, help='control rate [Hz]')
    args = parser.parse_args(argv)
    dt = 1.0 / args.rate
    anat = load_model()
    rect = Rectangle(RectangleConfig(laps=100))
    ik = ClikIntegrator(anat)
    output = TorqueOutput(make_law('hierarchical', anat.model, HierarchicalConfig()),
                          anat.model)
    plant = Plant(anat.model)
    s0 = rect.sample(0.0)
    ref = ik.start(s0.x, s0.x_dot, s0.x_ddot)
    state = PlantState(ref.q.copy(), ref.v.copy())
    samples = [rect.sample(k * dt) for k in range(args.count + 100)]
    refs = [ref]
    for s in samples[1:]:
        refs.append(ik.step(refs[-1], s.x, s.x_dot, s.x_ddot, dt))

    def tick(k: int) -> None:
        s = rect.sample(k * dt)
        r = ik.step(refs[k], s.x, s.x_dot, s.x_ddot, dt)
        command = output.compute(state.q, state.v, r.q, r.v, r.a)
        plant.step(state, command.tau, dt)

    rows = {
        'rectangle.sample': lambda k: rect.sample(k * dt),
        'ik.step (CLIK, eq. 3)': lambda k: ik.step(refs[k], samples[k].x, samples[k].x_dot,
                                                    samples[k].x_ddot, dt),
        'hierarchical law (checked)': lambda k: output.compute(state.q, state.v, refs[k].q,
                                                              refs[k].v, refs[k].a),
        'plant.step (RK4)': lambda k: plant.step(state, np.zeros(anat.nq), dt),
        'whole tick': tick,
    }
    budget = 1e6 * dt
    print(f'ANAT cores, {anat.nq} active joints, {args.count} calls per row, '
          f'budget {budget:.0f} us per tick at {args.rate:g} Hz')
    print(f'{"core":<28}{"median us":>11}{"p99 us":>10}{"max us":>10}{"% budget":>10}')
    for name, fn in rows.items():
        t = time_calls(fn, args.count)
        median = float(np.median(t))
        print(f'{name:<28}{median:>11.1f}{np.percentile(t, 99):>10.1f}{t.max():>10.1f}'
              f'{100 * median / budget:>9.1f}%')
    return 0
