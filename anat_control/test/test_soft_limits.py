"""The controller's soft limits: ros_control's law on the accelerations the command causes."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.hierarchical import HierarchicalConfig
from anat_control.laws import TorqueOutput, make_law
from anat_control.soft_limits import SoftLimitConfig, SoftLimits
from anat_description.errors import ConfigError
from anat_description.testing import random_q
from anat_hw_bridge.plant import Plant, PlantState


def accelerations(anat, q, v, tau):
    """The joint accelerations [m/s^2, rad/s^2] ``tau`` causes on the model (with F v)."""
    model = anat.model
    return pin.aba(model, model.createData(), q, v, tau - np.asarray(model.damping) * v)


def test_inside_the_limits_the_command_is_returned_as_it_came(anat, rng):
    """Far from the limits and slow, with a tracking-sized torque: the same object back."""
    soft = SoftLimits(anat.model)
    g = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), anat.neutral())
    for _ in range(50):
        q = anat.neutral() + rng.uniform(-0.3, 0.3, anat.nq) * np.array([0.1, 1, 1, 1, 1])
        v = rng.uniform(-0.2, 0.2, anat.nq)
        tau = g + rng.uniform(-0.01, 0.01, anat.nq)
        out, bound = soft.apply(q, v, tau)
        assert out is tau and bound is None


def test_bounds_are_the_ros_control_law(anat, rng):
    """v_lo/v_hi from k_p and the distance, bounds -k_v (v - v_lim), as ros_control."""
    cfg = SoftLimitConfig(margin=0.1, k_position=7.0, k_velocity=30.0)
    soft = SoftLimits(anat.model, cfg)
    low, high = anat.model.lowerPositionLimit, anat.model.upperPositionLimit
    v_max = anat.model.velocityLimit
    for _ in range(20):
        q, v = random_q(anat, rng), rng.uniform(-3, 3, anat.nq)
        lo, hi = soft.bounds(q, v)
        for i in range(anat.nq):
            q_lo = low[i] + 0.1 * (high[i] - low[i])
            q_hi = high[i] - 0.1 * (high[i] - low[i])
            v_lo = min(max(-7.0 * (q[i] - q_lo), -v_max[i]), v_max[i])
            v_hi = min(max(-7.0 * (q[i] - q_hi), -v_max[i]), v_max[i])
            assert lo[i] == pytest.approx(-30.0 * (v[i] - v_lo), abs=1e-12)
            assert hi[i] == pytest.approx(-30.0 * (v[i] - v_hi), abs=1e-12)


def test_at_rest_on_the_upper_soft_limit_joint_1_is_held_not_dropped(anat):
    """A law pushing joint 1 up past its soft limit gets gravity only: about 63 N, not 0."""
    soft = SoftLimits(anat.model)
    q = anat.neutral()
    q[0] = soft.q_high[0]
    v = np.zeros(anat.nq)
    g = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), q)
    tau = g.copy()
    tau[0] += 100.0  # up, hard
    out, bound = soft.apply(q, v, tau)
    assert bound is not None and bound[0] and not bound[1:].any()
    assert out[0] == pytest.approx(g[0], abs=1e-9) and out[0] > 60.0  # it holds the weight
    a = accelerations(anat, q, v, out)
    assert abs(a[0]) < 1e-9  # no acceleration up, beyond the soft limit
    # The other joints keep the accelerations the law asked for.
    np.testing.assert_allclose(a[1:], accelerations(anat, q, v, tau)[1:], atol=1e-9)
    # 1 mm beyond it, it pushes back down, at k_v k_p x 1 mm, still carrying most weight.
    q[0] += 0.001
    out, _ = soft.apply(q, v, tau)
    a = accelerations(anat, q, v, out)
    assert a[0] == pytest.approx(-50.0 * 20.0 * 0.001, rel=1e-6) and out[0] > 50.0


def test_faster_than_the_velocity_limit_is_braked(anat):
    """Joint 2 above its URDF velocity limit: the command decelerates it."""
    soft = SoftLimits(anat.model)
    q, v = anat.neutral(), np.zeros(anat.nq)
    v[1] = 1.05 * anat.model.velocityLimit[1]
    data = anat.model.createData()
    friction = np.asarray(anat.model.damping) * v
    # A law that accelerates joint 2 further (the others at rest).
    tau = pin.rnea(anat.model, data, q, v, np.array([0, 5.0, 0, 0, 0])) + friction
    out, bound = soft.apply(q, v, tau)
    assert bound is not None and bound[1] and not bound[[0, 2, 3, 4]].any()
    a = accelerations(anat, q, v, out)
    assert a[1] == pytest.approx(-50.0 * 0.05 * anat.model.velocityLimit[1], rel=1e-6)
    np.testing.assert_allclose(a[[0, 2, 3, 4]], 0.0, atol=1e-9)
    assert np.all(np.abs(out) <= anat.model.effortLimit)


def test_a_law_driving_into_the_limit_stops_inside_the_urdf_limits(anat):
    """Closed loop on the plant: a reference beyond the soft limit of joint 1 and joint 2.

    The paper's gains drive towards q_d; the soft limits stop both joints inside the URDF
    limits (and joint 1 does not fall meanwhile); without them they go past the soft
    limit.
    """
    def run(enabled: bool) -> np.ndarray:
        model = anat.model
        soft = SoftLimits(model, SoftLimitConfig(enabled=enabled, margin=0.05))
        output = TorqueOutput(make_law('hierarchical', model, HierarchicalConfig()), model)
        plant = Plant(model)
        q0 = anat.neutral()
        q0[0], q0[1] = 0.40, 2.0
        state = PlantState(q0.copy(), np.zeros(anat.nq))
        q_d = q0.copy()
        q_d[0], q_d[1] = 0.499, 2.59  # inside the URDF limits, beyond the soft ones
        zero = np.zeros(anat.nq)
        peak = state.q.copy()
        for _ in range(3000):
            tau = output.compute(state.q, state.v, q_d, zero, zero).tau
            tau, _ = soft.apply(state.q, state.v, tau)
            state = plant.step(state, plant.saturate(tau), 0.001)
            peak = np.maximum(peak, state.q)
        return peak, state.q, soft

    peak, final, soft = run(True)
    assert peak[0] <= soft.q_high[0] + 1e-3 and peak[1] <= soft.q_high[1] + 0.01, peak
    assert final[0] > soft.q_high[0] - 0.01  # held up there, not fallen
    free_peak, _, _ = run(False)
    assert free_peak[0] > soft.q_high[0] + 0.005 and free_peak[1] > soft.q_high[1] + 0.02


def test_disabled_and_bad_config():
    """Disabled: untouched; a margin outside [0, 0.5) or a gain <= 0 is refused by name."""
    with pytest.raises(ConfigError, match='soft_limit_margin'):
        SoftLimitConfig(margin=0.5)
    with pytest.raises(ConfigError, match='soft_limit_k_velocity'):
        SoftLimitConfig(k_velocity=0.0)
    with pytest.raises(ConfigError, match='soft_limit_k_position'):
        SoftLimitConfig(k_position=-1.0)
