"""The master side of one VDA 5050 vehicle: orders out, state in, and lost messages handled.

VDA 5050 sends orders and state with QoS 0, so either can be lost. This edge

* releases a route node by node: `drive(nodes, released)` sends an order whose first
  `released` nodes are the base and the rest the horizon; `release(n)` sends an order
  update (same orderId, next orderUpdateId) that stitches at the last base node;
* re-sends an order or update the vehicle's state has not acknowledged (orderId and
  orderUpdateId) within `resend_s`. A re-send is the same message: the vehicle ignores an
  orderId/orderUpdateId it already has, so a re-send can never make it drive twice;
* notices missing state: headerId gaps count lost state messages, and no state for
  `state_timeout_s` marks the vehicle stale (not `ready`) and asks for one with a
  stateRequest until a state arrives;
* reads the retained connection topic: CONNECTIONBROKEN or OFFLINE marks it not ready.

Step-driven like everything in the control loop: `step(now)` with messages from poll().
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from typing import Any, Callable

from .messages import Headers, topic

RESEND_S = 1.0
STATE_TIMEOUT_S = 3.0        # three state periods of the bridge


@dataclass(frozen=True)
class Waypoint:
    """One node of a route, in mm and rad, with the VDA actions to run there."""

    node_id: str
    x_mm: float
    y_mm: float
    theta: float | None = None
    actions: tuple[dict[str, Any], ...] = ()


@dataclass
class _Sent:
    doc: dict[str, Any]
    at: float
    resends: int = 0


@dataclass
class VehicleEdge:
    """The master's view of one vehicle. See the module doc."""

    publish: Callable[[str, dict, int, bool], Any]     # (topic, doc, qos, retain)
    manufacturer: str
    serial: str
    map_id: str
    resend_s: float = RESEND_S
    state_timeout_s: float = STATE_TIMEOUT_S
    wall: Callable[[], float] = field(default=lambda: 0.0)

    def __post_init__(self) -> None:
        self.headers = Headers(self.manufacturer, self.serial)
        self.state: dict[str, Any] | None = None
        self.state_at: float | None = None
        self.connection = "UNKNOWN"
        self.factsheet: dict[str, Any] | None = None
        self.route: list[Waypoint] = []
        self.order_id = ""
        self.update_id = 0
        self.released = 0
        self._sent: _Sent | None = None
        self._order_seq = itertools.count(1)
        self._action_seq = itertools.count(1)
        self._last_request_at = -1e9
        self._last_header: int | None = None
        self.now = 0.0
        self.counts = {"orders": 0, "resends": 0, "states": 0, "states_lost": 0,
                       "state_requests": 0, "stale_episodes": 0}
        self._stale = False

    # ------------------------------------------------------------------ topics
    def subscriptions(self) -> list[str]:
        return [topic(self.manufacturer, self.serial, s)
                for s in ("state", "connection", "factsheet")]

    def _out(self, subtopic: str, body: dict[str, Any]) -> dict[str, Any]:
        doc = {**self.headers.make(subtopic, self.wall()), **body}
        self.publish(topic(self.manufacturer, self.serial, subtopic), doc, 0, False)
        return doc

    def on_message(self, topic_name: str, payload: bytes) -> None:
        parts = topic_name.split("/")
        if len(parts) != 5 or parts[3] != self.serial or parts[2] != self.manufacturer:
            return
        try:
            doc = json.loads(payload) if payload else {}
        except ValueError:
            return
        sub = parts[4]
        if sub == "state":
            header = doc.get("headerId")
            if isinstance(header, int):
                if self._last_header is not None and header > self._last_header + 1:
                    self.counts["states_lost"] += header - self._last_header - 1
                self._last_header = header
            self.state, self.state_at = doc, self.now
            self.counts["states"] += 1
        elif sub == "connection":
            self.connection = str(doc.get("connectionState", "UNKNOWN"))
            if self.connection != "ONLINE":
                self._last_header = None     # a restarted vehicle counts headerIds anew
        elif sub == "factsheet":
            self.factsheet = doc

    # ------------------------------------------------------------------ commands
    def drive(self, route: list[Waypoint], released: int) -> str:
        """A new order along `route` (the first node is where the vehicle stands) with its
        first `released` nodes as the base. Returns the orderId."""
        if not route or not 1 <= released <= len(route):
            raise ValueError(f"{self.serial}: a route of {len(route)} nodes cannot release "
                             f"{released}")
        self.route = list(route)
        self.order_id = f"{self.serial}-{next(self._order_seq)}"
        self.update_id = 0
        self.released = released
        self._send_order(self._order_doc(0))
        return self.order_id

    def release(self, released: int) -> None:
        """Release the route up to node index released-1 (an order update)."""
        released = min(released, len(self.route))
        if released <= self.released:
            return
        stitch = self.released - 1
        self.update_id += 1
        self.released = released
        self._send_order(self._order_doc(stitch))

    def instant(self, kind: str, **params: Any) -> str:
        action_id = f"{kind}-{next(self._action_seq)}"
        self._out("instantActions", {"actions": [
            {"actionId": action_id, "actionType": kind, "blockingType": "NONE",
             **({"actionParameters": [{"key": k, "value": v} for k, v in params.items()]}
                if params else {})}]})
        return action_id

    def _order_doc(self, first: int) -> dict[str, Any]:
        nodes, edges = [], []
        for i in range(first, len(self.route)):
            w = self.route[i]
            released = i < self.released
            pos: dict[str, Any] = {"x": w.x_mm / 1000.0, "y": w.y_mm / 1000.0,
                                   "mapId": self.map_id}
            if w.theta is not None:
                pos["theta"] = w.theta
            nodes.append({"nodeId": w.node_id, "sequenceId": 2 * i, "released": released,
                          "nodePosition": pos, "actions": list(w.actions)})
            if i > first:
                prev = self.route[i - 1]
                edges.append({"edgeId": f"{prev.node_id}->{w.node_id}", "sequenceId": 2 * i - 1,
                              "released": released, "startNodeId": prev.node_id,
                              "endNodeId": w.node_id, "actions": []})
        return {"orderId": self.order_id, "orderUpdateId": self.update_id,
                "nodes": nodes, "edges": edges}

    def _send_order(self, body: dict[str, Any]) -> None:
        self.counts["orders"] += 1
        self._sent = _Sent(self._out("order", body), self.now)

    # ------------------------------------------------------------------ stepping
    def step(self, now: float, inbox: list[tuple[str, bytes, bool]] = ()) -> None:
        self.now = now
        for t, payload, _retained in inbox:
            self.on_message(t, payload)
        if self.acknowledged:
            self._sent = None
        elif self._sent is not None and now - self._sent.at >= self.resend_s and self.online:
            # The same message again (same headerId too: it is a re-send, not a new order).
            self._sent.at, self._sent.resends = now, self._sent.resends + 1
            self.counts["resends"] += 1
            self.publish(topic(self.manufacturer, self.serial, "order"), self._sent.doc, 0, False)
        stale = self.online and (self.state_at is None
                                 or now - self.state_at > self.state_timeout_s)
        if stale and not self._stale and self.state_at is not None:
            # An episode is state that stopped coming; a vehicle online that has not sent
            # its first state yet (the retained connection arrives first) is not one.
            self.counts["stale_episodes"] += 1
        self._stale = stale
        if stale and now - self._last_request_at >= self.state_timeout_s:
            self._last_request_at = now
            self.counts["state_requests"] += 1
            self.instant("stateRequest")

    # ------------------------------------------------------------------ queries
    @property
    def online(self) -> bool:
        return self.connection == "ONLINE"

    @property
    def ready(self) -> bool:
        """Connected and its state is fresh: safe to count on what it reports."""
        return self.online and not self._stale and self.state is not None

    @property
    def acknowledged(self) -> bool:
        """The vehicle's state shows the last order or update we sent."""
        s = self.state
        return (self._sent is None or
                (s is not None and s.get("orderId") == self.order_id
                 and int(s.get("orderUpdateId", -1)) >= self.update_id))

    @property
    def reached(self) -> int:
        """Index in the route of the last node the vehicle reached (-1: none yet)."""
        s = self.state
        if s is None or s.get("orderId") != self.order_id:
            return -1
        return int(s.get("lastNodeSequenceId", -2)) // 2

    def action_status(self, action_id: str) -> str | None:
        for a in (self.state or {}).get("actionStates", []):
            if a.get("actionId") == action_id:
                return a.get("actionStatus")
        return None

    @property
    def pose(self) -> tuple[float, float, float] | None:
        p = (self.state or {}).get("agvPosition")
        if not p or not p.get("positionInitialized"):
            return None
        return (p["x"] * 1000.0, p["y"] * 1000.0, p["theta"])

    @property
    def errors(self) -> list[dict[str, Any]]:
        return list((self.state or {}).get("errors", []))
