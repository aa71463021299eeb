"""QoS profiles of the svea topics.

* :data:`CONTROL` -- the cyclic state / command / tau_d topics: reliable (lockstep
  needs every sample; in real-time mode at most one sample per topic is in flight
  per cycle, so retransmission costs little), keep-last 1 (a late sample is
  superseded by the next, never queued), volatile.
* :data:`SETPOINT` -- timed set-points (``q_d``, ``tau_ext``): reliable,
  transient-local, depth 100, so that a schedule sent ahead of time reaches a node
  that starts later and no event of a burst is lost.
* :data:`DIAGNOSTICS` -- reliable, depth 10 (the ROS convention for /diagnostics).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

CONTROL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

CONTROL_BEST_EFFORT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)

SETPOINT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def control(reliable: bool = True) -> QoSProfile:
    """The cyclic-topic profile, reliable or best effort."""
    return CONTROL if reliable else CONTROL_BEST_EFFORT
