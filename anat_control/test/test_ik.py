"""Eq. (3) CLIK: exact tracking, consistent derivatives, bounded near singularities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from anat_control.ik import (
    ClikIntegrator,
    IkConfig,
    JointReference,
    exceeds,
    smallest_eigenvalue,
    solve_symmetric3,
)
from anat_description.errors import ConfigError, UnreachableTarget
from anat_description.testing import random_q
from anat_trajectory.rectangle import Rectangle, RectangleConfig

DT = 1e-3  # [s] the control period


def run_rectangle(ik: ClikIntegrator, rect: Rectangle, dt: float = DT) -> list[JointReference]:
    """Integrate the reference over the whole rectangle, one entry per tick."""
    t0 = rect.config.t_start
    s = rect.sample(t0)
    refs = [ik.start(s.x, s.x_dot, s.x_ddot)]
    for k in range(1, int(round(rect.duration / dt)) + 1):
        s = rect.sample(t0 + k * dt)
        refs.append(ik.step(refs[-1], s.x, s.x_dot, s.x_ddot, dt))
    return refs


@pytest.fixture(scope='module')
def default_run(anat):
    """The reference along the default rectangle."""
    rect = Rectangle(RectangleConfig())
    return rect, run_rectangle(ClikIntegrator(anat), rect)


def test_plain_inverse_is_eq3(anat, rng):
    """With W = I and no damping the generalized inverse is J^T (J J^T)^-1."""
    ik = ClikIntegrator(anat, IkConfig(sigma_threshold=1e-9))
    for _ in range(20):
        q = random_q(anat, rng)
        _, J, _ = ik.kinematics(q, np.zeros(anat.nq))
        inv = ik.inverse(J)
        np.testing.assert_allclose(inv.pinv, J.T @ np.linalg.inv(J @ J.T), atol=1e-10)
        np.testing.assert_allclose(J @ inv.null, 0.0, atol=1e-12)


def test_weighted_inverse_moves_heavy_joints_less(anat, rng):
    """A joint with a larger weight takes a smaller share of the same task velocity."""
    q = random_q(anat, rng)
    x_dot = np.array([0.0, 0.1, 0.0])
    plain = ClikIntegrator(anat)
    heavy = ClikIntegrator(anat, IkConfig(joint_weights=(1.0, 100.0, 1.0, 1.0, 1.0)))
    _, J, _ = plain.kinematics(q, np.zeros(5))
    v_plain, v_heavy = plain.inverse(J).pinv @ x_dot, heavy.inverse(J).pinv @ x_dot
    np.testing.assert_allclose(J @ v_heavy, x_dot, atol=1e-12)
    assert abs(v_heavy[1]) < 0.2 * abs(v_plain[1])


def test_jacobian_and_drift_match_finite_differences(anat, rng):
    """J and J_dot v agree with finite differences taken through pin.integrate."""
    ik = ClikIntegrator(anat)
    h = 1e-6
    for _ in range(10):
        q, v = random_q(anat, rng), rng.normal(size=5)
        p, J, drift = ik.kinematics(q, v)
        p_next, J_next, _ = ik.kinematics(pin.integrate(anat.model, q, v * h), v)
        np.testing.assert_allclose((p_next - p) / h, J @ v, atol=1e-5)
        np.testing.assert_allclose((J_next @ v - J @ v) / h, drift, atol=1e-4)


def test_start_is_on_the_trajectory(anat):
    """q_d(0) puts the tool on the trajectory's first point, within the joint limits."""
    rect = Rectangle(RectangleConfig(start_corner=2))
    s = rect.sample(0.0)
    ik = ClikIntegrator(anat)
    ref = ik.start(s.x, s.x_dot, s.x_ddot)
    np.testing.assert_allclose(anat.tool_position(anat.model.createData(), ref.q), s.x,
                               atol=1e-10)
    np.testing.assert_allclose(ref.v, 0.0, atol=1e-12)
    assert np.all(ref.q >= anat.model.lowerPositionLimit)
    assert np.all(ref.q <= anat.model.upperPositionLimit)


def test_task_error_along_default_rectangle(default_run):
    """f(q_d) follows the rectangle to better than 1e-4 m at every tick."""
    _, refs = default_run
    worst = max(r.task_error for r in refs)
    assert worst < 1e-4
    assert not any(r.limited or r.damped for r in refs)


def test_default_rectangle_moves_all_five_joints(default_run):
    """Every active joint, the prismatic one included, moves along the default rectangle."""
    _, refs = default_run
    q = np.array([r.q for r in refs])
    travel = q.max(axis=0) - q.min(axis=0)
    assert np.all(travel > 0.02), travel


def test_derivatives_consistent_with_finite_differences(default_run):
    """q_dot_d and q_ddot_d equal central differences of q_d and q_dot_d."""
    _, refs = default_run
    q, v, a = (np.array([getattr(r, f) for r in refs]) for f in ('q', 'v', 'a'))
    fd_v = (q[2:] - q[:-2]) / (2 * DT)
    fd_a = (v[2:] - v[:-2]) / (2 * DT)
    v_scale, a_scale = np.max(np.abs(v)), np.max(np.abs(a))
    assert np.max(np.abs(fd_v - v[1:-1])) < 1e-3 * v_scale
    assert np.max(np.abs(fd_a - a[1:-1])) < 2e-2 * a_scale


def test_bounded_through_the_stretched_singularity(anat):
    """A target driven out past full reach yields finite joint velocities within limits."""
    ik = ClikIntegrator(anat)
    ws = anat.workspace(outer_margin=0.0)
    x0 = np.array([ws.axis_xy[0] + 0.35, 0.0, 0.2])
    speed = 0.1  # [m/s] radial
    ref = ik.start(x0, np.zeros(3), np.zeros(3))
    sigmas, speeds = [], []
    for k in range(1, 3001):
        t = k * DT
        x = x0 + np.array([speed * t, 0.0, 0.0])
        ref = ik.step(ref, x, np.array([speed, 0.0, 0.0]), np.zeros(3), DT)
        assert np.all(np.isfinite(ref.q)) and np.all(np.isfinite(ref.a))
        sigmas.append(ref.sigma_min)
        speeds.append(np.abs(ref.v))
    assert min(sigmas) < ik.config.sigma_threshold  # it did reach the singular region
    assert np.all(np.array(speeds) <= anat.model.velocityLimit + 1e-12)


def null_space_peaks(anat, ik_config: IkConfig, laps: int = 10) -> tuple[list[float], list]:
    """Peak |N q_dot_d| per lap of the default rectangle, and the references."""
    cfg = RectangleConfig(laps=laps, lap_duration=4.0)
    ik = ClikIntegrator(anat, ik_config)
    dt = 2e-3
    refs = run_rectangle(ik, Rectangle(cfg), dt=dt)
    per_lap = int(round(cfg.lap_duration / dt))
    peaks = [max(float(np.linalg.norm(ik.inverse(ik.kinematics(r.q, r.v)[1]).null @ r.v))
                 for r in refs[lap * per_lap:(lap + 1) * per_lap]) for lap in range(laps)]
    return peaks, refs[::per_lap]


def test_null_space_velocity_does_not_grow_over_ten_laps(anat):
    """|N q_dot_d| settles to a periodic value over 10 laps and q_d repeats lap to lap."""
    peaks, lap_starts = null_space_peaks(anat, IkConfig())
    assert peaks[-1] <= 1.1 * peaks[1], peaks
    assert max(peaks[-3:]) <= 1.01 * min(peaks[-3:]), peaks
    np.testing.assert_allclose(lap_starts[-1].q, lap_starts[-2].q, atol=1e-4)


def test_without_null_damping_the_self_motion_grows(anat):
    """The measure above does catch growth: with no null-space damping it builds up."""
    peaks, _ = null_space_peaks(anat, IkConfig(null_damping=0.0, null_posture=0.0), laps=4)
    assert peaks[-1] > 5.0 * peaks[0], peaks


def test_unreachable_start_refused(anat):
    """A start point out of reach raises UnreachableTarget with the point and residual."""
    ik = ClikIntegrator(anat)
    with pytest.raises(UnreachableTarget, match=r'no configuration .* reaches'):
        ik.start(np.array([1.5, 0.0, 0.2]), np.zeros(3), np.zeros(3))


def test_bad_config_refused(anat):
    """Wrong weights or non-positive gains are refused with the field's name."""
    with pytest.raises(ConfigError, match=r'kp = -1.0 must be > 0'):
        IkConfig(kp=-1.0)
    with pytest.raises(ConfigError, match=r'joint_weights has 2 values, expected 5'):
        ClikIntegrator(anat, IkConfig(joint_weights=(1.0, 2.0)))


def test_advance_sub_steps_against_interpolated_samples(anat):
    """Over 4 ms gaps, 1 ms sub-steps on interpolated samples keep q_ddot_d near the direct step.

    Holding the gap's end sample over its sub-steps instead shifts the task error in time
    and pollutes q_ddot_d (it made the closed loop 7x worse at 250 Hz).
    """
    rect = Rectangle(RectangleConfig(lap_duration=4.0))
    gap = 4e-3
    direct, sub, held = (ClikIntegrator(anat) for _ in range(3))
    s = rect.sample(0.0)
    refs = [ik.start(s.x, s.x_dot, s.x_ddot) for ik in (direct, sub, held)]
    previous = (s.x, s.x_dot, s.x_ddot)
    sub_gap, held_gap = 0.0, 0.0
    for k in range(1, 1000):
        s = rect.sample(k * gap)
        sample = (s.x, s.x_dot, s.x_ddot)
        refs[0] = direct.step(refs[0], *sample, gap)
        refs[1] = sub.advance(refs[1], previous, sample, gap, max_step=1e-3)
        for _ in range(4):
            refs[2] = held.step(refs[2], *sample, gap / 4)
        previous = sample
        sub_gap = max(sub_gap, float(np.max(np.abs(refs[1].a - refs[0].a))))
        held_gap = max(held_gap, float(np.max(np.abs(refs[2].a - refs[0].a))))
    assert held_gap > 3 * sub_gap, (sub_gap, held_gap)


def test_closed_forms_of_the_3x3_gram_matrix_agree_with_lapack():
    """smallest_eigenvalue, exceeds and solve_symmetric3 against numpy's LAPACK."""
    rng = np.random.default_rng(7)
    for _ in range(500):
        M = rng.normal(size=(3, 3))
        A = M @ M.T * rng.uniform(1e-4, 1.0)
        entries = (A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2])
        lam = np.linalg.eigvalsh(A)
        assert smallest_eigenvalue(*entries) == pytest.approx(lam[0], abs=1e-12 * lam[-1])
        bound = rng.uniform(0.0, 2.0 * lam[0])
        if abs(bound - lam[0]) > 1e-9 * lam[-1]:
            assert exceeds(*entries, bound) == (lam[0] > bound)
        b = rng.normal(size=3)
        np.testing.assert_allclose(solve_symmetric3(*entries, *b), np.linalg.solve(A, b),
                                   rtol=1e-8 * np.linalg.cond(A), atol=1e-12)
    assert smallest_eigenvalue(2.0, 0.0, 0.0, 1.0, 0.0, 3.0) == 1.0  # diagonal


def test_fast_step_equals_the_svd_formula_and_keeps_the_state_stacked(anat):
    """Away from the singularity the 3x3 solve gives the SVD formula's q_ddot_d to 1e-12.

    With joint weights too; the reference's q, v, a are views of its stacked state.
    """
    for weights in (None, (4.0, 1.0, 1.0, 2.0, 1.0)):
        ik = ClikIntegrator(anat, IkConfig(joint_weights=weights))
        rect = Rectangle(RectangleConfig())
        s = rect.sample(0.0)
        ref = ik.start(s.x, s.x_dot, s.x_ddot)
        for k in range(1, 200):
            s = rect.sample(k * DT)
            ref = ik.step(ref, s.x, s.x_dot, s.x_ddot, DT)
        assert not ref.damped
        p, J, drift = ik.kinematics(ref.q, ref.v)
        inv = ik.inverse(J)
        task = s.x_ddot + ik.config.kd * (s.x_dot - J @ ref.v) + ik.config.kp * (s.x - p) - drift
        z = ik.config.null_damping * ref.v + ik.config.null_posture * (ref.q - ik.q_posture)
        np.testing.assert_allclose(ref.a, inv.pinv @ task - inv.null @ z, rtol=1e-10,
                                   atol=1e-12)
        assert ref.sigma_min == pytest.approx(inv.sigma_min, rel=1e-12)
        assert np.shares_memory(ref.q, ref.state) and np.shares_memory(ref.a, ref.state)


def test_step_from_a_reference_given_apart(anat):
    """A JointReference built from separate arrays (no stacked state) still steps."""
    ik = ClikIntegrator(anat)
    s = Rectangle(RectangleConfig()).sample(0.0)
    ref = ik.start(s.x, s.x_dot, s.x_ddot)
    apart = ref._replace(q=ref.q.copy(), v=ref.v.copy(), a=ref.a.copy(), state=None)
    one, two = (ik.step(r, s.x, s.x_dot, s.x_ddot, DT) for r in (ref, apart))
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_array_equal(one.a, two.a)


def test_a_clipped_reference_says_which_joint_and_which_limit(anat):
    """A reference moving onto joint 2's limit, and one too fast: the step clips both.

    ``limited`` is set and ``clipped`` names the joint and the limit (the IK node's WARN
    carries that text); an unclipped reference names none.
    """
    ik = ClikIntegrator(anat)
    q = anat.neutral()
    q[1:] = [2.59, 0.0, 0.0, 0.0]
    v = np.zeros(anat.nq)
    v[1] = 1.0  # towards the upper limit of 2.6 rad: the next step passes it
    zero = np.zeros(3)
    ref = ik.evaluate(q, v, anat.tool_position(anat.model.createData(), q), zero, zero)
    assert not ref.limited and ik.clipped(ref) == ''
    x = anat.tool_position(anat.model.createData(), q)
    clipped = ik.step(ref, x, zero, zero, 0.02)
    assert clipped.limited
    assert ik.clipped(clipped) == 'joint2 at its position limit 2.6000'
    fast = ik.step(ik.evaluate(anat.neutral(), np.full(anat.nq, 3.0), x, zero, zero),
                   x, zero, zero, 0.001)
    assert fast.limited and 'at its velocity limit' in ik.clipped(fast)
