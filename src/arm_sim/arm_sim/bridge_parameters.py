"""The bridge's parameter proxy: every node's ROS parameters as Foxglove's ``<node>.<param>``.

They are read through the nodes' parameter services and kept current from
``/parameter_events``; a set goes through the node's ``set_parameters`` service (if the
client policy allows it), and a value the node rejects comes back as a status message with
the node's reason.  Everything but :meth:`ParameterProxy.cached` and
:meth:`ParameterProxy.set_blocking` (the SDK's threads) runs on the executor thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from foxglove import Parameter, StatusLevel
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.node import Node

from arm_sim.bridge_policy import ClientPolicy
from arm_sim.bridge_values import fox_parameter, ros_value, to_ros_value

__all__ = ["SERVICE_TIMEOUT_S", "ParameterProxy"]

# how long a set waits for the node's answer: a node in a loaded real-time process can take
# seconds to serve its parameter service (10-34 s measured for the composed controller with
# a recorder, on a 2-vCPU VM on a slow day); the client hears the outcome either way
SERVICE_TIMEOUT_S = 45.0


class ParameterProxy:
    """The parameters of the graph's nodes (but ``node``), cached for Foxglove.  ``server``
    is the Foxglove server (set once it runs), ``status`` reports a problem to the
    clients, ``submit`` runs work on the executor thread."""

    def __init__(
        self,
        node: Node,
        policy: ClientPolicy,
        status: Callable[[str], None],
        submit: Callable[[Callable[[], None]], None],
    ) -> None:
        self.node, self.policy, self.status, self.submit = node, policy, status, submit
        self.server: Any = None
        # "<node>.<param>" -> (native value, ROS type); and per node its clients
        self._params: dict[str, tuple[Any, int]] = {}
        self._params_lock = threading.Lock()
        self._param_clients: dict[str, tuple[Any, Any, Any]] = {}

    def _node_clients(self, node: str):
        clients = self._param_clients.get(node)
        if clients is None:
            clients = (
                self.node.create_client(ListParameters, f"/{node}/list_parameters"),
                self.node.create_client(GetParameters, f"/{node}/get_parameters"),
                self.node.create_client(SetParameters, f"/{node}/set_parameters"),
            )
            self._param_clients[node] = clients
        return clients

    def refresh(self) -> None:
        """Ask every node (but this one) for its parameters, asynchronously."""
        for name, ns in self.node.get_node_names_and_namespaces():
            full = f"{ns.rstrip('/')}/{name}"
            node = full.lstrip("/")  # simulator, or left/simulator in a namespace
            if full == self.node.get_fully_qualified_name() or not self.policy.shows(full):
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
                changed.append(fox_parameter(key, ros_value(value)))
        self.server.publish_parameter_values(changed)

    def on_parameter_event(self, event: ParameterEvent) -> None:
        node = event.node.lstrip("/")
        if event.node == self.node.get_fully_qualified_name() or not self.policy.shows(event.node):
            return
        changed = []
        with self._params_lock:
            for p in [*event.new_parameters, *event.changed_parameters]:
                key = f"{node}.{p.name}"
                self._params[key] = (ros_value(p.value), p.value.type)
                changed.append(fox_parameter(key, ros_value(p.value)))
            for p in event.deleted_parameters:
                self._params.pop(f"{node}.{p.name}", None)
        if changed:
            self.server.publish_parameter_values(changed)

    def cached(self, keys: list[str]) -> list[Parameter]:
        """The known parameters (all when ``keys`` is empty), as Foxglove parameters."""
        with self._params_lock:
            items = sorted(self._params.items()) if not keys else [
                (k, self._params[k]) for k in keys if k in self._params
            ]  # fmt: skip
        return [fox_parameter(k, v) for k, (v, _) in items]

    def set_blocking(self, parameters: list[Parameter]) -> list[Parameter]:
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
        return answer or self.cached([p.name for p in parameters])

    def _set_parameters(self, parameters, answer: list, done: threading.Event) -> None:
        by_node: dict[str, list[RosParameter]] = {}
        for p in parameters:
            node, _, name = p.name.partition(".")
            refusal = self.policy.parameter_refusal(p.name)
            if refusal:
                self.status(refusal)
                continue
            with self._params_lock:
                known = self._params.get(p.name)
            if not name or known is None:
                self.status(f"{p.name}: no such parameter (expected <node>.<param>)")
                continue
            try:
                value = to_ros_value(p.get_value(), known[1])
            except ValueError as exc:
                self.status(f"{p.name}: {exc}")
                continue
            by_node.setdefault(node, []).append(RosParameter(name=name, value=value))
        pending = set(by_node)

        def finish() -> None:  # every node has answered (or was not there)
            answer.extend(self.cached([p.name for p in parameters]))
            done.set()

        def finished(node: str, fut) -> None:
            res = fut.result()
            if res is not None:
                for ros, r in zip(by_node[node], res.results):
                    key = f"{node}.{ros.name}"
                    if not r.successful:
                        self.status(f"{key}: rejected by {node}: {r.reason}")
                    else:
                        with self._params_lock:
                            self._params[key] = (ros_value(ros.value), ros.value.type)
            pending.discard(node)
            if not pending:
                finish()

        for node, params in by_node.items():
            _, _, setter = self._node_clients(node)
            if not setter.service_is_ready():
                self.status(f"{node}: its set_parameters service is not there")
                pending.discard(node)
                continue
            setter.call_async(SetParameters.Request(parameters=params)).add_done_callback(
                lambda fut, node=node: finished(node, fut)
            )
        if not pending:  # nothing was sent: the answers above are all there is
            finish()
