"""rclpy QoS profiles of the topics (built from the plain specs in :mod:`arm_msgs_py.qos`)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from arm_msgs_py import qos

__all__ = [
    "CLOCK_QOS",
    "CLOCK_READER_QOS",
    "CONTROL_QOS",
    "LATEST_QOS",
    "TOPIC_QOS",
    "VIEW_QOS",
    "profile",
]

_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_RELIABILITY = {
    "reliable": ReliabilityPolicy.RELIABLE,
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
}
_DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
}


def profile(spec: qos.QosSpec) -> QoSProfile:
    """The rclpy profile of a :class:`~arm_msgs_py.qos.QosSpec`."""
    return QoSProfile(
        history=_HISTORY[spec.history],
        depth=spec.depth,
        reliability=_RELIABILITY[spec.reliability],
        durability=_DURABILITY[spec.durability],
    )


CONTROL_QOS = profile(qos.CONTROL)
LATEST_QOS = profile(qos.LATEST)
CLOCK_QOS = profile(qos.CLOCK)
CLOCK_READER_QOS = profile(qos.CLOCK_READER)
VIEW_QOS = profile(qos.VIEW)
TOPIC_QOS = {topic: profile(spec) for topic, spec in qos.TOPIC_QOS.items()}
