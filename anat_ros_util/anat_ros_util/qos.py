"""QoS, one named decision per kind of topic.

Every publisher is RELIABLE but the real-time effort_command (STATE_QOS), so that a
subscriber with rclpy's default profile, a default ``ros2 topic echo`` and ``ros2 bag
record`` see them and lockstep runs lose nothing. The loop's own subscriptions of its
state and command are BEST_EFFORT (STATE_QOS).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def keep_last_qos(depth: int, *, reliable: bool = True, latched: bool = False
                  ) -> QoSProfile:
    """A keep-last profile, RELIABLE or BEST_EFFORT; ``latched``: transient-local."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def reliable_qos(depth: int, *, latched: bool = False) -> QoSProfile:
    """A RELIABLE keep-last profile; ``latched`` keeps the history for late joiners."""
    return keep_last_qos(depth, latched=latched)


#: High-rate state and commands (joint_states, effort_command) as the loop reads them,
#: and the real-time effort_command as the controller sends it: only the newest sample
#: matters to the loop, so they are BEST_EFFORT, as sensor data is: a lost sample is
#: skipped, where a reliable stream would hold every later one back until the loss is
#: repaired (seconds after a datagram is dropped on a loaded machine, so that stale
#: states arrive late and in a burst). Lockstep recovers a lost one: the plant
#: republishes its step while it waits. ``ros2 topic echo`` and ``ros2 bag record``
#: adapt to a best-effort publisher.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
#: The same streams' publishers in lockstep (the plant's joint_states and /clock, the
#: controller's effort_command): RELIABLE with a deep history (1000, a second of a 1 kHz
#: run). Time waits for the loop there, so a repair costs nothing but time, and a
#: recorder that falls behind on a loaded host still gets every sample: the bag of a
#: lockstep run holds every tick. The loop's own subscriptions stay STATE_QOS: a reliable
#: writer serves best-effort readers as they are.
LOCKSTEP_STATE_QOS = reliable_qos(1000)


#: The robot's joint_states publisher in real time: RELIABLE, KEEP_LAST 1, so that a
#: subscriber with rclpy's default profile (reliable, volatile, depth 10), as most nodes
#: and tutorials subscribe, is matched: a best-effort writer matches no reliable reader.
#: Keep-last 1: the writer never waits for a reader and repairs only the newest state, so
#: a reliable reader that lost one gets the next, not a backlog. The loop's readers stay
#: STATE_QOS (a reliable writer serves a best-effort reader as it is, no repair), so
#: their freshness rules are unchanged; the writer costs the loop's process some CPU
#: (docs/design.md, "Who reads joint_states").
REALTIME_JOINT_STATES_QOS = reliable_qos(1)


def state_qos(mode: str) -> QoSProfile:
    """The publishers' profile of a command stream (effort_command) in ``mode``."""
    return LOCKSTEP_STATE_QOS if mode == 'lockstep' else STATE_QOS


def joint_states_qos(mode: str) -> QoSProfile:
    """The robot's joint_states publisher profile in ``mode``."""
    return LOCKSTEP_STATE_QOS if mode == 'lockstep' else REALTIME_JOINT_STATES_QOS
#: Reference streams (workspace_reference, joint_reference): batches of future points,
#: kept for late joiners (TRANSIENT_LOCAL, the last 1000 batches, about 10 s at the
#: trajectory's 100 messages per second): a receiver that starts after the sender, or
#: falls behind for a while (a recorder on a loaded machine), still gets every point,
#: in order. Receivers drop repeats.
REFERENCE_QOS = reliable_qos(1000, latched=True)
#: Per-tick records for recorders and the experiment (tracking_error, tool_position,
#: the mock plant's true state): a deep queue (10 s at 1 kHz, 5 s of a lockstep run at
#: twice real time), so that a recorder that falls behind for a while loses nothing, and
#: kept for late joiners (TRANSIENT_LOCAL): discovery matches each side on its own, so
#: a writer may see a recorder only after its first samples went out; the recorder
#: still gets them.
RECORD_QOS = reliable_qos(10000, latched=True)
#: Latched data (workspace_path): late joiners such as RViz still get the last message.
LATCHED_QOS = reliable_qos(1, latched=True)
#: tf, as tf2_ros' broadcasters offer it: /tf reliable, volatile, depth 100
#: (DynamicBroadcasterQoS); /tf_static reliable, transient local, depth 1
#: (StaticBroadcasterQoS), one message holding every fixed transform.
TF_QOS = reliable_qos(100)
TF_STATIC_QOS = reliable_qos(1, latched=True)
#: Commands to a node (emergency_stop): reliable and volatile, so that every reliable
#: publisher is heard, latched or not.
EVENT_QOS = reliable_qos(10)
#: /diagnostics, as diagnostic_aggregator expects.
DIAGNOSTICS_QOS = reliable_qos(10)
