"""One AGV the run drives through VDA 5050 (a `vda5050://SERIAL@HOST:PORT` plant-file URI).

A direct AGV (agv_runtime.AgvRuntime) gets wheel speeds from the executor's pose
controller every tick; a VDA 5050 vehicle drives itself between nodes (its bridge runs the
closed-loop moves and the firmware docking), so the executor talks to it a leg at a time:

    start_leg(nodes, released)   an order: the route's first `released` nodes are its base
    release(n)                   an order update releasing nodes up to index n-1
    node_reached                 the last node index the vehicle reports having reached
    leg_done                     it reached the last node and stands still
    dock(station, attempt)       an order to the approach node with finePositioning
    dock_status(action_id)       WAITING … FINISHED | FAILED

The executor's gating stays the same: a leg's base ends before the first waypoint whose
dependencies are not met, and grows as they are (the plan's dependency graph). While the
vehicle is offline (CONNECTIONBROKEN: its bridge died) or its state is stale, `ready` is
False: the executor gives it nothing new and the others are held by their dependencies on
it; when the bridge is back it takes the next order from where it stands.

The parts the executor reads of every AGV (name, pose, battery, link state, halt, STOP)
are here with the same names as on AgvRuntime.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from ..model.pose import Pose
from ..vda5050.master import VehicleEdge, Waypoint

DRIVING_SPEED = 100.0          # what `limiter` reports while the vehicle drives (mm/s)
STRAIGHT_MM = 10.0             # a planned curve closer than this to a straight edge is driven straight


@dataclass
class _Limiter:
    """Stands in for the wheel limiter the executor reads to see who is moving."""

    left: float = 0.0
    right: float = 0.0

    def reset(self) -> None:
        pass


class _Estimate:
    """The vehicle estimates its own pose (odometry and camera fixes in its bridge)."""

    def __init__(self, agv: "VdaAgv") -> None:
        self._agv = agv

    def stale(self, now: float) -> bool:
        return not self._agv.ready

    def on_camera(self, t_capture: float, pose: Pose) -> None:
        pass


@dataclass
class _LinkView:
    """What the executor reads of a direct AGV's client, for a vehicle behind a broker."""

    agv: "VdaAgv"
    dead: bool = False                 # never: a vehicle offline is held, not given up
    link_timeout: float = 1e9
    error: str | None = None

    @property
    def connected(self) -> bool:
        return self.agv.edge.online


@dataclass
class VdaAgv:
    name: str
    robot_id: int
    model: str
    edge: VehicleEdge
    poll: Callable[[], list]                     # this vehicle's messages from the endpoint
    on_command: Callable[[str, str, dict], None] | None = None
    node_level: bool = field(default=True, init=False)

    def __post_init__(self) -> None:
        self.client = _LinkView(self)
        self.limiter = _Limiter()
        self.est = _Estimate(self)
        self.docked_at: str | None = None
        self.dead_since: float | None = None
        self.events: list = []
        self.battery: list[tuple[float, float]] = []
        self.telemetry_count = 0
        self.leg_nodes = 0
        self._nodes: list[Waypoint] = []
        self._released = 0
        self._offset = 0             # original index of the current order's first node
        self._max_reached = -1
        self._taken = False          # the vehicle's state has shown the current order
        self._leg_seq = 0
        self._dock_action: str | None = None

    # -- inputs ---------------------------------------------------------------------------
    def ingest(self, now: float) -> list:
        before = self.edge.counts["states"]
        self.edge.step(now, self.poll())
        self.telemetry_count += self.edge.counts["states"] - before
        if self.edge.state is not None and self.edge.state.get("orderId") == self.edge.order_id:
            self._taken = True
        if self.edge.reached >= 0:
            self._max_reached = max(self._max_reached, self._offset + self.edge.reached)
        driving = bool((self.edge.state or {}).get("driving"))
        self.limiter.left = self.limiter.right = DRIVING_SPEED if driving else 0.0
        pct = self.battery_pct
        if pct is not None and (not self.battery or now - self.battery[-1][0] >= 1.0):
            self.battery.append((now, pct))
        return []

    def service(self, now: float) -> None:
        pass

    @property
    def ready(self) -> bool:
        return self.edge.ready and self.edge.pose is not None

    def link_ok(self, now: float) -> bool:
        return self.ready

    @property
    def battery_pct(self) -> float | None:
        b = (self.edge.state or {}).get("batteryState") or {}
        charge = b.get("batteryCharge")
        return float(charge) if isinstance(charge, (int, float)) else None

    @property
    def fw_state(self) -> str:
        s = self.edge.state or {}
        return "DRIVING" if s.get("driving") else str(s.get("operatingMode", "?"))

    def pose(self, now: float) -> Pose | None:
        return self.edge.pose

    # -- what the executor asks of every AGV ------------------------------------------------
    def halt(self, now: float) -> None:
        """Nothing further is released; the base already sent is the vehicle's to drive
        (VDA 5050: the base is a commitment, only the horizon may change)."""

    @property
    def wheels_idle(self) -> bool:
        return not (self.edge.state or {}).get("driving")

    stop_delivered = wheels_idle

    def drive_dropped(self, now: float) -> bool:
        return False

    def command(self, name: str, **kw: Any) -> None:
        """STOP (the end of a run) cancels the order; nothing else is sent this way."""
        if name != "STOP":
            raise ValueError(f"{self.name}: a VDA 5050 vehicle takes orders, not {name}")
        if self.edge.online:
            self.edge.instant("cancelOrder")
        self._journal("cancelOrder", {})

    def _journal(self, what: str, fields: dict) -> None:
        if self.on_command is not None:
            self.on_command(self.name, what, fields)

    # -- legs -------------------------------------------------------------------------------
    def start_leg(self, nodes: list[Waypoint], released: int) -> None:
        if (self.edge.state or {}).get("nodeStates"):
            self.edge.instant("cancelOrder")      # an order given up (see resume_leg)
        self.leg_nodes = len(nodes)
        self._nodes, self._offset, self._max_reached = list(nodes), 0, -1
        self._taken = False
        self._dock_action = None
        self._released = max(1, min(released, len(nodes)))
        order = self.edge.drive(nodes, self._released)
        self._journal("ORDER", {"order": order, "nodes": len(nodes), "released": self._released})

    def release(self, released: int) -> None:
        released = min(released, len(self._nodes))
        if released <= self._released:
            return
        self._released = released
        self.edge.release(released - self._offset)
        self._journal("ORDER_UPDATE", {"order": self.edge.order_id, "update": self.edge.update_id,
                                       "released": released})

    @property
    def order_lost(self) -> bool:
        """The vehicle had taken our order, and is back (its bridge restarted) knowing
        nothing of it."""
        s = self.edge.state
        return (self._taken and self.ready and s is not None
                and s.get("orderId") != self.edge.order_id and not s.get("driving"))

    def resume_leg(self) -> None:
        """Send the rest of the leg again from where the vehicle stands, with what was
        released still released (node indices keep their meaning for the executor)."""
        pose = self.edge.pose
        r = self._max_reached
        rest = self._nodes[r + 1:]
        if pose is None or not rest:
            return
        if (self.edge.state or {}).get("nodeStates"):
            # It still holds the old order (given up, not idle): a new orderId is taken only
            # by an idle vehicle, so the old one is cancelled first (same connection, so the
            # broker delivers the cancel before the order).
            self.edge.instant("cancelOrder")
        here = Waypoint(f"{self._nodes[0].node_id}-resume{self._leg_seq}", pose[0], pose[1])
        self._leg_seq += 1
        self._offset = r
        self._taken = False
        self.edge.drive([here] + rest, max(1, self._released - r))
        self._journal("ORDER", {"order": self.edge.order_id, "resumed_after_node": r,
                                "released": self._released})

    @property
    def gave_up(self) -> str | None:
        """The vehicle's FATAL error on the current order (it drives no further), if any."""
        if not self._taken:
            return None                  # its state does not show our order yet
        for e in self.edge.errors:
            if e.get("errorLevel") == "FATAL":
                return str(e.get("errorDescription") or e.get("errorType"))
        return None

    @property
    def node_reached(self) -> int:
        return self._max_reached

    @property
    def leg_done(self) -> bool:
        s = self.edge.state or {}
        return (self.edge.acknowledged and self._max_reached >= self.leg_nodes - 1
                and not s.get("driving") and not s.get("nodeStates"))

    def dock(self, station: str, approach: Pose, attempt: int) -> str:
        pose = self.edge.pose or approach
        self._leg_seq += 1
        action = f"dock-{station}-{self._leg_seq}"
        nodes = [Waypoint(f"{station}-here{self._leg_seq}", pose[0], pose[1]),
                 Waypoint(station, approach[0], approach[1], approach[2], (
                     {"actionId": action, "actionType": "finePositioning", "blockingType": "HARD",
                      "actionParameters": [{"key": "stationName", "value": station}]},))]
        self.start_leg(nodes, len(nodes))
        self._dock_action = action
        return action

    def dock_status(self) -> str | None:
        return None if self._dock_action is None else self.edge.action_status(self._dock_action)


def leg_nodes(name: str, path, waypoint_t: list[float], fixed: set[int] = frozenset(),
              merge_mm: float = 5.0) -> tuple[list[Waypoint], list[int]]:
    """A planned leg as VDA 5050 nodes: one node per planned waypoint (those standing on
    the same spot, the plan's waits, are one node; straight runs are one edge, except at
    the `fixed` waypoints: where this leg may have to hold, and what the others wait for
    it to reach), ending where the plan ends (a station's lane mouth, see departure.py)
    with its heading. Returns the nodes and, for each planned waypoint, its node."""
    nodes: list[Waypoint] = []
    node_of: list[int] = []
    for tau in waypoint_t:
        x, y, _ = path.sample(path.t0 + tau).pose
        if not nodes or math.hypot(x - nodes[-1].x_mm, y - nodes[-1].y_mm) >= merge_mm:
            nodes.append(Waypoint(f"{name}-n{len(nodes)}", x, y))
        node_of.append(len(nodes) - 1)
    nodes, node_of = _straighten(nodes, node_of, STRAIGHT_MM, {node_of[k] for k in fixed
                                                              if k < len(node_of)})
    ex, ey, eth = path.end
    if len(nodes) == 1:
        nodes.append(Waypoint(f"{name}-end", ex, ey, eth))
    else:
        nodes[-1] = Waypoint(nodes[-1].node_id, ex, ey, eth)
    node_of[-1] = len(nodes) - 1
    return nodes, node_of


def _off_line(p: Waypoint, a: Waypoint, b: Waypoint) -> float:
    dx, dy = b.x_mm - a.x_mm, b.y_mm - a.y_mm
    n = math.hypot(dx, dy)
    if n < 1e-9:
        return math.hypot(p.x_mm - a.x_mm, p.y_mm - a.y_mm)
    return abs(dx * (p.y_mm - a.y_mm) - dy * (p.x_mm - a.x_mm)) / n


def _straighten(nodes: list[Waypoint], node_of: list[int], tol_mm: float, fixed: set[int]
                ) -> tuple[list[Waypoint], list[int]]:
    """Drop the nodes that lie on a straight run (the router's waypoints are dense; the
    vehicle stops at every node), never a fixed one. A waypoint whose node is dropped
    belongs to the next node kept: nobody waits for it, and it holds nothing."""
    keep = [0]
    skipped: list[int] = []
    for i in range(1, len(nodes) - 1):
        if i not in fixed and all(_off_line(nodes[j], nodes[keep[-1]], nodes[i + 1]) < tol_mm for j in skipped + [i]):
            skipped.append(i)
        else:
            keep.append(i)
            skipped = []
    if len(nodes) > 1:
        keep.append(len(nodes) - 1)
    new_index = {}
    k = 0
    for i in range(len(nodes)):
        while keep[k] < i:
            k += 1
        new_index[i] = k
    return ([nodes[i] for i in keep], [new_index[i] for i in node_of])
