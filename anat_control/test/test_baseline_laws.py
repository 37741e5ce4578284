"""The laws the hierarchical one is compared with: computed torque and PD + gravity."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.baseline_laws import ComputedTorqueLaw, PdGravityLaw
from anat_control.hierarchical import PAPER_KD, PAPER_KP, HierarchicalConfig
from anat_control.laws import LAWS, TorqueOutput, make_law
from anat_description.errors import InvalidInput
from anat_description.testing import random_q


def test_every_law_is_selectable_by_name(anat):
    """The controller parameter's choices: the paper's law and the two baselines."""
    assert set(LAWS) == {'hierarchical', 'computed_torque', 'pd_gravity'}
    for name in LAWS:
        assert make_law(name, anat.model, HierarchicalConfig()).name == name


def test_computed_torque_makes_every_joint_obey_eq20(anat, rng):
    """With the exact model the plant's acceleration is a_d + Kd e_dot + Kp e, all joints."""
    model = anat.model
    data = model.createData()
    law = ComputedTorqueLaw(model)
    for _ in range(20):
        q_d = random_q(anat, rng)
        q = q_d + 0.05 * rng.normal(size=anat.nq)
        v_d, a_d = rng.normal(size=anat.nq), rng.normal(size=anat.nq)
        v = v_d + 0.2 * rng.normal(size=anat.nq)
        tau = law.compute(q, v, q_d, v_d, a_d)
        # The plant: B a + C v + G = tau - F v (viscous friction model.damping).
        accel = pin.aba(model, data, q, v, tau - np.asarray(model.damping) * v)
        expected = a_d + np.array(PAPER_KD) * (v_d - v) + np.array(PAPER_KP) * (q_d - q)
        np.testing.assert_allclose(accel, expected, atol=1e-9)


def test_pd_gravity_holds_at_rest_and_scales_the_gains_by_the_inertia(anat, rng):
    """At the reference and at rest it is gravity alone; its gains are B_ii(q_mid) x Kp.

    q_mid is mid-range of the limits, whatever state the law sees first.
    """
    model = anat.model
    data = model.createData()
    law = PdGravityLaw(model)
    q0 = random_q(anat, rng)
    zero = np.zeros(anat.nq)
    tau = law.compute(q0, zero, q0, zero, rng.normal(size=anat.nq))
    np.testing.assert_allclose(tau, pin.computeGeneralizedGravity(model, data, q0), atol=1e-12)
    assert tau[0] == pytest.approx(63.0, rel=0.1)  # joint 1 carries the trunk
    inertia = np.diag(pin.crba(model, data, anat.neutral()))  # mid-range
    assert not np.allclose(inertia, np.diag(pin.crba(model, data, q0)))
    np.testing.assert_allclose(law.joint_kp, inertia * np.array(PAPER_KP))
    np.testing.assert_allclose(law.joint_kd, inertia * np.array(PAPER_KD))
    q = q0 + 0.01
    tau = law.compute(q, zero + 0.1, q0, zero, zero)  # gains stay those of mid-range
    expected = (law.joint_kp * (q0 - q) + law.joint_kd * (0.0 - 0.1)
                + pin.computeGeneralizedGravity(model, data, q))
    np.testing.assert_allclose(tau, expected, atol=1e-12)


@pytest.mark.parametrize('name', ['computed_torque', 'pd_gravity'])
def test_a_non_finite_input_never_becomes_a_torque(anat, rng, name):
    """Through the output stage, NaN or inf in any input is refused, naming the input."""
    output = TorqueOutput(make_law(name, anat.model, HierarchicalConfig()), anat.model)
    q = random_q(anat, rng)
    good = [q, np.zeros(anat.nq), q, np.zeros(anat.nq), np.zeros(anat.nq)]
    assert np.all(np.isfinite(output.compute(*good).tau))
    for k, label in enumerate(('q', 'v', 'q_d', 'v_d', 'a_d')):
        for bad in (np.nan, np.inf):
            args = [a.copy() for a in good]
            args[k][2] = bad
            with pytest.raises(InvalidInput, match=label):
                output.compute(*args)
