"""The Foxglove SDK's callbacks for the bridge (:mod:`arm_sim.foxglove_bridge`): the SDK
calls them on its own threads, and each hands its work to the bridge's executor thread
(only that thread touches rclpy)."""

from __future__ import annotations

import foxglove
from foxglove import Parameter

__all__ = ["BridgeListener"]


class BridgeListener(foxglove.ServerListener):
    """The SDK's callbacks: each hands its work to the bridge's executor thread."""

    def __init__(self, bridge) -> None:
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
        return self.bridge.parameters.cached(param_names)

    def on_set_parameters(self, client, parameters, request_id=None) -> list[Parameter]:
        return self.bridge.parameters.set_blocking(parameters)
