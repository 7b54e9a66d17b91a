"""Broker URIs and the MQTT endpoint every VDA 5050 process uses.

paho-mqtt runs its network loop in its own thread (ARCHITECTURE rule 4: network clients at
the edges run in workers). Received messages go into a bounded inbox the step-driven loop
drains with poll(); publish() only hands a message to paho's outgoing queue. Neither ever
waits for the network, so a slow or lost broker cannot stall the control loop.
"""

from __future__ import annotations

import json
import queue
import socket
import threading
import time
from dataclasses import dataclass
from typing import Any

import paho.mqtt.client as mqtt

from .messages import BrokerUnreachable, VdaError

DEFAULT_PORT = 1883
KEEPALIVE_S = 15          # the standard's connection heartbeat interval
OUTBOX_SIZE = 1000


@dataclass(frozen=True)
class BrokerUri:
    uri: str
    host: str
    port: int

    def __str__(self) -> str:
        return self.uri


def parse_broker_uri(uri: str) -> BrokerUri:
    """mqtt://HOST[:PORT] (default port 1883). VdaError names the URI and the problem."""
    if not isinstance(uri, str) or "://" not in uri:
        raise VdaError(f"{uri!r}: not a broker URI, expected mqtt://HOST:PORT")
    scheme, rest = uri.split("://", 1)
    if scheme.lower() != "mqtt":
        raise VdaError(f"{uri}: unsupported broker scheme {scheme!r}, expected mqtt://HOST:PORT")
    rest = rest.rstrip("/")
    if "/" in rest or "?" in rest or "@" in rest:
        raise VdaError(f"{uri}: expected mqtt://HOST:PORT with nothing after the port")
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = rest, str(DEFAULT_PORT)
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not host:
        raise VdaError(f"{uri}: missing broker host")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise VdaError(f"{uri}: broker port {port!r} is not a number in 1..65535")
    return BrokerUri(uri, host, int(port))


class MqttEndpoint:
    """One MQTT client: subscriptions, an optional last will, a bounded inbox.

    Reconnects by itself after a broker outage and re-subscribes; `connects` counts the
    successful connections so the owner can re-announce itself (connection ONLINE) after one.
    """

    def __init__(self, broker: BrokerUri, client_id: str, subscriptions: list[str] = (),
                 will: tuple[str, dict[str, Any], bool] | None = None,
                 inbox_size: int = 2000) -> None:
        self.broker = broker
        self.client_id = client_id
        self.subscriptions = list(subscriptions)
        self.connects = 0
        self.dropped = 0             # inbox overflows (oldest message given up)
        self.received = 0
        self.published = 0
        self._inbox: queue.Queue[tuple[str, bytes, bool]] = queue.Queue(maxsize=inbox_size)
        self._connected = threading.Event()
        self._client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id,
                                   protocol=mqtt.MQTTv311, clean_session=True)
        self._client.reconnect_delay_set(min_delay=1, max_delay=2)
        # Bounded outgoing queue too: a stalled broker costs old messages, never memory.
        self._client.max_queued_messages_set(OUTBOX_SIZE)
        if will is not None:
            w_topic, w_doc, w_retain = will
            self._client.will_set(w_topic, json.dumps(w_doc), qos=1, retain=w_retain)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_message = self._on_message

    # ------------------------------------------------------------------ lifecycle
    def start(self, timeout: float = 5.0) -> None:
        """Connect and start the network thread; BrokerUnreachable at once when the connection
        is refused (nothing listens there) or cannot be made, and after `timeout` seconds in all
        when a broker takes the connection but does not answer."""
        deadline = time.monotonic() + timeout
        # The TCP connection is made here rather than in paho's thread, which would retry a
        # refused one quietly until the timeout; later outages are still its to reconnect.
        self._client.connect_timeout = timeout
        try:
            self._client.connect(self.broker.host, self.broker.port, keepalive=KEEPALIVE_S)
        except ConnectionRefusedError:
            raise BrokerUnreachable(f"{self.broker}: connection refused (no MQTT broker listens on "
                                    f"{self.broker.host}:{self.broker.port})") from None
        except (TimeoutError, socket.timeout):
            raise BrokerUnreachable(f"{self.broker}: no MQTT broker answered within {timeout:g} s") from None
        except (OSError, ValueError) as exc:
            raise BrokerUnreachable(f"{self.broker}: cannot connect: {exc}") from None
        self._client.loop_start()
        if not self._connected.wait(max(0.0, deadline - time.monotonic())):
            self._client.loop_stop()
            self._client.disconnect()
            raise BrokerUnreachable(f"{self.broker}: no MQTT broker answered within {timeout:g} s")

    def close(self, final: tuple[str, dict[str, Any], bool] | None = None) -> None:
        """Publish `final` (e.g. connection OFFLINE) if connected, then disconnect cleanly
        (a clean disconnect does not fire the last will)."""
        if final is not None and self.connected:
            info = self.publish(*final[:2], qos=1, retain=final[2])
            try:
                info.wait_for_publish(2.0)
            except (RuntimeError, ValueError):
                pass
        self._client.disconnect()
        self._client.loop_stop()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    # ------------------------------------------------------------------ traffic
    def publish(self, topic: str, doc: dict[str, Any] | bytes, qos: int = 0,
                retain: bool = False) -> mqtt.MQTTMessageInfo:
        payload = doc if isinstance(doc, bytes) else json.dumps(doc, separators=(",", ":"))
        self.published += 1
        return self._client.publish(topic, payload, qos=qos, retain=retain)

    def poll(self, limit: int = 1000) -> list[tuple[str, bytes, bool]]:
        """The messages received since the last poll: (topic, payload, retained)."""
        out = []
        while len(out) < limit:
            try:
                out.append(self._inbox.get_nowait())
            except queue.Empty:
                break
        return out

    # ------------------------------------------------------------------ paho callbacks
    def _on_connect(self, client, _userdata, _flags, reason_code, _properties) -> None:
        if reason_code.is_failure:
            return
        for sub in self.subscriptions:
            client.subscribe(sub, qos=0)
        self.connects += 1
        self._connected.set()

    def _on_disconnect(self, _client, _userdata, _flags, _reason_code, _properties) -> None:
        self._connected.clear()

    def _on_message(self, _client, _userdata, msg) -> None:
        self.received += 1
        item = (msg.topic, bytes(msg.payload), bool(msg.retain))
        try:
            self._inbox.put_nowait(item)
        except queue.Full:
            try:
                self._inbox.get_nowait()
            except queue.Empty:
                pass
            self.dropped += 1
            self._inbox.put_nowait(item)
