"""The Foxglove bridge: the running graph live in Foxglove, over the Foxglove WebSocket
protocol (the foxglove-sdk server), as the C++ foxglove_bridge does for a ROS robot.

    ros2 run arm_sim foxglove_bridge [--ros-args -p port:=8765 -p host:=127.0.0.1]

* **Topics.**  Every topic of the graph (or those of the ``topics`` parameter) is
  advertised as a ``cdr`` channel with its ``ros2msg`` schema (``pkg/msg/Type``,
  the text from the Jazzy type store); topics that appear later are picked up
  (``discovery_period``).  The bridge subscribes to a ROS topic only while a
  client subscribes to its channel, best effort (it never makes a publisher
  wait or resend), and relays the bytes exactly as received.  A message's log
  time is its header stamp (sim time), otherwise the latest ``/clock``.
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
* **Parameters.**  Every node's ROS parameters appear as ``<node>.<param>``
  (foxglove_bridge's convention), read through the nodes' parameter services and
  kept current from ``/parameter_events``; a set goes through the node's
  ``set_parameters`` service, and a value the node rejects comes back as a status
  message with the node's reason.

The SDK calls its listener on its own threads: every piece of work is handed to
the ROS executor (a queue it polls every 20 ms) and only that thread touches
rclpy.  Bursts beyond the server's backlog are dropped by the SDK for a slow
client, never queued in front of the graph.
"""

from __future__ import annotations

import fnmatch
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import foxglove
from foxglove import Capability, Channel, Parameter, ParameterType, Schema, StatusLevel
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.msg import ParameterEvent, ParameterValue
from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.clock import Clock as SteadyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import Stores, get_typestore

from arm_msgs_py import names
from arm_msgs_py.cdr import header_stamp_ns
from arm_msgs_py.parse import MessageError
from arm_msgs_py.ros_params import declare_specs
from arm_msgs_py.spin import run_nodes
from arm_sim.msgtypes import message_class, starts_with_stamp
from arm_sim.node_params import FOXGLOVE_BRIDGE

__all__ = ["FoxgloveBridge", "main", "ros_value", "to_ros_value"]

CLOCK_RELAY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
EVERY_MESSAGE_DEPTH = 1000  # max_rate 0: what the reader holds between two takes
SERVICE_TIMEOUT_S = 2.0
WORK_PERIOD_S = 0.02  # the executor takes the clients' requests this often
_SKIPPED_TOPICS = ("/rosout", "/parameter_events")


def ros_value(v: ParameterValue) -> Any:
    """The native Python value of a ROS ParameterValue (None if unset)."""
    t = v.type
    if t == RosType.PARAMETER_BOOL:
        return bool(v.bool_value)
    if t == RosType.PARAMETER_INTEGER:
        return int(v.integer_value)
    if t == RosType.PARAMETER_DOUBLE:
        return float(v.double_value)
    if t == RosType.PARAMETER_STRING:
        return str(v.string_value)
    if t == RosType.PARAMETER_BYTE_ARRAY:
        return bytes(v.byte_array_value)
    if t == RosType.PARAMETER_BOOL_ARRAY:
        return [bool(x) for x in v.bool_array_value]
    if t == RosType.PARAMETER_INTEGER_ARRAY:
        return [int(x) for x in v.integer_array_value]
    if t == RosType.PARAMETER_DOUBLE_ARRAY:
        return [float(x) for x in v.double_array_value]
    if t == RosType.PARAMETER_STRING_ARRAY:
        return [str(x) for x in v.string_array_value]
    return None


def to_ros_value(value: Any, like: int) -> ParameterValue:
    """A ROS ParameterValue of ``value`` in the type ``like`` (the parameter's current
    type), so that a 2 typed in Foxglove sets a double parameter to 2.0.  ValueError if
    the value does not fit the type."""
    v = ParameterValue(type=like)
    try:
        if like == RosType.PARAMETER_BOOL:
            if not isinstance(value, bool):
                raise ValueError
            v.bool_value = value
        elif like == RosType.PARAMETER_INTEGER:
            if isinstance(value, bool) or float(value) != int(value):
                raise ValueError
            v.integer_value = int(value)
        elif like == RosType.PARAMETER_DOUBLE:
            if isinstance(value, bool):
                raise ValueError
            v.double_value = float(value)
        elif like == RosType.PARAMETER_STRING:
            v.string_value = str(value)
        elif like == RosType.PARAMETER_BOOL_ARRAY:
            v.bool_array_value = [bool(x) for x in value]
        elif like == RosType.PARAMETER_INTEGER_ARRAY:
            v.integer_array_value = [int(x) for x in value]
        elif like == RosType.PARAMETER_DOUBLE_ARRAY:
            v.double_array_value = [float(x) for x in value]
        elif like == RosType.PARAMETER_STRING_ARRAY:
            if isinstance(value, str):
                raise ValueError
            v.string_array_value = [str(x) for x in value]
        else:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"{value!r} does not fit the parameter's type {like}") from None
    return v


def _fox_parameter(name: str, value: Any) -> Parameter:
    if isinstance(value, float):
        return Parameter(name, value=value, type=ParameterType.Float64)
    if isinstance(value, list) and value and all(isinstance(x, float) for x in value):
        return Parameter(name, value=value, type=ParameterType.Float64Array)
    return Parameter(name, value=value)


class _Listener(foxglove.ServerListener):
    """The SDK's callbacks: each hands its work to the bridge's executor thread."""

    def __init__(self, bridge: FoxgloveBridge) -> None:
        self.bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        self.bridge.submit(lambda: self.bridge.client_subscribed(channel.topic, +1))

    def on_unsubscribe(self, client, channel) -> None:
        self.bridge.submit(lambda: self.bridge.client_subscribed(channel.topic, -1))

    def on_client_advertise(self, client, channel) -> None:
        key = (client.id, channel.id)
        topic, schema = channel.topic, channel.schema_name
        self.bridge.submit(lambda: self.bridge.client_advertised(key, topic, schema))

    def on_client_unadvertise(self, client, client_channel_id) -> None:
        key = (client.id, client_channel_id)
        self.bridge.submit(lambda: self.bridge.client_unadvertised(key))

    def on_message_data(self, client, client_channel_id, data) -> None:
        key, payload = (client.id, client_channel_id), bytes(data)
        self.bridge.submit(lambda: self.bridge.client_message(key, payload))

    def on_get_parameters(self, client, param_names, request_id=None) -> list[Parameter]:
        return self.bridge.cached_parameters(param_names)

    def on_set_parameters(self, client, parameters, request_id=None) -> list[Parameter]:
        return self.bridge.set_parameters_blocking(parameters)


class FoxgloveBridge(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("foxglove_bridge", **kwargs)
        p = FOXGLOVE_BRIDGE.validate(declare_specs(self, FOXGLOVE_BRIDGE.specs))
        self.only = set(p["topics"])
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._work: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        # wall-clock timers (the graph may run on sim time); the work queue is polled, as
        # the events executor has no guard conditions
        wall = SteadyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(WORK_PERIOD_S, self._run_work, clock=wall)
        self.channels: dict[str, Channel] = {}
        self.types: dict[str, str] = {}
        self.stamped: dict[str, bool] = {}  # topic -> its messages start with a stamp
        self.subscribers: dict[str, int] = {}  # topic -> clients subscribed
        self.subscriptions_: dict[str, Any] = {}  # on the relay node, taken by a timer
        # the relay's readers live on a node no executor waits on: the relay timer takes
        # their messages, so a message it does not relay never wakes Python
        self._relay_node = Node(
            "foxglove_bridge_relay", context=self.context, start_parameter_services=False
        )
        self.max_rate = float(p["max_rate"])
        self.client_pubs: dict[tuple[int, int], Any] = {}
        # what a client may do: the allow-lists (safe defaults: goals, and the controller's
        # and the trajectory's parameters)
        self.client_topics = set(p["client_topics"])
        self.writable = list(p["writable_parameters"])
        self.caps = set(p["capabilities"])
        self.max_client_bytes = int(p["max_client_message_bytes"])
        # a token bucket per client channel: max_client_rate a second, in bursts of a
        # second's worth (two quick clicks pass, a flood does not)
        self.client_rate = float(p["max_client_rate"])
        self._client_tokens: dict[tuple[int, int], tuple[float, float]] = {}
        self.client_dropped = 0
        self.last_clock_ns = 0
        self.relayed = 0
        # parameters: "<node>.<param>" -> (native value, ROS type); and per node its clients
        self._params: dict[str, tuple[Any, int]] = {}
        self._params_lock = threading.Lock()
        self._param_clients: dict[str, tuple[Any, Any, Any]] = {}
        self._listener = _Listener(self)
        self.server = foxglove.start_server(
            name="arm",
            host=p["host"],
            port=int(p["port"]),
            capabilities=[
                cap
                for name, cap in (
                    ("client_publish", Capability.ClientPublish),
                    ("parameters", Capability.Parameters),
                    ("time", Capability.Time),
                )
                if name in self.caps
            ],
            server_listener=self._listener,
            supported_encodings=["cdr"],
        )
        self.port = self.server.port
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
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event, 100)
        self.create_timer(float(p["discovery_period"]), self._discover, clock=wall)
        self._discover()
        self.get_logger().info(
            f"Foxglove WebSocket server on ws://{p['host']}:{self.port} "
            "(Foxglove: Open connection > Foxglove WebSocket)"
        )

    # ----------------------------------------------------------- thread hand-off
    def submit(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the executor thread within WORK_PERIOD_S (callable from any
        thread)."""
        self._work.put(fn)

    def _run_work(self) -> None:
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
            if topic in self.channels or topic in _SKIPPED_TOPICS or not types:
                continue
            if self.only and topic not in self.only:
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
        self._refresh_parameters()

    def client_subscribed(self, topic: str, delta: int) -> None:
        count = self.subscribers.get(topic, 0) + delta
        self.subscribers[topic] = max(count, 0)
        if count > 0 and topic not in self.subscriptions_ and topic in self.types:
            self.subscriptions_[topic] = self._relay_node.create_subscription(
                message_class(self.types[topic]),
                topic,
                lambda data: None,  # never called: the relay timer takes the messages
                self._qos_for(topic),
                raw=True,
            )
        elif count <= 0 and topic in self.subscriptions_:
            self._relay_node.destroy_subscription(self.subscriptions_.pop(topic))
        if self.subscriptions_ and self._relay_timer.is_canceled():
            self._relay_timer.reset()
        elif not self.subscriptions_ and not self._relay_timer.is_canceled():
            self._relay_timer.cancel()

    def _qos_for(self, topic: str) -> QoSProfile:
        """Best effort, volatile (transient local where every publisher is), depth 1 at a
        capped rate or enough for every message between two takes."""
        infos = self.get_publishers_info_by_topic(topic)
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
        )
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=1 if self.max_rate > 0.0 else EVERY_MESSAGE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if latched else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _take_relayed(self) -> None:
        """Take what the relay's readers hold (the newest message of each, at a capped
        rate) and relay it."""
        for topic, sub in self.subscriptions_.items():
            while True:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, True)
                if got is None:
                    break
                self._relay(topic, got[0])

    def _relay(self, topic: str, data: bytes) -> None:
        t = self.last_clock_ns  # no stamp (a MarkerArray) or a bad one: the latest sim time
        if self.stamped[topic]:
            try:
                t = header_stamp_ns(data, topic)
            except MessageError:
                pass
        self.channels[topic].log(data, log_time=t)
        self.relayed += 1

    def _on_clock(self, data: bytes) -> None:
        try:
            t = header_stamp_ns(data, names.CLOCK)
        except MessageError:
            return
        self.last_clock_ns = t
        self.server.broadcast_time(t)  # a client that subscribes /clock gets it relayed

    # ---------------------------------------------------------- client publish
    def client_advertised(self, key: tuple[int, int], topic: str, schema: str) -> None:
        if "client_publish" not in self.caps:
            self._status(f"{topic}: refused: this bridge is a read-only viewer (capabilities)")
            return
        if topic not in self.client_topics:
            self._status(
                f"{topic}: refused: a client may publish only on {sorted(self.client_topics)} "
                "(the bridge's client_topics)"
            )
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
        self.get_logger().info(f"client channel {topic} ({schema}) published into ROS")

    def client_unadvertised(self, key: tuple[int, int]) -> None:
        pub = self.client_pubs.pop(key, None)
        if pub is not None:
            self.destroy_publisher(pub)

    def client_message(self, key: tuple[int, int], data: bytes) -> None:
        pub = self.client_pubs.get(key)
        if pub is None:
            return  # a channel that was refused: nothing reaches ROS
        now = time.monotonic()
        if len(data) > self.max_client_bytes:
            self._drop(f"a client message of {len(data)} bytes (max_client_message_bytes)")
            return
        burst = max(1.0, self.client_rate)
        tokens, last = self._client_tokens.get(key, (burst, now))
        tokens = min(burst, tokens + (now - last) * self.client_rate)
        if tokens < 1.0:
            self._client_tokens[key] = (tokens, now)
            self._drop("client messages faster than max_client_rate")
            return
        self._client_tokens[key] = (tokens - 1.0, now)
        pub.publish(data)

    def _drop(self, what: str) -> None:
        self.client_dropped += 1
        if self.client_dropped == 1 or self.client_dropped % 100 == 0:
            self._status(f"dropped {what} ({self.client_dropped} dropped so far)")

    # -------------------------------------------------------------- parameters
    def _node_clients(self, node: str):
        clients = self._param_clients.get(node)
        if clients is None:
            clients = (
                self.create_client(ListParameters, f"/{node}/list_parameters"),
                self.create_client(GetParameters, f"/{node}/get_parameters"),
                self.create_client(SetParameters, f"/{node}/set_parameters"),
            )
            self._param_clients[node] = clients
        return clients

    def _refresh_parameters(self) -> None:
        """Ask every node (but this one) for its parameters, asynchronously."""
        for node, ns in self.get_node_names_and_namespaces():
            if node == self.get_name() or ns not in ("/", ""):
                continue
            if any(k.startswith(f"{node}.") for k in self._params):
                continue  # known; /parameter_events keeps it current
            lister, _, _ = self._node_clients(node)
            if not lister.service_is_ready():
                continue
            req = ListParameters.Request()
            lister.call_async(req).add_done_callback(
                lambda fut, node=node: self._on_list(node, fut)
            )

    def _on_list(self, node: str, fut) -> None:
        res = fut.result()
        if res is None:
            return
        names_ = list(res.result.names)
        _, getter, _ = self._node_clients(node)
        req = GetParameters.Request(names=names_)
        getter.call_async(req).add_done_callback(
            lambda f, node=node, names_=names_: self._on_get(node, names_, f)
        )

    def _on_get(self, node: str, names_: list[str], fut) -> None:
        res = fut.result()
        if res is None:
            return
        if len(res.values) != len(names_):
            # a node answers nothing when one name has no value (an unset array): ask for
            # each half on its own, one request at a time (a service queues only a few)
            if len(names_) > 1:
                half = len(names_) // 2
                self._get_in_turn(node, [names_[:half], names_[half:]])
            return
        self._store(node, names_, res.values)

    def _get_in_turn(self, node: str, batches: list[list[str]]) -> None:
        if not batches:
            return
        first, rest = batches[0], batches[1:]
        _, getter, _ = self._node_clients(node)

        def done(f) -> None:
            self._on_get(node, first, f)
            self._get_in_turn(node, rest)

        getter.call_async(GetParameters.Request(names=first)).add_done_callback(done)

    def _store(self, node: str, names_: list[str], values) -> None:
        changed = []
        with self._params_lock:
            for name, value in zip(names_, values):
                key = f"{node}.{name}"
                self._params[key] = (ros_value(value), value.type)
                changed.append(_fox_parameter(key, ros_value(value)))
        self.server.publish_parameter_values(changed)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        node = event.node.lstrip("/")
        if node == self.get_name():
            return
        changed = []
        with self._params_lock:
            for p in [*event.new_parameters, *event.changed_parameters]:
                key = f"{node}.{p.name}"
                self._params[key] = (ros_value(p.value), p.value.type)
                changed.append(_fox_parameter(key, ros_value(p.value)))
            for p in event.deleted_parameters:
                self._params.pop(f"{node}.{p.name}", None)
        if changed:
            self.server.publish_parameter_values(changed)

    def cached_parameters(self, keys: list[str]) -> list[Parameter]:
        """The known parameters (all when ``keys`` is empty), as Foxglove parameters."""
        with self._params_lock:
            items = sorted(self._params.items()) if not keys else [
                (k, self._params[k]) for k in keys if k in self._params
            ]  # fmt: skip
        return [_fox_parameter(k, v) for k, (v, _) in items]

    def set_parameters_blocking(self, parameters: list[Parameter]) -> list[Parameter]:
        """Set ``<node>.<param>`` values through the nodes' services (on the executor
        thread) and wait for the answers: the parameters with their values afterwards.
        A rejected or unknown value is reported to the clients as a status message."""
        done = threading.Event()
        answer: list[Parameter] = []

        def work() -> None:
            self._set_parameters(parameters, answer, done)

        self.submit(work)
        if not done.wait(SERVICE_TIMEOUT_S + 1.0):
            self.server.publish_status(
                "set parameters: no answer from the node(s) in time", StatusLevel.Error
            )
        return answer or self.cached_parameters([p.name for p in parameters])

    def _set_parameters(self, parameters, answer: list, done: threading.Event) -> None:
        by_node: dict[str, list[RosParameter]] = {}
        for p in parameters:
            node, _, name = p.name.partition(".")
            if "parameters" not in self.caps or not any(
                fnmatch.fnmatchcase(p.name, w) for w in self.writable
            ):
                self._status(
                    f"{p.name}: read-only here (the bridge's writable_parameters: {self.writable})"
                )
                continue
            with self._params_lock:
                known = self._params.get(p.name)
            if not name or known is None:
                self._status(f"{p.name}: no such parameter (expected <node>.<param>)")
                continue
            try:
                value = to_ros_value(p.get_value(), known[1])
            except ValueError as exc:
                self._status(f"{p.name}: {exc}")
                continue
            by_node.setdefault(node, []).append(RosParameter(name=name, value=value))
        pending = set(by_node)

        def finish() -> None:  # every node has answered (or was not there)
            answer.extend(self.cached_parameters([p.name for p in parameters]))
            done.set()

        def finished(node: str, fut) -> None:
            res = fut.result()
            if res is not None:
                for ros, r in zip(by_node[node], res.results):
                    key = f"{node}.{ros.name}"
                    if not r.successful:
                        self._status(f"{key}: rejected by {node}: {r.reason}")
                    else:
                        with self._params_lock:
                            self._params[key] = (ros_value(ros.value), ros.value.type)
            pending.discard(node)
            if not pending:
                finish()

        for node, params in by_node.items():
            _, _, setter = self._node_clients(node)
            if not setter.service_is_ready():
                self._status(f"{node}: its set_parameters service is not there")
                pending.discard(node)
                continue
            setter.call_async(SetParameters.Request(parameters=params)).add_done_callback(
                lambda fut, node=node: finished(node, fut)
            )
        if not pending:  # nothing was sent: the answers above are all there is
            finish()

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
