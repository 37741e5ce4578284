"""The offline loop runs the controller's stages as the nodes do: laws, plan check, limits."""

from __future__ import annotations

import numpy as np
import pytest

from anat_bringup.graph import plan_graph
from anat_control.soft_limits import SoftLimitConfig
from anat_description.errors import InfeasibleTrajectory
from anat_experiment.simulation import SimulationConfig, run_offline, simulation_config
from anat_trajectory.rectangle import RectangleConfig

#: The two infeasible rectangles of the IK's plan check: a 1 s lap, and one in the
#: horizontal plane around the joint-2 axis (at x = 0.10 m), which drives joint 2 onto
#: its limit (as anat_control/test/test_plan_check.py).
TOO_FAST = RectangleConfig(t_start=1.0, lap_duration=1.0)
AROUND_JOINT2 = RectangleConfig(t_start=1.0, center=(0.10, 0.0, 0.25), u=(1.0, 0.0, 0.0),
                                v=(0.0, 1.0, 0.0), width=0.3, height=0.3)


@pytest.mark.parametrize('name, bound', [('hierarchical', 5e-3), ('computed_torque', 5e-3),
                                         ('pd_gravity', 0.15)])
def test_every_law_tracks_the_nominal_rectangle(tmp_path, name, bound):
    """The default lap, offline (the lockstep timeline): each law within its bound.

    The model-based laws track to millirad. PD + gravity at the same bandwidth, without
    the inertia and Coriolis terms, tracks with errors 20-50 x larger: 0.09 rad on joint
    5, beyond the paper's 0.075 (the point of the comparison), within twice it.
    """
    params = tmp_path / 'law.yaml'
    params.write_text('/**/anat_controller:\n  ros__parameters:\n'
                      f'    controller: {name}\n')
    plan = plan_graph('lockstep', params_file=params)
    assert plan.controller == name
    metrics, _ = run_offline(plan.anat, simulation_config(plan))
    assert metrics.controller == name
    assert max(metrics.max_abs_joint_error_rad) < bound, metrics.max_abs_joint_error_rad


def test_the_offline_loop_refuses_as_the_ik_node_does(anat):
    """anat_offline_sim runs the same check first: no motion, the reason raised."""
    for rectangle, words in ((TOO_FAST, 'joint2 acceleration'),
                             (AROUND_JOINT2, 'joint2 position')):
        with pytest.raises(InfeasibleTrajectory, match=words):
            run_offline(anat, SimulationConfig(rectangle=rectangle))


def test_the_experiment_lap_is_unchanged_bit_for_bit(anat):
    """On the default rectangle nothing binds: the offline run is identical without them."""
    on, trace_on = run_offline(anat, SimulationConfig())
    off, trace_off = run_offline(anat, SimulationConfig(
        soft_limits=SoftLimitConfig(enabled=False)))
    assert on.to_dict() == off.to_dict()
    assert np.array_equal(trace_on.tau, trace_off.tau)
