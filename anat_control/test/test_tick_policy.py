"""The controller's tick policy, transition by transition (pure: time is an argument)."""

from __future__ import annotations

import numpy as np
import pytest

from anat_control.reference_buffer import ReferencePoint
from anat_control.safe_state import ResumeBlend
from anat_control.tick_policy import ControllerTickPolicy, TickKind

MS = 1_000_000  # [ns]


def policy(mode: str = 'realtime') -> ControllerTickPolicy:
    """Two joints, 5 ms state timeout, 10 ms reference timeout."""
    return ControllerTickPolicy(2, mode, 5 * MS, 10 * MS)


def ref(t_ns: int, q: float) -> ReferencePoint:
    """A reference point at ``t_ns`` with q_d = ``q`` on both joints, moving at 1/s."""
    return ReferencePoint(t_ns, np.full(2, q), np.ones(2), np.zeros(2))


def state(p: ControllerTickPolicy, stamp_ns: int, q: float = 0.0):
    """Feed a measured state at ``stamp_ns`` with position ``q``."""
    return p.on_state(stamp_ns, np.full(2, q), np.zeros(2))


def test_no_state_yet_means_no_command():
    """Before the first joint_states, a tick sends nothing."""
    assert policy().on_timer(0).kind is TickKind.NO_STATE


def test_stale_state_means_no_command():
    """A state older than state_timeout sends nothing; a fresh one is used."""
    p = policy()
    p.add_reference(ref(0, 0.0))
    p.add_reference(ref(100 * MS, 1.0))
    state(p, 10 * MS)
    assert p.on_timer(15 * MS).kind is TickKind.TRACK
    assert p.on_timer(15 * MS + 1).kind is TickKind.NO_STATE


def test_fresh_state_and_covering_reference_track_the_interpolation():
    """Between two points the reference is interpolated at the tick time."""
    p = policy()
    p.add_reference(ref(0, 0.0))
    p.add_reference(ref(10 * MS, 1.0))
    state(p, 4 * MS, q=0.3)
    tick = p.on_timer(5 * MS)
    assert tick.kind is TickKind.TRACK and tick.t_ns == 5 * MS and tick.stamp_ns == 4 * MS
    np.testing.assert_allclose(tick.reference.q, 0.5)
    np.testing.assert_allclose(tick.q, 0.3)
    assert not p.holding


def test_reference_running_out_enters_the_safe_hold_where_the_robot_is():
    """Past the newest point + reference_timeout: hold at the measured position, at rest.

    Not at the last reference position: the robot may be away from it, and a hold
    there would pull it across with a torque step.
    """
    p = policy()
    p.add_reference(ref(0, 0.0))
    p.add_reference(ref(10 * MS, 0.7))
    state(p, 19 * MS, q=0.9)
    assert p.on_timer(20 * MS).kind is TickKind.TRACK  # the newest point, within timeout
    state(p, 21 * MS, q=0.9)
    tick = p.on_timer(21 * MS)
    assert tick.kind is TickKind.HOLD and tick.entered_hold and tick.reason == 'no_reference'
    np.testing.assert_allclose(tick.reference.q, 0.9)
    np.testing.assert_allclose(tick.reference.v, 0.0)
    np.testing.assert_allclose(tick.reference.a, 0.0)
    state(p, 25 * MS, q=0.8)
    again = p.on_timer(25 * MS)
    assert again.kind is TickKind.HOLD and not again.entered_hold  # entered once
    np.testing.assert_allclose(again.reference.q, 0.9)  # the hold point does not drift


def test_emergency_stop_latches_the_hold_until_reset_then_tracking_blends_back():
    """E-stop: HOLD from the next tick, whatever the reference, until reset.

    After the reset, TRACK starts at the measured state and joins the plan over the blend.
    """
    blend = ResumeBlend(np.full(2, 2.0), blend_time=0.1)
    p = ControllerTickPolicy(2, 'realtime', 50 * MS, 10 * MS, blend=blend)
    for k in range(0, 1000, 5):
        p.add_reference(ref(k * MS, k * 1e-3))  # q_d = t, moving at 1 /s
    state(p, 10 * MS, q=0.01)
    assert p.on_timer(10 * MS).kind is TickKind.TRACK
    p.emergency_stop()
    state(p, 11 * MS, q=0.011)
    tick = p.on_timer(11 * MS)
    assert tick.kind is TickKind.HOLD and tick.reason == 'emergency_stop' and tick.entered_hold
    np.testing.assert_allclose(tick.planned.q, 0.011)  # the error is against the plan
    state(p, 300 * MS, q=0.02)
    assert p.on_timer(300 * MS).kind is TickKind.HOLD  # latched
    p.reset()
    state(p, 301 * MS, q=0.02)
    tick = p.on_timer(301 * MS)
    assert tick.kind is TickKind.TRACK and blend.active
    np.testing.assert_allclose(tick.reference.q, 0.02)  # starts where the robot is
    np.testing.assert_allclose(tick.reference.v, 0.0, atol=1e-12)  # at its velocity
    np.testing.assert_allclose(tick.planned.q, 0.301)  # the plan went on
    # T = 3.75 x 0.281 / 2.0 = 0.53 s (> blend_time): the offset's speed stays within
    # half the limit.
    assert blend.duration_ns == pytest.approx(3.75 * 0.281 / 2.0 * 1e9, rel=1e-6)
    state(p, 900 * MS, q=0.9)
    late = p.on_timer(900 * MS)  # after the blend: the plan itself
    np.testing.assert_allclose(late.reference.q, late.planned.q)
    assert not blend.active


def test_a_slow_loop_holds_against_the_plan_and_blends_back_in_time():
    """A loop too late for the gains: HOLD ('slow_loop'), the plan going on; then TRACK."""
    blend = ResumeBlend(np.full(2, 2.0), blend_time=0.1)
    p = ControllerTickPolicy(2, 'realtime', 50 * MS, 10 * MS, blend=blend)
    for k in range(0, 1000, 5):
        p.add_reference(ref(k * MS, k * 1e-3))
    state(p, 10 * MS, q=0.01)
    assert p.on_timer(10 * MS).kind is TickKind.TRACK
    p.slow_loop(True)
    state(p, 11 * MS, q=0.011)
    tick = p.on_timer(11 * MS)
    assert tick.kind is TickKind.HOLD and tick.reason == 'slow_loop' and tick.entered_hold
    np.testing.assert_allclose(tick.reference.q, 0.011)  # held where it was measured
    np.testing.assert_allclose(tick.planned.q, 0.011)  # the error is against the plan
    state(p, 200 * MS, q=0.012)
    held = p.on_timer(200 * MS)
    assert held.kind is TickKind.HOLD and not held.entered_hold
    p.slow_loop(False)
    state(p, 201 * MS, q=0.012)
    tick = p.on_timer(201 * MS)
    assert tick.kind is TickKind.TRACK and blend.active
    np.testing.assert_allclose(tick.reference.q, 0.012)  # from where the robot is


def test_hold_without_any_reference_rests_where_the_robot_is():
    """With no reference ever, the hold is at the measured position when it began."""
    p = policy()
    state(p, 0, q=0.25)
    tick = p.on_timer(1 * MS)
    assert tick.kind is TickKind.HOLD and tick.entered_hold
    np.testing.assert_allclose(tick.reference.q, 0.25)
    assert tick.planned is None  # no plan: the controller reports no tracking error
    state(p, 2 * MS, q=0.20)
    np.testing.assert_allclose(p.on_timer(2 * MS).reference.q, 0.25)


def test_a_fresh_reference_ends_the_hold():
    """Once a reference covers the tick again, the policy tracks it and leaves the hold."""
    p = policy()
    state(p, 0, q=0.0)
    assert p.on_timer(0).kind is TickKind.HOLD
    p.add_reference(ref(0, 0.1))
    p.add_reference(ref(10 * MS, 0.2))
    state(p, 1 * MS)
    assert p.on_timer(1 * MS).kind is TickKind.TRACK and not p.holding
    state(p, 30 * MS)
    assert p.on_timer(30 * MS).entered_hold  # a new hold is a new entry


def test_lockstep_answers_each_state_at_its_stamp_once_covered():
    """Lockstep: a state waits until the reference covers its stamp, then is answered."""
    p = policy('lockstep')
    assert state(p, 2 * MS) is None  # no reference yet: pending
    p.add_reference(ref(0, 0.0))
    assert p.poll() is None  # the reference ends before the stamp
    p.add_reference(ref(2 * MS, 0.4))
    tick = p.poll()
    assert tick is not None and tick.kind is TickKind.TRACK and tick.t_ns == 2 * MS
    np.testing.assert_allclose(tick.reference.q, 0.4)
    assert p.poll() is None  # answered once


def test_lockstep_newer_state_replaces_the_pending_one():
    """Lockstep: of two states waiting, the newer is the one answered."""
    p = policy('lockstep')
    p.add_reference(ref(0, 0.0))
    state(p, 1 * MS)
    state(p, 3 * MS)
    p.add_reference(ref(4 * MS, 1.0))
    tick = p.poll()
    assert tick.t_ns == 3 * MS and p.poll() is None


def test_lockstep_ignores_timeouts_of_the_wall_clock():
    """Lockstep: however late the reference comes, the answer is for the state's stamp."""
    p = policy('lockstep')
    state(p, 500 * MS)
    p.add_reference(ref(500 * MS, 0.3))
    tick = p.poll()
    assert tick.kind is TickKind.TRACK and tick.t_ns == 500 * MS


def test_new_timeouts_apply_from_the_next_decision():
    """set_timeouts changes when a state counts as stale and when the reference ends."""
    p = policy()
    p.add_reference(ref(0, 0.0))
    state(p, 0)
    assert p.on_timer(8 * MS).kind is TickKind.NO_STATE
    p.set_timeouts(20 * MS, 1 * MS)
    assert p.on_timer(8 * MS).kind is TickKind.HOLD


def test_past_points_are_pruned_but_one_is_kept():
    """Deciding at t drops points older than the buffer's keep window, keeping one."""
    p = policy()
    for k in range(3000):
        p.add_reference(ref(k * MS, 0.0))
    state(p, 2999 * MS)
    p.on_timer(2999 * MS)
    assert 0 < len(p.buffer) < 1100


def test_realtime_trigger_state_answers_each_state_on_arrival():
    """Trigger 'state': each joint_states is answered at once, at the receiver's time."""
    p = ControllerTickPolicy(2, 'realtime', 5 * MS, 10 * MS, trigger='state')
    p.add_reference(ref(0, 0.0))
    p.add_reference(ref(10 * MS, 1.0))
    tick = p.on_state(4 * MS, np.full(2, 0.3), np.zeros(2), now_ns=5 * MS)
    assert tick.kind is TickKind.TRACK and (tick.t_ns, tick.stamp_ns) == (5 * MS, 4 * MS)
    np.testing.assert_allclose(tick.reference.q, 0.5)  # the reference at the receiver's time
    assert p.stale(10 * MS + 1) and not p.stale(10 * MS)  # 5 ms after its arrival


def test_state_freshness_is_its_arrival_not_its_stamp():
    """A state stamped 100 s ahead is not fresh for 100 s: it ages from its arrival."""
    p = ControllerTickPolicy(2, 'realtime', 5 * MS, 10 * MS, trigger='timer')
    p.add_reference(ref(0, 0.0))
    p.on_state(100_000 * MS, np.zeros(2), np.zeros(2), now_ns=1 * MS)
    assert p.on_timer(6 * MS).kind is TickKind.TRACK  # fresh: arrived 5 ms ago
    assert p.on_timer(6 * MS + 1).kind is TickKind.NO_STATE
    assert not p.tracking and p.lost(7 * MS)  # the next TRACK re-enters by a blend
    p = policy('lockstep')  # lockstep: the stamp is the simulation's time
    state(p, 500 * MS)
    assert p.arrival_ns == 500 * MS


def test_realtime_trigger_timer_leaves_the_tick_to_the_timer():
    """Trigger 'timer': a state is only stored; the timer's tick uses it."""
    p = ControllerTickPolicy(2, 'realtime', 5 * MS, 10 * MS, trigger='timer')
    p.add_reference(ref(0, 0.0))
    p.add_reference(ref(10 * MS, 1.0))
    assert p.on_state(4 * MS, np.zeros(2), np.zeros(2), now_ns=4 * MS) is None
    assert p.on_timer(5 * MS).kind is TickKind.TRACK


def test_reference_block_is_added_at_once():
    """add_references stores a block of points (rows) like point by point."""
    p = policy()
    times = [0, 5 * MS, 10 * MS]
    q = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]])
    assert p.add_references(times, q, np.ones((3, 2)), np.zeros((3, 2))) == 0
    state(p, 7 * MS)
    np.testing.assert_allclose(p.on_timer(7 * MS).reference.q, 0.7)


class Constant:
    """A followed reference that rests at ``q`` from ``start_ns`` on."""

    def __init__(self, start_ns: int, q: float) -> None:
        """Rest at ``q`` on both joints from ``start_ns``."""
        self.start_ns, self.q = start_ns, q

    def covers(self, t_ns: int) -> bool:
        """From the start on."""
        return t_ns >= self.start_ns

    def at(self, t_ns: int) -> ReferencePoint:
        """The rest point, stamped ``t_ns``."""
        return ReferencePoint(t_ns, np.full(2, self.q), np.zeros(2), np.zeros(2))


def test_a_followed_trajectory_replaces_the_buffer_until_released():
    """follow(source): ticks track the source, not the buffer; follow(None) goes back.

    Each switch re-enters through the blend, from the measured state.
    """
    blend = ResumeBlend(np.full(2, 100.0), blend_time=0.1)
    p = ControllerTickPolicy(2, 'realtime', 50 * MS, 50 * MS, blend=blend)
    p.add_references([0, 100 * MS], np.array([[0.0, 0.0], [1.0, 1.0]]), np.ones((2, 2)),
                     np.zeros((2, 2)))
    state(p, 10 * MS, q=0.1)
    assert p.on_timer(10 * MS).kind is TickKind.TRACK
    p.follow(Constant(20 * MS, 0.5))
    state(p, 20 * MS, q=0.2)
    tick = p.on_timer(20 * MS)
    np.testing.assert_allclose(tick.reference.q, 0.2)  # the blend starts where it is
    np.testing.assert_allclose(tick.planned.q, 0.5)
    state(p, 200 * MS, q=0.5)
    tick = p.on_timer(200 * MS)  # the buffer ended long ago: the source still tracks
    assert tick.kind is TickKind.TRACK
    np.testing.assert_allclose(tick.reference.q, 0.5)
    p.follow(None)
    assert p.on_timer(200 * MS).kind is TickKind.HOLD  # back to the (empty) buffer
    assert p.source is None


def test_lockstep_waits_for_the_followed_trajectorys_start():
    """Lockstep: a pending state is answered once a followed source covers its stamp."""
    p = policy('lockstep')
    assert state(p, 5 * MS) is None
    p.follow(Constant(10 * MS, 0.0))
    assert p.poll() is None  # it starts after the pending stamp
    p.follow(Constant(5 * MS, 0.0))
    tick = p.poll()
    assert tick is not None and tick.kind is TickKind.TRACK and tick.t_ns == 5 * MS
