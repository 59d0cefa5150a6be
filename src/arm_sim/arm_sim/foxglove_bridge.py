"""The Foxglove bridge: the running graph live in Foxglove, over the Foxglove WebSocket
protocol (the foxglove-sdk server), as the C++ foxglove_bridge does for a ROS robot.

    ros2 run arm_sim foxglove_bridge [--ros-args -p port:=8765 -p host:=127.0.0.1]

* **Topics.**  Every topic of the graphs on the domain (those of the ``namespaces`` and
  ``topics`` parameters) is advertised as a ``cdr`` channel with its ``ros2msg`` schema
  (from the Jazzy type store); later topics are picked up (``discovery_period``).  The bridge subscribes to a ROS topic only while a
  client subscribes to its channel, best effort (it never makes a publisher
  wait or resend), and relays the bytes exactly as received.  A message's log
  time is its header stamp (sim time), otherwise the latest ``/clock``.
* **One graph per namespace.**  Another graph's states and commands (a stray simulator
  on the domain) are not relayed, nor its clock-stamped messages
  (:mod:`arm_sim.bridge_graphs`); each refused sender is named once.
* **Rate.**  A viewer needs tens of frames a second, the graph publishes a
  thousand: the bridge takes each topic's newest message ``max_rate`` times a
  second (100 Hz by default) from a depth-1 reader, so the messages in between
  never reach Python (taking every message of a 1 kHz graph costs a quarter of
  a core on this machine, which a CPU-bound lockstep graph feels).
  ``max_rate: 0`` relays every message.
* **Time.**  ``/clock`` is broadcast (capability ``Time``), so Foxglove's timeline
  follows sim time.
* **Client publish.**  A channel a client advertises (``cdr`` with a ROS schema
  name) becomes a ROS publisher on its topic; its messages are published as
  they arrive.  The 3D panel's clicked points on ``/arm/goal`` are goals for
  the trajectory node.
* **Assets.**  The meshes each robot's description (``/robot_description``, one per
  namespace) names are served to a client's URDF layer (``fetchAsset``: ``package://``
  resolved as ROS does), and nothing else (:class:`arm_sim.bridge_policy.AssetPolicy`).
* **Parameters.**  Every node's ROS parameters appear as ``<node>.<param>``
  (foxglove_bridge's convention; ``left/<node>.<param>`` in /left), read through the nodes' parameter services and
  kept current from ``/parameter_events``; a set goes through the node's
  ``set_parameters`` service, and a value the node rejects comes back as a status
  message with the node's reason.

The parameter proxy is :mod:`arm_sim.bridge_parameters`, what a client may do
:mod:`arm_sim.bridge_policy` (pure), the conversion of values :mod:`arm_sim.bridge_values`.
The SDK calls its listener on its own threads: every piece of work is handed to
the ROS executor (a queue it polls every 20 ms) and only that thread touches
rclpy.  Bursts beyond the server's backlog are dropped by the SDK for a slow
client, never queued in front of the graph.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from typing import Any

import foxglove
from foxglove import Capability, Channel, Schema, StatusLevel
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore

from arm_msgs_py import names
from arm_msgs_py.cdr import header_stamp_ns
from arm_msgs_py.parse import MessageError
from arm_msgs_py.qos import viewer_reads_latched
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.sources import SHARED_DEPTH
from arm_msgs_py.spin import run_nodes
from arm_sim.bridge_assets import BridgeAssets
from arm_sim.bridge_graphs import BridgeGraphs
from arm_sim.bridge_listener import BridgeListener
from arm_sim.bridge_parameters import ParameterProxy
from arm_sim.bridge_params import FOXGLOVE_BRIDGE
from arm_sim.bridge_policy import ClientPolicy, HoldBack
from arm_sim.msgtypes import message_class, starts_with_stamp

__all__ = ["FoxgloveBridge", "main"]

CLOCK_RELAY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
EVERY_MESSAGE_DEPTH = 1000  # max_rate 0: what the reader holds between two takes
WORK_PERIOD_S = 0.02  # the executor takes the clients' requests this often
_SKIPPED_TOPICS = ("/rosout", "/parameter_events")


class FoxgloveBridge(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("foxglove_bridge", **kwargs)
        p = FOXGLOVE_BRIDGE.validate(declare_specs(self, FOXGLOVE_BRIDGE.specs))
        self.only = set(p.topics)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._work: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self.holdback = HoldBack()  # a new client channel's messages, until ROS listens
        # wall-clock timers (the graph may run on sim time); the work queue is polled, as
        # the events executor has no guard conditions
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WORK_PERIOD_S, self._run_work, clock=wall)
        self.channels: dict[str, Channel] = {}
        self.types: dict[str, str] = {}
        self.stamped: dict[str, bool] = {}  # topic -> its messages start with a stamp
        self.subscribers: dict[str, int] = {}  # topic -> clients subscribed
        self.graphs = BridgeGraphs(self.get_namespace(), p.graph_id)
        self.shared: set[str] = set()  # topics another graph's sender shares: read deeper
        self._refusals = 0  # messages refused (bridge_graphs) when last looked at
        self.subscriptions_: dict[str, Any] = {}  # on the relay node, taken by a timer
        # the relay's readers live on a node no executor waits on: the relay timer takes
        # their messages, so a message it does not relay never wakes Python
        self._relay_node = Node(
            "foxglove_bridge_relay", context=self.context, start_parameter_services=False
        )
        self.max_rate = p.max_rate
        self._due: dict[str, float] = {}  # topic -> when its next relay is due (max_rate)
        self.client_pubs: dict[tuple[int, int], Any] = {}
        # what a client may do (safe defaults: goals, and the controller's and the
        # trajectory's parameters)
        self.policy = ClientPolicy(
            p.capabilities,
            p.client_topics,
            p.writable_parameters,
            p.max_client_message_bytes,
            p.max_client_rate,
            p.namespaces,
        )
        self.client_dropped = 0
        self.last_clock_ns = 0
        self.relayed = 0
        self.parameters = ParameterProxy(self, self.policy, self._status, self.submit)
        self._listener = BridgeListener(self)
        self.assets = BridgeAssets(self)  # the meshes the robots' descriptions name
        self.server = foxglove.start_server(
            name="arm",
            host=p.host,
            port=p.port,
            capabilities=[
                cap
                for name, cap in (
                    ("client_publish", Capability.ClientPublish),
                    ("parameters", Capability.Parameters),
                    ("time", Capability.Time),
                )
                if name in self.policy.caps
            ],
            server_listener=self._listener,
            supported_encodings=["cdr"],
            asset_handler=self.assets.fetch if "assets" in self.policy.caps else None,
        )
        self.port = self.server.port
        self.parameters.server = self.server
        self.create_subscription(
            message_class("rosgraph_msgs/msg/Clock"),
            names.CLOCK,
            self._on_clock,
            CLOCK_RELAY_QOS,
            raw=True,
        )
        period = 1.0 / self.max_rate if self.max_rate > 0.0 else 0.005
        # runs only while a client subscribes to something (an idle bridge stays asleep)
        self._relay_timer = self.create_timer(period, self._take_relayed, clock=wall)
        self._relay_timer.cancel()
        self.create_subscription(
            ParameterEvent, "/parameter_events", self.parameters.on_parameter_event, 100
        )
        self.create_timer(p.discovery_period, self._discover, clock=wall)
        self._discover()
        self.get_logger().info(
            f"Foxglove WebSocket server on ws://{p.host}:{self.port} "
            "(Foxglove: Open connection > Foxglove WebSocket)"
        )

    # ----------------------------------------------------------- thread hand-off
    def submit(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the executor thread within WORK_PERIOD_S (callable from any
        thread)."""
        self._work.put(fn)

    def _run_work(self) -> None:
        self._release_held()
        while True:
            try:
                fn = self._work.get_nowait()
            except queue.Empty:
                return
            try:
                fn()
            except Exception as exc:
                self.get_logger().error(f"bridge: {exc}")

    # ------------------------------------------------------------------ topics
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic.endswith(names.ROBOT_DESCRIPTION) and topic not in self.assets.described:
                self.assets.listen(topic)  # each graph's robot (one per namespace)
            if topic in self.channels or topic in _SKIPPED_TOPICS or not types:
                continue
            if (self.only and topic not in self.only) or not self.policy.shows(topic):
                continue
            msgtype = types[0]
            try:
                text = self.typestore.generate_msgdef(msgtype, ros_version=2)[0]
            except Exception:
                continue
            self.types[topic] = msgtype
            self.stamped[topic] = starts_with_stamp(self.typestore, msgtype)
            self.channels[topic] = Channel(
                topic,
                message_encoding="cdr",
                schema=Schema(name=msgtype, encoding="ros2msg", data=text.encode()),
            )
        self.parameters.refresh()

    def client_subscribed(self, topic: str, delta: int) -> None:
        ns, base = names.split_namespace(topic)
        if base not in (None, names.JOINT_STATES):
            self._reader(ns + names.JOINT_STATES, delta)  # the graph's time (bridge_graphs)
        self._reader(topic, delta)

    def _reader(self, topic: str, delta: int) -> None:
        count = self.subscribers.get(topic, 0) + delta
        self.subscribers[topic] = max(count, 0)
        if count > 0 and topic not in self.subscriptions_ and topic in self.types:
            self._listen(topic)
        elif count <= 0 and topic in self.subscriptions_:
            self._relay_node.destroy_subscription(self.subscriptions_.pop(topic))
        if self.subscriptions_ and self._relay_timer.is_canceled():
            self._relay_timer.reset()
        elif not self.subscriptions_ and not self._relay_timer.is_canceled():
            self._relay_timer.cancel()

    def _listen(self, topic: str) -> None:
        self.subscriptions_[topic] = self._relay_node.create_subscription(
            message_class(self.types[topic]),
            topic,
            lambda data: None,  # never called: the relay timer takes the messages
            self._qos_for(topic),
            raw=True,
        )

    def _qos_for(self, topic: str) -> QoSProfile:
        """Best effort, volatile (reliable and transient local for a latched topic:
        :func:`arm_msgs_py.qos.viewer_reads_latched`), depth 1 at a capped rate or enough
        for every message between two takes."""
        infos = self.get_publishers_info_by_topic(topic)
        latched = viewer_reads_latched(
            topic,
            bool(infos)
            and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos),
        )
        depth = SHARED_DEPTH if topic in self.shared else 1  # (one history for all writers)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth if self.max_rate > 0.0 else EVERY_MESSAGE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if latched else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _take_relayed(self) -> None:
        """Take what the relay's readers hold and relay, at a capped rate, the newest
        message of each that is its graph's (every one with ``max_rate: 0``)."""
        now, period = time.monotonic(), 1.0 / self.max_rate if self.max_rate > 0.0 else 0.0
        for topic, sub in self.subscriptions_.items():
            due = self._due.get(topic, 0.0)  # a late timer's catch-up is no faster relay
            if now < due:
                continue
            self._due[topic] = max(due + period, now - period)
            newest = None
            while True:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, True)
                if got is None:
                    break
                kept = self._kept(topic, got[0])
                if kept is not None:
                    if period == 0.0:
                        self._relay(topic, *kept)
                    else:
                        newest = kept  # a reader deeper than one (shared) holds several
            if newest is not None:
                self._relay(topic, *newest)
        if self.graphs.refused != self._refusals:
            self._refusals = self.graphs.refused
            self._name_refused()

    def _kept(self, topic: str, data: bytes) -> tuple[bytes, int] | None:
        """``(data, log time)`` of a message of this graph (None: another graph's); the log
        time is its header stamp, or the latest sim time (no stamp, a bad one)."""
        t = self.last_clock_ns
        stamped = self.stamped[topic]
        if stamped:
            try:
                t = header_stamp_ns(data, topic)
            except MessageError:
                pass
        if not self.graphs.keep(topic, data, t if stamped else None, time.monotonic()):
            return None
        return data, t

    def _relay(self, topic: str, data: bytes, t: int) -> None:
        self.channels[topic].log(data, log_time=t)
        self.relayed += 1

    def _name_refused(self) -> None:
        """Name each refused sender once; a topic it shares is read deeper from now on (in
        a reader one deep, its messages would push this graph's out before they are
        taken)."""
        for topic, line in self.graphs.untold():
            self.get_logger().warning(line)
            if topic not in self.shared and topic in self.subscriptions_:
                self.shared.add(topic)
                self._relay_node.destroy_subscription(self.subscriptions_.pop(topic))
                self._listen(topic)

    def _on_clock(self, data: bytes) -> None:
        try:
            t = header_stamp_ns(data, names.CLOCK)
        except MessageError:
            return
        self.last_clock_ns = t
        self.server.broadcast_time(t)  # a client that subscribes /clock gets it relayed

    # ---------------------------------------------------------- client publish
    def client_advertised(self, key: tuple[int, int], topic: str, schema: str) -> None:
        refusal = self.policy.channel_refusal(topic)
        if refusal:
            self._status(refusal)
            return
        try:
            cls = message_class(schema)
        except (ValueError, ImportError, AttributeError):
            self.server.publish_status(
                f"{topic}: cannot publish messages of type {schema!r} into ROS",
                StatusLevel.Error,
            )
            return
        self.client_pubs[key] = self.create_publisher(cls, topic, 10)
        self.holdback.opened(key, time.monotonic())
        self.get_logger().info(f"client channel {topic} ({schema}) published into ROS")

    def client_unadvertised(self, key: tuple[int, int]) -> None:
        pub = self.client_pubs.pop(key, None)
        self.policy.forget(key)
        self.holdback.forget(key)
        if pub is not None:
            self.destroy_publisher(pub)

    def client_message(self, key: tuple[int, int], data: bytes) -> None:
        pub = self.client_pubs.get(key)
        if pub is None:
            return  # a channel that was refused: nothing reaches ROS
        now = time.monotonic()
        drop = self.policy.message_drop(key, len(data), now)
        if drop:
            self._drop(drop)
            return
        for d in self.holdback.offer(key, data, pub.get_subscription_count() > 0, now):
            pub.publish(d)

    def _release_held(self) -> None:
        """Client messages held for a new channel's first subscriber (HoldBack)."""
        now = time.monotonic()
        for key in self.holdback.waiting():
            pub = self.client_pubs.get(key)
            if pub is None:
                self.holdback.forget(key)
                continue
            for d in self.holdback.due(key, pub.get_subscription_count() > 0, now):
                pub.publish(d)

    def _drop(self, what: str) -> None:
        self.client_dropped += 1
        if self.client_dropped == 1 or self.client_dropped % 100 == 0:
            self._status(f"dropped {what} ({self.client_dropped} dropped so far)")

    # -------------------------------------------------------------- parameters
    def _status(self, message: str) -> None:
        self.get_logger().warning(message)
        self.server.publish_status(message, StatusLevel.Error)

    def destroy_node(self) -> None:
        self.server.stop()
        for ch in self.channels.values():
            ch.close()
        self._relay_node.destroy_node()
        super().destroy_node()


def main(args=None) -> int:
    return run_nodes([FoxgloveBridge], args)


if __name__ == "__main__":
    raise SystemExit(main())
