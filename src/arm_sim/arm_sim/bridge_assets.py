"""The meshes each robot description names (``/robot_description``, one per namespace),
served to a Foxglove client's URDF layer (``fetchAsset``: ``package://`` resolved as ROS
does), and nothing else (:class:`arm_sim.bridge_policy.AssetPolicy`)."""

from __future__ import annotations

from arm_msgs_py import names
from arm_msgs_py.qos import TOPIC_QOS
from arm_msgs_py.ros_qos import profile
from arm_sim.bridge_policy import AssetPolicy
from arm_sim.msgtypes import message_class
from arm_sim.robot_files import resolve

__all__ = ["BridgeAssets"]


class BridgeAssets:
    def __init__(self, bridge) -> None:
        self.bridge = bridge
        self.policy = AssetPolicy()
        self.described: set[str] = set()  # the robot descriptions listened to
        self.served = 0

    def listen(self, topic: str) -> None:
        """Read the robot description on ``topic`` (once; only if assets are served and
        its namespace is shown)."""
        self.described.add(topic)
        if "assets" in self.bridge.policy.caps and self.bridge.policy.shows(topic):
            qos, cls = (
                profile(TOPIC_QOS[names.ROBOT_DESCRIPTION]),
                message_class("std_msgs/msg/String"),
            )
            self.bridge.create_subscription(cls, topic, self._on_description, qos)

    def _on_description(self, msg) -> None:
        count = self.policy.describe(msg.data)
        self.bridge.get_logger().info(
            f"robot description: {count} mesh file(s) named, {len(self.policy.allowed)} a "
            "client may fetch"
        )

    def fetch(self, uri: str) -> bytes | None:
        """The SDK's asset handler (its own thread): the bytes of a mesh the robot
        description names, resolved as ROS resolves ``package://``; None (the client is
        told the asset was not found) for anything else."""
        why = self.policy.refusal(uri)
        if why is None:
            try:
                data = resolve(uri).read_bytes()
            except (OSError, ValueError) as exc:
                why = f"{uri}: {exc}"
            else:
                self.served += 1
                return data
        self.bridge.submit(lambda: self.bridge.get_logger().warning(f"asset refused: {why}"))
        return None
