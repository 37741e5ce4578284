"""Section 1 of the benchmark: the per-tick cost of the loop's cores, against Pinocchio."""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from anat_control.laws import TorqueOutput, make_law
from anat_description.model import AnatModel, load_model
from anat_description.parameters import AnatParameters
from anat_description.urdf_builder import make_urdf
from anat_experiment.core_tick import CoreTick, gains_for

#: The floors of the issue that asked for this benchmark (as ratios where they are).
LAW_RATIO_FLOOR = 2.0  # law (inputs checked) <= 2 x (n x one rnea)
IK_FLOOR_US = 15.0
PLANT_RATIO_FLOOR = 2.0  # plant step <= 2 x (RK4 stages x sub-steps x one aba)
CHAIN30_FLOOR_US = 250.0


def _median_us(fn: Callable[[int], object], count: int) -> float:
    """The median time [us] of ``count`` calls ``fn(k)``, k = 0..count-1."""
    t = np.empty(count)
    for k in range(count):
        start = time.perf_counter_ns()
        fn(k)
        t[k] = (time.perf_counter_ns() - start) * 1e-3
    return float(np.median(t))


def time_rows(fns: dict[str, Callable[[int], object]], count: int, repeats: int
              ) -> tuple[dict[str, dict[str, float]], list[dict[str, float]]]:
    """Each row's median [us] per repeat, the rows interleaved within every repeat.

    Returns per row the median over the repeats and their spread, and the repeats
    themselves: a ratio of two rows is taken within a repeat, so that a moment when the
    machine is busy slows both of its terms.
    """
    for fn in fns.values():
        for k in range(min(200, count)):
            fn(k)
    runs = [{name: _median_us(fn, count) for name, fn in fns.items()} for _ in range(repeats)]
    rows = {name: {'us': float(np.median([r[name] for r in runs])),
                   'min_us': min(r[name] for r in runs),
                   'max_us': max(r[name] for r in runs)} for name in fns}
    return rows, runs


def ratio(runs: list[dict[str, float]], of: str, to: str, factor: float) -> float:
    """The median over the repeats of row ``of`` / (``factor`` x row ``to``)."""
    return float(np.median([r[of] / (factor * r[to]) for r in runs]))


def chain_model(joints: int) -> AnatModel:
    """An ANAT with ``joints`` active joints: the carriage and joints - 1 modules."""
    modules = joints - 1
    params = replace(AnatParameters(), n_modules=modules,
                     module_effort=tuple(np.linspace(20.0, 5.0, modules).tolist()),
                     module_damping=tuple(np.linspace(0.5, 0.2, modules).tolist()))
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as handle:
        handle.write(make_urdf(params))
    try:
        names = params.joint_names
        return load_model(handle.name, {names[-2]: 0.0, names[-1]: 0.0})
    finally:
        os.unlink(handle.name)


def core_rows(anat: AnatModel, count: int, repeats: int, dt: float = 1e-3
              ) -> dict[str, Any]:
    """The loop's cores on ``anat`` along the default rectangle, and the reference calls."""
    cores = CoreTick(anat, count, dt)
    model, n, plant, output = cores.model, cores.n, cores.plant, cores.output
    data, refs, samples, state, ik = (model.createData(), cores.refs, cores.samples,
                                      cores.state, cores.ik)
    q, v, zero = refs[0].q.copy(), refs[0].v.copy(), np.zeros(n)
    tau = output.compute(q, v, refs[1].q, refs[1].v, refs[1].a).tau

    fns: dict[str, Callable[[int], object]] = {
        'rnea': lambda k: pin.rnea(model, data, q, v, zero),
        'aba': lambda k: pin.aba(model, data, q, v, tau),
        'rectangle.sample': lambda k: cores.rect.sample(k * dt),
        'ik.step': lambda k: ik.step(refs[k], samples[k].x, samples[k].x_dot,
                                     samples[k].x_ddot, dt),
        'law, inputs checked': lambda k: output.raw(state.q, state.v, refs[k].q, refs[k].v,
                                                   refs[k].a),
        'torque output (law + clamp)': lambda k: output.compute(
            state.q, state.v, refs[k].q, refs[k].v, refs[k].a),
        'plant.step': lambda k: plant.step(state, tau, dt),
        'whole tick': cores.tick,
    }
    rows, runs = time_rows(fns, count, repeats)
    substeps = max(1, int(np.ceil(dt / plant.config.max_step - 1e-9)))
    return {
        'joints': n, 'rows': rows, 'plant_substeps': substeps,
        'law_ratio': ratio(runs, 'law, inputs checked', 'rnea', n),
        'plant_ratio': ratio(runs, 'plant.step', 'aba', 4 * substeps),
    }


def chain_rows(joints: int, count: int, repeats: int) -> dict[str, Any]:
    """The hierarchical law on a generated chain of ``joints`` joints, against its rnea."""
    anat = chain_model(joints)
    model, data, n = anat.model, anat.model.createData(), anat.nq
    rng = np.random.default_rng(joints)
    q_d = anat.neutral() + 0.1 * rng.normal(size=n)
    v_d, a_d = rng.normal(size=n), rng.normal(size=n)
    q, v = q_d + 0.01, v_d + 0.1
    output = TorqueOutput(make_law('hierarchical', model, gains_for(n)), model)
    rows, runs = time_rows({'rnea': lambda k: pin.rnea(model, data, q, v, a_d),
                            'law': lambda k: output.raw(q, v, q_d, v_d, a_d)}, count, repeats)
    return {'joints': n, 'rnea': rows['rnea'], 'law': rows['law'],
            'law_ratio': ratio(runs, 'law', 'rnea', n)}


def run_cores(quick: bool) -> dict[str, Any]:
    """Section 1."""
    count, repeats = (300, 2) if quick else (1000, 9)
    return {'anat5': core_rows(load_model(), count, repeats),
            'anat7': core_rows(load_model(locked={}), count, repeats),
            'chains': [chain_rows(j, count // 2 if j > 10 else count, repeats)
                       for j in (10, 20, 30)]}


