"""A small Foxglove WebSocket client for the tests, speaking the protocol the Foxglove
app speaks (subprotocol ``foxglove.sdk.v1``): channels, subscriptions, binary message
and time frames, parameters, status messages and client publishing."""

from __future__ import annotations

import json
import struct
import time
from typing import Any

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME, FETCH_ASSET_RESPONSE = 0x01, 0x02, 0x04  # server -> client binary opcodes
CLIENT_MESSAGE_DATA = 0x01  # client -> server binary opcode


class FoxgloveClient:
    def __init__(self, url: str, timeout: float = 60.0) -> None:
        # no pings of its own, as a browser's WebSocket (the Foxglove app): a client whose
        # test stops reading for a while would otherwise time out on its own unread pong
        self.ws = connect(
            url, subprotocols=[SUBPROTOCOL], open_timeout=timeout, ping_interval=None, legacy=True
        )
        self.timeout = timeout
        self.server_info: dict[str, Any] | None = None
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> channel
        self.messages: list[tuple[int, int, bytes]] = []  # (subscription, log time, payload)
        self.times: list[int] = []
        self.statuses: list[dict[str, Any]] = []
        self.parameters: dict[str, Any] = {}
        self.parameter_replies: dict[str, list[dict[str, Any]]] = {}
        self.assets: dict[int, tuple[int, str, bytes]] = {}  # request: (status, error, data)
        self._next_id = 1

    def close(self) -> None:
        self.ws.close()

    def pump(self, seconds: float) -> None:
        """Take what the server sends for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                frame = self.ws.recv(timeout=max(0.0, end - time.monotonic()))
            except TimeoutError:
                return
            self._take(frame)

    def drain(self) -> None:
        """Take what has arrived already, without waiting."""
        while True:
            try:
                frame = self.ws.recv(timeout=0)
            except TimeoutError:
                return
            self._take(frame)

    def wait_for(self, pred, timeout: float | None = None) -> bool:
        end = time.monotonic() + (self.timeout if timeout is None else timeout)
        while time.monotonic() < end:
            if pred():
                return True
            self.pump(0.05)
        return pred()

    def _take(self, frame) -> None:
        if isinstance(frame, bytes):
            op = frame[0]
            if op == MESSAGE_DATA:
                sub, t = struct.unpack_from("<IQ", frame, 1)
                self.messages.append((sub, t, frame[13:]))
            elif op == TIME:
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])
            elif op == FETCH_ASSET_RESPONSE:
                request, status, n = struct.unpack_from("<IBI", frame, 1)
                error = frame[10 : 10 + n].decode()
                self.assets[request] = (status, error, frame[10 + n :])
            return
        msg = json.loads(frame)
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["topic"]] = ch
        elif op == "unadvertise":
            gone = set(msg["channelIds"])
            self.channels = {k: v for k, v in self.channels.items() if v["id"] not in gone}
        elif op == "status":
            self.statuses.append(msg)
        elif op == "parameterValues":
            for p in msg["parameters"]:
                self.parameters[p["name"]] = p.get("value")
            if msg.get("id"):
                self.parameter_replies[msg["id"]] = msg["parameters"]

    def _id(self) -> int:
        self._next_id += 1
        return self._next_id

    def fetch_asset(self, uri: str) -> tuple[int, str, bytes] | None:
        """Fetch ``uri`` (the URDF layer's request): ``(status, error, data)``, status 0
        for success; None if no answer came."""
        request = self._id()
        self.ws.send(json.dumps({"op": "fetchAsset", "uri": uri, "requestId": request}))
        self.wait_for(lambda: request in self.assets)
        return self.assets.get(request)

    def subscribe(self, topic: str) -> int:
        sub = self._id()
        channel = self.channels[topic]["id"]
        self.ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": channel}]})
        )
        return sub

    def unsubscribe(self, sub: int) -> None:
        self.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [sub]}))

    def get_parameters(self, names: list[str]) -> list[dict[str, Any]] | None:
        rid = f"get{self._id()}"
        self.ws.send(json.dumps({"op": "getParameters", "parameterNames": names, "id": rid}))
        self.wait_for(lambda: rid in self.parameter_replies)
        return self.parameter_replies.get(rid)

    def set_parameters(self, values: dict[str, Any]) -> list[dict[str, Any]] | None:
        rid = f"set{self._id()}"
        params = [{"name": k, "value": v} for k, v in values.items()]
        self.ws.send(json.dumps({"op": "setParameters", "parameters": params, "id": rid}))
        self.wait_for(lambda: rid in self.parameter_replies)
        return self.parameter_replies.get(rid)

    def advertise(self, topic: str, schema_name: str) -> int:
        cid = self._id()
        self.ws.send(
            json.dumps(
                {
                    "op": "advertise",
                    "channels": [
                        {"id": cid, "topic": topic, "encoding": "cdr", "schemaName": schema_name}
                    ],
                }
            )
        )
        return cid

    def publish(self, channel_id: int, payload: bytes) -> None:
        self.ws.send(struct.pack("<BI", CLIENT_MESSAGE_DATA, channel_id) + payload)
