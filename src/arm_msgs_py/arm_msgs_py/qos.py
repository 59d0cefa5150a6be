"""QoS of each topic.

State, setpoints and commands are the lockstep loop: reliable, and deep enough
that no message of a tick is dropped.  /clock is published reliable with depth
1 (rclpy's time source subscribes best effort, which matches).  Markers and
diagnostics are for people: reliable, shallow.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["CLOCK_QOS", "CONTROL_QOS", "LATEST_QOS", "TOPIC_QOS", "VIEW_QOS"]

CONTROL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# for a subscriber that acts on the newest message only (the controller's states): in
# lockstep only one is in flight anyway, and in real-time mode a controller that falls
# behind must skip to the newest state instead of working off a backlog
LATEST_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE
)
VIEW_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE
)

# the QoS each topic is published with (the recorder stores it as offered_qos_profiles)
TOPIC_QOS = {
    "/clock": CLOCK_QOS,
    "/joint_states": CONTROL_QOS,
    "/arm/setpoint": CONTROL_QOS,
    "/arm/joint_commands": CONTROL_QOS,
    "/arm/task_errors": CONTROL_QOS,
    "/arm/ee_pose": CONTROL_QOS,
    "/arm/markers": VIEW_QOS,
    "/diagnostics": VIEW_QOS,
}
