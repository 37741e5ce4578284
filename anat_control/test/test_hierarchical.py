"""The hierarchical law, eqs. (6)-(20), and the torque output stage."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.hierarchical import PAPER_KD, PAPER_KP, HierarchicalConfig, HierarchicalLaw
from anat_control.laws import TorqueOutput, make_law
from anat_description.errors import ConfigError, InvalidInput
from anat_description.model import load_model
from anat_description.testing import random_q


def random_case(anat, rng):
    """A measured state near a random reference (q_d, v_d, a_d)."""
    q_d = random_q(anat, rng)
    v_d, a_d = rng.normal(size=anat.nq), rng.normal(size=anat.nq)
    q = q_d + 0.05 * rng.normal(size=anat.nq)
    v = v_d + 0.2 * rng.normal(size=anat.nq)
    return q, v, q_d, v_d, a_d


def test_default_gains_are_the_papers(anat):
    """Without a config the law uses Kp = (80, 35, 25, 25, 20), Kd = (80, 1.85, 2, 12, 12)."""
    law = HierarchicalLaw(anat.model)
    np.testing.assert_array_equal(law.kp, [80, 35, 25, 25, 20])
    np.testing.assert_array_equal(law.kd, [80, 1.85, 2, 12, 12])
    assert (PAPER_KP, PAPER_KD) == (law.config.kp, law.config.kd)


def test_torque_is_the_explicit_sum_of_eq18(anat, rng):
    """tau_i = sum_j!=i B_ij(q_bar_i) a_jd + B_ii u_i + (C_i + G_i)(q_bar_i) + F_i v_i."""
    model = anat.model
    data = model.createData()
    law = HierarchicalLaw(model)
    for _ in range(20):
        q, v, q_d, v_d, a_d = random_case(anat, rng)
        tau = law.compute(q, v, q_d, v_d, a_d)
        u = a_d + law.kd * (v_d - v) + law.kp * (q_d - q)  # eq. (19)
        for i in range(anat.nq):
            q_bar, v_bar = q_d.copy(), v_d.copy()
            q_bar[i], v_bar[i] = q[i], v[i]  # eqs. (15)-(16)
            B = pin.crba(model, data, q_bar)
            B = np.triu(B) + np.triu(B, 1).T
            nle = pin.nonLinearEffects(model, data, q_bar, v_bar)  # C_i + G_i
            expected = sum(B[i, j] * a_d[j] for j in range(anat.nq) if j != i) \
                + B[i, i] * u[i] + nle[i] + model.damping[i] * v[i]
            assert tau[i] == pytest.approx(expected, rel=1e-10, abs=1e-10)


def test_on_the_reference_torque_is_inverse_dynamics(anat, rng):
    """With measured = desired, tau = RNEA(q_d, v_d, a_d) + F v_d."""
    model = anat.model
    law = HierarchicalLaw(model)
    for _ in range(20):
        _, _, q_d, v_d, a_d = random_case(anat, rng)
        expected = pin.rnea(model, model.createData(), q_d, v_d, a_d) + model.damping * v_d
        np.testing.assert_allclose(law.compute(q_d, v_d, q_d, v_d, a_d), expected,
                                   rtol=1e-12, atol=1e-10)


def test_at_rest_on_target_torque_is_gravity(anat, rng):
    """Zero error and zero velocity and acceleration: tau = G(q)."""
    law = HierarchicalLaw(anat.model)
    q = random_q(anat, rng)
    zero = np.zeros(anat.nq)
    gravity = pin.computeGeneralizedGravity(anat.model, anat.model.createData(), q)
    np.testing.assert_allclose(law.compute(q, zero, q, zero, zero), gravity, atol=1e-10)


def desired(t: float, q0: np.ndarray, amp: np.ndarray, w: float):
    """A smooth joint reference q0 + amp sin(w t) and its derivatives."""
    s, c = np.sin(w * t), np.cos(w * t)
    return q0 + amp * s, amp * w * c, -amp * w * w * s


def closed_form_error(kp: float, kd: float, e0: float, de0: float, t: np.ndarray):
    """Solution of eq. (13)/(20), e'' + kd e' + kp e = 0, through the matrix exponential."""
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    lam, V = np.linalg.eig(A)
    coeff = np.linalg.solve(V, np.array([e0, de0], dtype=complex))
    return np.real((V[0] * coeff) @ np.exp(np.outer(lam, t)))


@pytest.mark.parametrize('i', [0, 1, 2, 3, 4])
def test_joint_error_follows_eq13_when_others_track(anat, i):
    """With every other joint held on its reference, joint i's error obeys eq. (13)."""
    model = anat.model
    data = model.createData()
    law = HierarchicalLaw(model)
    q0 = anat.neutral() + np.array([0.0, 0.4, -0.5, 0.6, -0.4])
    amp, w = np.array([0.05, 0.3, 0.4, 0.5, 0.6]), 2.0
    e0, de0 = 0.02, -0.1

    def joint_i_acceleration(t: float, qi: float, vi: float) -> float:
        """Eq. (14) solved for q_ddot_i, the others on (q_d, v_d, a_d) exactly."""
        q_d, v_d, a_d = desired(t, q0, amp, w)
        q, v = q_d.copy(), v_d.copy()
        q[i], v[i] = qi, vi
        tau = law.compute(q, v, q_d, v_d, a_d)
        B = pin.crba(model, data, q)
        B = np.triu(B) + np.triu(B, 1).T
        nle = pin.nonLinearEffects(model, data, q, v)
        coupling = sum(B[i, j] * a_d[j] for j in range(model.nv) if j != i)
        return (tau[i] - coupling - nle[i] - model.damping[i] * vi) / B[i, i]

    h, steps = 1e-3, 3000
    q_d0, v_d0, _ = desired(0.0, q0, amp, w)
    qi, vi = q_d0[i] - e0, v_d0[i] - de0
    errors = [e0]
    for k in range(steps):  # RK4 on joint i alone
        t = k * h
        k1 = (vi, joint_i_acceleration(t, qi, vi))
        k2 = (vi + 0.5 * h * k1[1], joint_i_acceleration(t + h / 2, qi + h / 2 * k1[0],
                                                         vi + h / 2 * k1[1]))
        k3 = (vi + 0.5 * h * k2[1], joint_i_acceleration(t + h / 2, qi + h / 2 * k2[0],
                                                         vi + h / 2 * k2[1]))
        k4 = (vi + h * k3[1], joint_i_acceleration(t + h, qi + h * k3[0], vi + h * k3[1]))
        qi += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        vi += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        errors.append(desired(t + h, q0, amp, w)[0][i] - qi)
    analytic = closed_form_error(law.kp[i], law.kd[i], e0, de0, h * np.arange(steps + 1))
    np.testing.assert_allclose(errors, analytic, atol=1e-9)


def test_works_for_any_number_of_joints(anat_full, rng):
    """On the full 7-DOF model, and on a 3-joint one, the on-reference identity holds."""
    for anat, gains in ((anat_full, 7), (load_model(locked={'joint4': 0.3, 'joint5': -0.2,
                                                             'joint6': 0.0, 'joint7': 0.0}), 3)):
        law = HierarchicalLaw(anat.model, HierarchicalConfig(kp=(10.0,) * gains,
                                                             kd=(5.0,) * gains))
        _, _, q_d, v_d, a_d = random_case(anat, rng)
        expected = pin.rnea(anat.model, anat.model.createData(), q_d, v_d, a_d) \
            + anat.model.damping * v_d
        np.testing.assert_allclose(law.compute(q_d, v_d, q_d, v_d, a_d), expected,
                                   atol=1e-10)


def test_bad_gains_refused(anat):
    """Non-positive, non-finite or miscounted gains are refused, naming the gain."""
    with pytest.raises(ConfigError, match=r'kp\[2\] = -1.0 must be > 0'):
        HierarchicalConfig(kp=(80.0, 35.0, -1.0, 25.0, 20.0))
    with pytest.raises(ConfigError, match=r'kd\[0\] = nan must be a finite'):
        HierarchicalConfig(kd=(float('nan'), 1.85, 2.0, 12.0, 12.0))
    with pytest.raises(ConfigError, match=r'kp and kd have 3 gains, the model has 5'):
        HierarchicalLaw(anat.model, HierarchicalConfig(kp=(1.0,) * 3, kd=(1.0,) * 3))


def test_output_clamps_to_effort_limits(anat):
    """A huge error gives at most the URDF effort on every joint, flagged as saturated."""
    output = TorqueOutput(make_law('hierarchical', anat.model, HierarchicalConfig()),
                          anat.model)
    q_d = anat.neutral()
    command = output.compute(q_d + 5.0, np.full(5, 50.0), q_d, np.zeros(5), np.zeros(5))
    limit = anat.model.effortLimit
    assert np.all(np.abs(command.tau) <= limit)
    assert command.saturated.all()
    np.testing.assert_allclose(np.abs(command.tau), limit)


@pytest.mark.parametrize('bad', [np.nan, np.inf])
def test_output_refuses_non_finite_input(anat, bad):
    """A NaN or inf in the state never produces a torque: InvalidInput names the field."""
    output = TorqueOutput(make_law('hierarchical', anat.model, HierarchicalConfig()),
                          anat.model)
    q = anat.neutral()
    v = np.zeros(5)
    v[3] = bad
    with pytest.raises(InvalidInput, match=r'v has non-finite values at indices \[3\]'):
        output.compute(q, v, q, np.zeros(5), np.zeros(5))
    with pytest.raises(InvalidInput, match=r'q_d has shape \(4,\), expected \(5,\)'):
        output.compute(q, np.zeros(5), q[:4], np.zeros(5), np.zeros(5))


def test_unknown_law_lists_the_choices(anat):
    """Asking for a law that does not exist names the known ones."""
    with pytest.raises(ConfigError, match=r"controller = 'pid' .* \['computed_torque', "
                       r"'hierarchical', 'pd_gravity'\]"):
        make_law('pid', anat.model, HierarchicalConfig())
