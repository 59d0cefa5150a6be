"""The QoS of each topic, as plain data (no ROS import).

State, setpoints and commands are the lockstep loop: reliable, and deep enough
that no message of a tick is dropped.  /clock is published reliable with depth
1 (rclpy's time source subscribes best effort, which matches).  Markers and
diagnostics are for people: reliable, shallow.

:mod:`arm_msgs_py.ros_qos` turns these into rclpy profiles; the bag writer
stores them as each channel's offered QoS.
"""

from __future__ import annotations

from typing import NamedTuple

from arm_msgs_py import names

__all__ = [
    "CLOCK",
    "CLOCK_READER",
    "CONFIGURATION",
    "CONFIGURATION_READER",
    "DESCRIPTION",
    "CONTROL",
    "CONTROL_WRITER",
    "GOAL",
    "LATCHED_TOPICS",
    "LATEST",
    "TOPIC_QOS",
    "VIEW",
    "QosSpec",
    "viewer_reads_latched",
]


class QosSpec(NamedTuple):
    """History (``keep_last`` | ``keep_all``), depth, reliability (``reliable`` |
    ``best_effort``) and durability (``volatile`` | ``transient_local``)."""

    history: str
    depth: int
    reliability: str = "reliable"
    durability: str = "volatile"


# the nodes' own reliable readers of the control topics
CONTROL = QosSpec("keep_last", 1000)
# what the control topics are published with: a reliable writer keeps this many samples
# for a reader that has not acknowledged them, 5 s at 1 kHz, so that a recorder that falls
# behind on a busy machine still gets every one (with 1 s, the recorder of a 3-minute
# processes soak missed 5 % of the states; with 5 s, none: docs/reliability.md); offered
# to late joiners (transient local): a recorder whose reader matched after the first
# messages still gets them; the nodes' own readers stay volatile (a node restarted mid-run
# wants the present)
CONTROL_WRITER = QosSpec("keep_last", 5000, "reliable", "transient_local")
# for a subscriber that acts on the newest message only: in lockstep only one is in flight,
# and in real-time mode a controller that falls behind skips to the newest state
LATEST = QosSpec("keep_last", 1)
CLOCK = QosSpec("keep_last", 1)
# the trajectory's reader of /clock, which it acts on: deeper than the writer's one, as one
# history holds every writer's clock (another graph's on the domain would push this graph's
# out of a one-deep reader before it is taken)
CLOCK_READER = QosSpec("keep_last", 100)
VIEW = QosSpec("keep_last", 10)

# a node's configuration: kept for late subscribers (a recorder started by hand after the
# nodes), as robot_state_publisher latches its URDF, and deep enough that a recorder a
# moment behind (a busy machine) still gets every change, not only the newest
CONFIGURATION = QosSpec("keep_last", 100, "reliable", "transient_local")
# a node's reader of the configurations: each node's newest ones, kept for it if it joins late
CONFIGURATION_READER = QosSpec("keep_last", 20, "reliable", "transient_local")
# the robot's description: the newest one only
DESCRIPTION = QosSpec("keep_last", 1, "reliable", "transient_local")

# the QoS each topic is published with
# goals from a user (Foxglove's 3D panel): few, each one matters
GOAL = QosSpec("keep_last", 10)

TOPIC_QOS: dict[str, QosSpec] = {
    names.CLOCK: CLOCK,
    names.JOINT_STATES: CONTROL_WRITER,
    names.SETPOINT: CONTROL_WRITER,
    names.COMMANDS: CONTROL_WRITER,
    names.TASK_ERRORS: CONTROL_WRITER,
    names.EE_POSE: CONTROL_WRITER,
    names.MARKERS: VIEW,
    names.CONTACT_FORCE: CONTROL_WRITER,
    names.DIAGNOSTICS: VIEW,
    names.GOAL: GOAL,
    names.JOINT_TRAJECTORY: GOAL,
    names.CONFIGURATION: CONFIGURATION,
    names.ROBOT_DESCRIPTION: DESCRIPTION,  # latched, as robot_state_publisher does
}

# the graph's topics whose newest message is state that a late joiner needs, as
# robot_state_publisher latches its URDF: a viewer reads them reliable and transient local
LATCHED_TOPICS = frozenset({names.CONFIGURATION, names.ROBOT_DESCRIPTION})


def viewer_reads_latched(topic: str, every_publisher_transient_local: bool) -> bool:
    """Whether a viewer that takes the newest message now and then (the Foxglove bridge, at
    its ``max_rate``) reads ``topic`` (a full name, in any namespace) reliable and
    transient local (only where every publisher offers it: a transient local reader
    matches no volatile writer).  The graph's own topics: only :data:`LATCHED_TOPICS`.  The loop's are
    transient local for a recorder that matched late, and a viewer reads them best effort:
    a reliable reader of a 1 kHz topic that misses some (its shared-memory port overflowed
    while it was descheduled) is repaired in bursts of up to the writer's history (then
    1,000 samples), which overflow its port again; in the composed soak that storm never ended,
    the trajectory's sender at 15 % of a core repairing setpoints the bridge never relays
    (docs/reliability.md).  Another topic: latched when every publisher offers transient
    local, as foxglove_bridge does."""
    _, graph_topic = names.split_namespace(topic)
    if graph_topic is not None and graph_topic not in LATCHED_TOPICS:
        return False
    return every_publisher_transient_local
