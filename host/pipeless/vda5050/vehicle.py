"""The vehicle bridge: one pipeless AGV as a VDA 5050 2.1 vehicle.

Step-driven (ARCHITECTURE rule 4): `step(now, wall)` drains the MQTT inbox, advances the
order, and publishes state. Orders become firmware commands on the AGV client: to reach a
node the robot turns to face it, drives the straight edge with a closed-loop MOVE on its own
odometry, then turns to the node's theta; released nodes on one straight run are driven
through in one MOVE, each reported reached as the robot gets past it. finePositioning is the
firmware's line-following dock: the robot enters the lane along its axis from the mouth
(turning only there), and the approach node is checked against the camera and driven again
until it is reached within SETTLE_MM / SETTLE_RAD. Each step of a leg is computed from the
odometry pose when it starts, so a leg interrupted by a pause or a lost command resumes
from where the robot stands.

Order rules (VDA 5050 2.1, 6.6): only released nodes and edges (the base) are driven; an
order with the same orderId and orderUpdateId as the current one is a re-send and is
ignored (state is re-published so the master sees it arrived); a lower orderUpdateId is
refused (orderUpdateError); a higher one must start at the last base node and replaces the
horizon. A new orderId is taken when the vehicle is idle or when it starts at the last base
node; otherwise it is refused (orderError).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

from ..agv import AgvClient, Command
from ..protocol import PARAMS
from .factsheet import INSTANT_ACTIONS, NODE_ACTIONS
from .messages import (Action, Headers, Node, Order, VdaError, parse_instant_actions,
                       parse_order, topic)
from .tape_sweep import back_off_for_turn, turn_sweeps_tape

STATE_PERIOD_S = 1.0           # state at least this often, and on every change
VISUALIZATION_PERIOD_S = 0.2
MIN_STATE_GAP_S = 0.02         # changes closer than this share one state message
LANE_ENTRY_MM = 300.0          # straight run along a dock lane's axis before its approach node
MOUTH_BEHIND_MM = 100.0        # in the lane's mouth: this far or more before the approach node,
ENTRY_LATERAL_MM = 5.0         # and this close to its axis (_enter)
SHORT_BACK_MM = 120.0          # a target behind the robot and closer than this is reversed to
SETTLE_MM, SETTLE_RAD = 4.0, math.radians(0.5)   # a dock node is reached this well or driven again
SETTLE_ALIGN_RAD = 0.006       # the final turn at a dock node aims this close
SETTLE_BACK_MM = 150.0         # a dock node missed sideways: back off this far, come in again
MAX_SETTLES = 3
PASS_LINE_MM = 10.0            # released nodes this close to one straight run are driven through,
PASS_MAX_MM = 1000.0           # up to this far (then it stops for the camera to check its heading)
LEG_RETRIES = 3                # failed commands on the way to one node before giving up
ARRIVE_MM = 5.0                # closer than this, a leg drives no MOVE
REVERSE_LATERAL_MM = 60.0      # a node behind a docked robot this close to its axis: reverse
REVERSE_MAX_MM = 800.0         # ... and behind any robot, up to this far (a lane and its mouth)
ALIGN_RAD = 0.02               # smaller heading errors are not turned away
DEFAULT_DEVIATION_MM = 100.0   # node reached if within this (unless allowedDeviationXY)
CHARGE_WAIT_S = 5.0
FIX_SETTLE_S = 0.1             # a camera fix counts if captured this long after the robot stopped
HALT_SETTLE_S = 0.6            # ... and after a STOP, once the Create has braked (~0.4 s from 200 mm/s)
FIX_WAIT_S = 1.0               # how long a stopped robot waits for such fixes (camera at 5 Hz)
FIX_WAIT_LONG_S = 3.0          # ... before a long MOVE (a heading error grows sideways with it)
LONG_MOVE_MM = 400.0
# Alignments at a docking node (a few degrees, with the sensors between the lane's tapes by
# design) never back off; a corner's turn does when its sweep would touch a tape.
BACK_OFF_MIN_TURN_RAD = math.radians(10.0)
FIX_AGREE_MM, FIX_AGREE_RAD = 6.0, 0.015  # two fixes of a standing robot agree this well
FIX_MIN_MM, FIX_MIN_RAD = 8.0, 0.01   # smaller disagreements are left to the odometry
FIX_MIN_SETTLE_MM, FIX_MIN_SETTLE_RAD = 1.5, 0.003   # ... except at a dock node
CHARGING_STATES = (1, 2, 3)    # OI packet 21: reconditioning, full, trickle charging


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _agree(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    return (math.hypot(a[0] - b[0], a[1] - b[1]) <= FIX_AGREE_MM
            and abs(_wrap(a[2] - b[2])) <= FIX_AGREE_RAD)


def _off_line(n: Node, a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance of node n from the straight line a→b (mm)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    if length < 1e-9:
        return math.hypot(n.x_mm - a[0], n.y_mm - a[1])
    return abs(dx * (n.y_mm - a[1]) - dy * (n.x_mm - a[0])) / length


@dataclass
class ActionState:
    action: Action
    status: str = "WAITING"
    result: str | None = None

    def as_wire(self) -> dict[str, Any]:
        out = {"actionId": self.action.action_id, "actionType": self.action.action_type,
               "actionStatus": self.status}
        if self.result:
            out["resultDescription"] = self.result
        return out


class VehicleBridge:
    """Orders and instant actions in, AGV commands out, state back. See the module doc."""

    def __init__(self, client: AgvClient, publish: Callable[[str, dict, int, bool], Any], *,
                 manufacturer: str, serial: str, map_id: str, factsheet: Callable[[], dict],
                 speed_mm_s: float = 200.0, accel_mm_s2: float = 200.0,
                 turn_speed_mm_s: float = 100.0, start_pose: tuple[float, float, float] | None = None,
                 state_period: float = STATE_PERIOD_S,
                 visualization_period: float = VISUALIZATION_PERIOD_S,
                 fix: Callable[[], tuple[float, tuple[float, float, float]] | None] | None = None,
                 fix_required: bool = False, tapes: list | tuple = ()) -> None:
        """`fix()` gives the latest camera fix of this robot, (capture time, (x, y, theta)) in
        session time, or None; with it, every leg step starts from a camera-corrected pose.
        fix_required: the robot depends on those fixes (they come from another process):
        while there is none, it stops and holds, and goes on when fixes are back.
        tapes: the plant's dock-lane tapes (tape_sweep.plant_tapes); a turn in place that
        would sweep a cliff sensor over one is preceded by a back-off along the heading."""
        self.client = client
        self.tapes = list(tapes)
        self._backed_off = False         # this turn has backed off once already
        self.tape_backoffs = 0
        self._fix = fix
        self._fix_required = fix_required and fix is not None
        self.vision_hold = False
        self._still_since = 0.0          # when the last motion command ended
        self._fix_sent_at: float | None = None
        self._fixes_seen: deque = deque(maxlen=4)
        self.fixes_applied = 0
        self._publish_raw = publish
        self.headers = Headers(manufacturer, serial)
        self.manufacturer, self.serial, self.map_id = manufacturer, serial, map_id
        self._factsheet = factsheet
        self.speed, self.accel, self.turn_speed = speed_mm_s, accel_mm_s2, turn_speed_mm_s
        self.state_period, self.visualization_period = state_period, visualization_period
        self._start_pose = start_pose
        self._pose_cmd: Command | None = None
        self._pending_init: str | None = None     # lastNodeId of a running initPosition
        self.position_initialized = False

        self.order: Order | None = None
        self.nodes: list[Node] = []          # not yet reached, by sequenceId
        self.edges: list = []                # not yet left behind, by sequenceId
        self.last_node_id = ""
        self.last_node_seq = 0
        self.actions: dict[str, ActionState] = {}
        self._node_queue: deque[ActionState] = deque()   # actions of the node just reached
        self._running: ActionState | None = None
        self._running_since = 0.0
        self._leg: deque = deque()           # remaining (step, target) to the next node
        self._leg_step: tuple | None = None  # the step whose command is in flight
        self._leg_failures = 0
        self._settles = 0                # re-drives of the current docking node (_settle)
        self._passing: list[Node] = []   # nodes the current straight run drives through
        self._leg_node: Node | None = None
        self._cmd: Command | None = None
        self._cmd_kind = ""
        self._stopping: Command | None = None
        self._pending_cancel: list[ActionState] = []
        self.paused = False
        self.docked = False
        self.in_lane = False             # a dock that failed may have left it in the lane
        self.loads: list[dict[str, Any]] = []
        self.errors: list[dict[str, Any]] = []
        self.information: list[dict[str, Any]] = []

        self.now = 0.0
        self.wall = 0.0
        self._last_state_at = -1e9
        self._last_vis_at = -1e9
        self._force_state = True
        self.counts = {"order": 0, "instantActions": 0, "state": 0, "visualization": 0,
                       "connection": 0, "factsheet": 0, "refused": 0, "resent_orders": 0}
        self.first_motion_after_order: list[float] = []   # s from order receipt to a command
        self.order_to_moving: list[float] = []    # s from order receipt to telemetry in motion
        self.order_transit: list[float] = []      # s from the order's header time to receipt
        self._order_received_at: float | None = None
        self._awaiting_motion: float | None = None

    # ------------------------------------------------------------------ wire
    def _topic(self, subtopic: str) -> str:
        return topic(self.manufacturer, self.serial, subtopic)

    def publish(self, subtopic: str, body: dict[str, Any], qos: int = 0,
                retain: bool = False) -> None:
        doc = {**self.headers.make(subtopic, self.wall), **body}
        self.counts[subtopic] += 1
        self._publish_raw(self._topic(subtopic), doc, qos, retain)

    def connection_message(self, state: str) -> dict[str, Any]:
        return {**self.headers.make("connection", self.wall), "connectionState": state}

    def announce(self) -> None:
        """connection ONLINE (retained, QoS 1) and the factsheet; after every (re)connect."""
        self.counts["connection"] += 1
        self._publish_raw(self._topic("connection"), self.connection_message("ONLINE"), 1, True)
        self.publish_factsheet()
        self._force_state = True

    def publish_factsheet(self) -> None:
        self.counts["factsheet"] += 1
        self._publish_raw(self._topic("factsheet"), self._factsheet(), 1, True)

    def on_message(self, topic_name: str, payload: bytes) -> None:
        sub = topic_name.rsplit("/", 1)[-1]
        try:
            doc = json.loads(payload)
        except ValueError as exc:
            self._error("validationError", "WARNING", f"{sub}: not JSON: {exc}")
            return
        if sub == "order":
            self.counts["order"] += 1
            stamp = doc.get("timestamp") if isinstance(doc, dict) else None
            if isinstance(stamp, str):
                try:
                    sent = _dt.datetime.fromisoformat(stamp.replace("Z", "+00:00")).timestamp()
                    self.order_transit.append(self.wall - sent)
                except ValueError:
                    pass
            self._on_order(doc)
        elif sub == "instantActions":
            self.counts["instantActions"] += 1
            self._on_instant(doc)

    # ------------------------------------------------------------------ errors
    def _error(self, kind: str, level: str, text: str, refs: dict[str, str] | None = None) -> None:
        err: dict[str, Any] = {"errorType": kind, "errorLevel": level, "errorDescription": text}
        if refs:
            err["errorReferences"] = [{"referenceKey": k, "referenceValue": str(v)}
                                      for k, v in refs.items()]
        self.errors.append(err)
        del self.errors[:-20]
        self._force_state = True

    def _clear_order_errors(self) -> None:
        keep = ("agvLinkLost",)
        self.errors = [e for e in self.errors if e["errorType"] in keep]

    # ------------------------------------------------------------------ orders
    @property
    def base_end(self) -> Node | None:
        """The last released node of the current order (where an update must start)."""
        if self.order is None:
            return None
        released = [n for n in self.order.nodes if n.released]
        return max(released, key=lambda n: n.sequence_id) if released else None

    @property
    def idle(self) -> bool:
        return (not any(n.released for n in self.nodes) and self._running is None
                and not self._node_queue and self._cmd is None)

    def _on_order(self, doc: Any) -> None:
        try:
            order = parse_order(doc)
        except VdaError as exc:
            self.counts["refused"] += 1
            self._error("validationError", "WARNING", str(exc))
            return
        unsupported = sorted({a.action_type for a in order.actions()} - NODE_ACTIONS)
        if unsupported:
            self.counts["refused"] += 1
            self._error("orderError", "WARNING",
                        f"order {order.order_id}: unsupported actions {', '.join(unsupported)}",
                        {"orderId": order.order_id})
            return
        cur = self.order
        refs = {"orderId": order.order_id, "orderUpdateId": str(order.order_update_id)}
        first = min(order.nodes, key=lambda n: n.sequence_id)
        end = self.base_end
        stitches = (end is not None and first.node_id == end.node_id
                    and first.sequence_id == end.sequence_id)
        if cur is not None and order.order_id == cur.order_id:
            if order.order_update_id == cur.order_update_id:
                self.counts["resent_orders"] += 1      # a re-send: already have it
                self._force_state = True
                return
            if order.order_update_id < cur.order_update_id:
                self.counts["refused"] += 1
                self._error("orderUpdateError", "WARNING",
                            f"order {order.order_id}: update {order.order_update_id} is older "
                            f"than the current {cur.order_update_id}", refs)
                return
            if not stitches:
                self.counts["refused"] += 1
                self._error("orderUpdateError", "WARNING",
                            f"order {order.order_id} update {order.order_update_id} starts at "
                            f"{first.node_id}/{first.sequence_id}, not at the last base node "
                            f"{end.node_id if end else '-'}", refs)
                return
            self._stitch(order)
            return
        if cur is not None and not self.idle:
            if stitches:
                self._stitch(order)
                return
            self.counts["refused"] += 1
            self._error("orderError", "WARNING",
                        f"order {order.order_id} refused: still executing {cur.order_id} and "
                        f"it does not start at its last base node", refs)
            return
        self._take_new(order)

    def _take_new(self, order: Order) -> None:
        self._clear_order_errors()
        self._leg_failures = 0
        self.order = order
        self.actions = {k: v for k, v in self.actions.items()
                        if v.action.action_type in INSTANT_ACTIONS}
        for a in order.actions():
            self.actions[a.action_id] = ActionState(a)
        self.nodes = sorted(order.nodes, key=lambda n: n.sequence_id)
        self.edges = sorted(order.edges, key=lambda e: e.sequence_id)
        self._order_received_at = self.now
        first = self.nodes[0]
        if not first.has_position or self._near(first):
            self._reach(first)
        self._force_state = True

    def _stitch(self, order: Order) -> None:
        """Keep the base still to drive, replace the horizon with the update's nodes. A leg
        given up (LEG_RETRIES failed commands) is tried again: the update is the master's
        word to go on, and the errors it would have seen are cleared with it."""
        self._clear_order_errors()
        self._leg_failures = 0
        keep_nodes = [n for n in self.nodes if n.released]
        keep_edges = [e for e in self.edges if e.released]
        new_nodes = sorted(order.nodes, key=lambda n: n.sequence_id)[1:]
        new_edges = sorted(order.edges, key=lambda e: e.sequence_id)
        stitch = min(order.nodes, key=lambda n: n.sequence_id)
        for a in order.actions():
            self.actions.setdefault(a.action_id, ActionState(a))
        if not keep_nodes and stitch.node_id == self.last_node_id:
            # already at the stitching node: its new actions run now
            self._node_queue.extend(self.actions[a.action_id] for a in stitch.actions
                                    if self.actions[a.action_id].status == "WAITING")
        self.order = order
        self.nodes = keep_nodes + new_nodes
        self.edges = keep_edges + new_edges
        self._order_received_at = self.now
        self._force_state = True

    def _near(self, node: Node) -> bool:
        pose = self.pose
        if pose is None or not node.has_position:
            return False
        limit = node.allowed_xy_mm if node.allowed_xy_mm is not None else DEFAULT_DEVIATION_MM
        return math.hypot(node.x_mm - pose[0], node.y_mm - pose[1]) <= limit

    def _reach(self, node: Node) -> None:
        self.nodes = [n for n in self.nodes if n.sequence_id != node.sequence_id]
        self.edges = [e for e in self.edges if e.sequence_id > node.sequence_id]
        self.last_node_id, self.last_node_seq = node.node_id, node.sequence_id
        self._node_queue.extend(self.actions[a.action_id] for a in node.actions
                                if self.actions[a.action_id].status == "WAITING")
        self._force_state = True

    # ------------------------------------------------------------------ instant actions
    def _on_instant(self, doc: Any) -> None:
        try:
            actions = parse_instant_actions(doc)
        except VdaError as exc:
            self._error("validationError", "WARNING", str(exc))
            return
        for a in actions:
            st = ActionState(a)
            self.actions[a.action_id] = st
            if a.action_type not in INSTANT_ACTIONS:
                st.status, st.result = "FAILED", f"unsupported instant action {a.action_type}"
                self._error("validationError", "WARNING", st.result, {"actionId": a.action_id})
                continue
            self._instant(st)
        self._force_state = True

    def _instant(self, st: ActionState) -> None:
        kind = st.action.action_type
        if kind == "stateRequest":
            st.status = "FINISHED"
            self._force_state = True
        elif kind == "factsheetRequest":
            st.status = "FINISHED"
            self.publish_factsheet()
        elif kind == "startPause":
            self.paused = True
            self._halt()
            st.status = "FINISHED"
        elif kind == "stopPause":
            self.paused = False
            self._leg_failures = 0
            st.status = "FINISHED"
        elif kind == "cancelOrder":
            self._cancel(st)
        elif kind == "trigger":
            target = self.actions.get(str(st.action.parameters.get("actionId", "")))
            if target is not None and target.status == "RUNNING" and \
                    target.action.action_type == "waitForTrigger":
                target.status = "FINISHED"
                st.status = "FINISHED"
            else:
                st.status, st.result = "FAILED", "no running waitForTrigger with that actionId"
        else:                      # initPosition, startCharging, stopCharging run like node actions
            self._node_queue.appendleft(st)

    def _cancel(self, st: ActionState) -> None:
        if self.order is None or (self.idle and not self.nodes):
            st.status, st.result = "FAILED", "no order to cancel"
            self._error("noOrderToCancel", "WARNING", "cancelOrder without an active order",
                        {"actionId": st.action.action_id})
            return
        self._halt()
        for s in self.actions.values():
            if s.status in ("WAITING", "INITIALIZING", "RUNNING") and s is not st and \
                    s.action.action_type not in INSTANT_ACTIONS:
                s.status, s.result = "FAILED", "order cancelled"
        self.nodes, self.edges = [], []
        self._node_queue.clear()
        self._leg.clear()
        self._leg_node = None
        self._passing = []
        self._running = None
        st.status = "RUNNING"
        self._pending_cancel.append(st)

    def _halt(self) -> None:
        """Stop the wheels; the interrupted leg step or action starts again on resume."""
        if self._cmd is not None and not self._cmd.finished:
            self._stopping = self.client.stop()
            # Camera fixes count again only once it stands (frames from before the stop
            # show it on its way).
            self._still_since = self.now + HALT_SETTLE_S
            if self._running is not None:
                self._running.status = "WAITING"
                self._node_queue.appendleft(self._running)
                self._running = None
            elif self._leg_node is not None and self._leg_step is not None:
                self._leg.appendleft(self._leg_step)
        self._cmd = None
        self._cmd_kind = ""

    # ------------------------------------------------------------------ pose
    @property
    def pose(self) -> tuple[float, float, float] | None:
        tel = self.client.telemetry
        if tel is None or not self.position_initialized:
            return None
        return tel.pose

    def _init_pose(self) -> None:
        """The pose is set once: from the known start (a simulated robot) or else from the
        first camera fix (what initPosition would do)."""
        if self._pose_cmd is None and self.client.connected:
            start = self._start_pose
            if start is None and self._fix is not None:
                fix = self._fix()
                start = None if fix is None else fix[1]
            if start is not None:
                self._pose_cmd = self.client.set_pose(*start)
        cmd = self._pose_cmd
        if cmd is not None and cmd.finished and not self.position_initialized and cmd.ok:
            tel = self.client.telemetry
            if tel is not None and tel.received_at > cmd.finished_at:
                self.position_initialized = True
                self._force_state = True

    # ------------------------------------------------------------------ stepping
    def step(self, now: float, wall: float, inbox: list[tuple[str, bytes, bool]] = ()) -> None:
        self.now, self.wall = now, wall
        for t, payload, _retained in inbox:
            self.on_message(t, payload)
        self._init_pose()
        self._check_link()
        self._check_vision()
        if self._pending_cancel and self._stood_still():
            for st in self._pending_cancel:
                st.status = "FINISHED"
            self._pending_cancel.clear()
            self._force_state = True
        if not self.client.dead:
            self._advance()
        tel = self.client.telemetry
        if self._awaiting_motion is not None and tel is not None and tel.moving \
                and tel.received_at >= self._awaiting_motion:
            self.order_to_moving.append(tel.received_at - self._awaiting_motion)
            self._awaiting_motion = None
        self._publish_periodic()

    def _stood_still(self) -> bool:
        """The last STOP has been answered and telemetry since then shows no motion."""
        stop, tel = self._stopping, self.client.telemetry
        if stop is not None and not stop.finished:
            return False
        if tel is None or tel.moving:
            return False
        return stop is None or stop.finished_at is None or tel.received_at > stop.finished_at

    def _check_link(self) -> None:
        if self.client.dead and not any(e["errorType"] == "agvLinkLost" for e in self.errors):
            self._error("agvLinkLost", "FATAL", f"{self.client.uri}: {self.client.error}")
            self._cmd = None
            self._leg.clear()

    def _check_vision(self) -> None:
        if not self._fix_required:
            return
        fresh = self._fix() is not None
        if not fresh and not self.vision_hold:
            self.vision_hold = True
            self._halt()
            self._error("visionStale", "WARNING", "no fresh camera pose: holding")
        elif fresh and self.vision_hold:
            self.vision_hold = False
            self.errors = [e for e in self.errors if e["errorType"] != "visionStale"]
            self._force_state = True

    def _advance(self) -> None:
        if self._cmd is not None:
            if not self._cmd.finished:
                self._pass_nodes()
                return
            cmd, kind = self._cmd, self._cmd_kind
            self._cmd, self._cmd_kind = None, ""
            self._force_state = True
            self._still_since = self.now
            if kind == "fix":
                self._fix_sent_at = self.now
                if not cmd.ok:
                    self._fix_sent_at = None
                return
            if not cmd.ok:
                self._command_failed(kind, cmd)
                return
            if kind == "undock":
                self.docked = self.in_lane = False
            if kind in ("turn", "move", "align", "undock", "reverse") and self._leg_node is not None \
                    and not self._leg:
                node, self._leg_node = self._leg_node, None
                self._pass_nodes(every=True)
                if not self._near(node):
                    self._error("positionDeviation", "WARNING",
                                f"reached node {node.node_id} outside its allowed deviation",
                                {"nodeId": node.node_id})
                self._reach(node)
                return
            if self._running is not None:
                self._command_done_for_action(kind)
                return
        if self._running is not None:
            self._poll_action()
            return
        if self.paused or self.vision_hold or not self.client.connected:
            return
        if self._node_queue:
            self._start_action(self._node_queue.popleft())
            return
        if self._leg_node is not None and self._leg:
            self._next_leg_step()
            return
        nxt = self.nodes[0] if self.nodes else None
        if nxt is not None and nxt.released and self.edges and self.edges[0].released \
                and self.position_initialized:
            if self._leg_failures >= LEG_RETRIES:
                return                  # given up: waits for a new order, cancel or pause
            self._passing, self._leg_node = self._straight_run()
            self._leg = self._plan_leg(self._leg_node)
            self._next_leg_step()

    def _send(self, kind: str, cmd: Command, motion: bool = True) -> None:
        self._cmd, self._cmd_kind = cmd, kind
        if kind in ("turn", "align"):
            self._backed_off = False     # the next turn may back off again
        if motion and self._order_received_at is not None:
            self.first_motion_after_order.append(self.now - self._order_received_at)
            self._awaiting_motion = self._order_received_at
            self._order_received_at = None
        self._force_state = True

    def _straight_run(self) -> tuple[list[Node], Node]:
        """The next node to drive to, and the nodes before it that the robot drives through
        on the way: released nodes without actions or theta that lie on one straight run
        from where it stands (VDA 5050 nodes are passed, not stopped at; a master keeps
        nodes on a straight run where others wait for the vehicle to get)."""
        nodes = self.nodes
        k = 0
        x, y, _ = self.pose
        while k + 1 < len(nodes):
            cur, nxt = nodes[k], nodes[k + 1]
            edge = next((e for e in self.edges if e.sequence_id == cur.sequence_id + 1), None)
            if cur.actions or cur.theta is not None or not nxt.released or not nxt.has_position \
                    or edge is None or not edge.released or edge.actions:
                break
            if any(a.action_type == "finePositioning" for a in nxt.actions):
                break
            if any(_off_line(n, (x, y), (nxt.x_mm, nxt.y_mm)) > PASS_LINE_MM
                   for n in nodes[:k + 1]) or math.hypot(nxt.x_mm - x, nxt.y_mm - y) > PASS_MAX_MM:
                break
            k += 1
        return nodes[:k], nodes[k]

    def _pass_nodes(self, every: bool = False) -> None:
        """Report the nodes of a straight run the robot has got past (all of them: every)."""
        while self._passing:
            n = self._passing[0]
            if not every:
                pose = self.pose
                if pose is None or self._leg_node is None:
                    return
                end = self._leg_node
                dx, dy = end.x_mm - n.x_mm, end.y_mm - n.y_mm
                norm = math.hypot(dx, dy) or 1.0
                ahead = ((pose[0] - n.x_mm) * dx + (pose[1] - n.y_mm) * dy) / norm
                if ahead < -ARRIVE_MM:
                    return
            self._passing.pop(0)
            self._reach(n)

    def _plan_leg(self, node: Node) -> deque:
        """The steps to a node: undock if docked, then straight back along the lane while
        the node lies behind on its axis (its mouth: turning inside the lane would sweep the
        cliff sensors over the tape); to a lane-entry point first if the node is a docking
        node and the robot is not in the lane's mouth already (it must enter a lane along
        its axis, for the same reason); then to the node; then its theta. A docking node is
        checked on arrival and driven again until reached within SETTLE_MM / SETTLE_RAD (the
        firmware's line-following starts from there: a hand-over as good as a direct run's)."""
        leg: deque = deque()
        if self.docked or self.in_lane:
            leg.append(("undock", None))
        if self._behind_on_axis(node, None if (self.docked or self.in_lane) else REVERSE_MAX_MM):
            # Straight back to a node behind on the robot's axis (a lane's mouth, also when
            # an interrupted undock left it part-way in): never a half turn on the spot.
            leg.append(("reverse", (node.x_mm, node.y_mm)))
        fine = node.theta is not None and any(a.action_type == "finePositioning"
                                              for a in node.actions)
        target = (node.x_mm, node.y_mm)
        if fine:
            self._settles = 0
            if not (self.docked or self.in_lane):
                leg.append(("enter", node))
            leg.extend([("turn", target + (SETTLE_ALIGN_RAD,)), ("move", target),
                        ("align", (node.theta, SETTLE_ALIGN_RAD)), ("settle", node)])
            return leg
        leg.extend([("turn", target), ("move", target)])
        if node.theta is not None:
            leg.append(("align", (node.theta, ALIGN_RAD)))
        return leg

    def _lane_frame(self, node: Node) -> tuple[float, float]:
        """(along, lateral) of the robot in the frame of a lane ending at `node`."""
        x, y, _ = self.pose
        c, s = math.cos(node.theta), math.sin(node.theta)
        return ((x - node.x_mm) * c + (y - node.y_mm) * s,
                -(x - node.x_mm) * s + (y - node.y_mm) * c)

    def _enter(self, node: Node) -> bool:
        """Before a dock lane, on a camera-checked pose: True if the robot stands on the
        lane axis in its mouth (the straight run in then keeps the cliff sensors between the
        tapes, which leave the side sensors ~10 mm either way); else the steps to the axis
        point beside it (or at the lane-entry distance) are queued, turning only in the
        mouth, where that is safe."""
        along, lateral = self._lane_frame(node)
        if (along <= -MOUTH_BEHIND_MM and abs(lateral) <= ENTRY_LATERAL_MM) \
                or self._settles >= MAX_SETTLES:
            self._settles = 0             # the node's own checks count from here
            return True
        self._settles += 1
        th = self.pose[2]
        if along > -LANE_ENTRY_MM + ARRIVE_MM and abs(_wrap(th - node.theta)) < math.pi / 6:
            # Already part-way in (a leg tried again after a failed command): straight back
            # out to the lane-entry distance first, never a turn between the tapes.
            x, y = self.pose[0], self.pose[1]
            d = along + LANE_ENTRY_MM
            back = (x - d * math.cos(th), y - d * math.sin(th))
            self._leg.extendleft(reversed([("reverse", back), ("enter", node)]))
            return False
        a = min(along, -LANE_ENTRY_MM)
        entry = (node.x_mm + a * math.cos(node.theta), node.y_mm + a * math.sin(node.theta))
        self._leg.extendleft(reversed([("turn", entry), ("move", entry),
                                       ("align", (node.theta, SETTLE_ALIGN_RAD)), ("enter", node)]))
        return False

    def _settle(self, node: Node) -> bool:
        """At a docking node, on a camera-checked pose: True if it is reached well enough
        (or the attempts are used up); else the steps that drive it again are queued."""
        x, y, th = self.pose
        along, lateral = self._lane_frame(node)
        off = math.hypot(along, lateral)
        turn = abs(_wrap(node.theta - th))
        if (off <= SETTLE_MM and turn <= SETTLE_RAD) or self._settles >= MAX_SETTLES:
            return True
        self._settles += 1
        target = (node.x_mm, node.y_mm)
        steps: list = []
        if abs(lateral) > SETTLE_MM:
            # Sideways off: back out along the lane axis and come in again at the small
            # angle that cancels the offset (never a large turn at the lane's start).
            back = (x - SETTLE_BACK_MM * math.cos(th), y - SETTLE_BACK_MM * math.sin(th))
            steps += [("reverse", back), ("turn", target + (SETTLE_ALIGN_RAD,)), ("move", target)]
        elif off > SETTLE_MM:
            # Short of it or past it on the axis: straight on or back, no turn toward a point
            # a few millimetres away (that would swing the robot's front over the tape).
            steps.append(("nudge", -along))
        steps += [("align", (node.theta, SETTLE_ALIGN_RAD)), ("settle", node)]
        self._leg.extendleft(reversed(steps))
        return False

    def _correct_from_camera(self, step: str, arg: Any = None) -> bool:
        """Before a turn or move: if a camera fix taken while the robot stood still disagrees
        with the odometry, SET_POSE it first (True: a command went out, or we wait for the
        camera or for telemetry that shows the corrected pose)."""
        if self._fix is None or step not in ("turn", "move", "align", "enter", "settle"):
            return False
        tel = self.client.telemetry
        if self._fix_sent_at is not None:
            if tel is None or tel.received_at <= self._fix_sent_at:
                return True                   # the corrected pose is not in telemetry yet
            self._fix_sent_at = None
            return False                      # one correction per leg step
        fix = self._fix()
        if fix is not None and (not self._fixes_seen or fix[0] > self._fixes_seen[-1][0]):
            self._fixes_seen.append(fix)
        # Two fixes taken after the robot stopped, and agreeing: a frame delayed in a
        # camera's stream buffer (still showing the robot on its way) is never taken.
        still = [f for f in self._fixes_seen if f[0] >= self._still_since + FIX_SETTLE_S]
        if len(still) < 2 or not _agree(still[-2][1], still[-1][1]):
            wait = FIX_WAIT_S
            if step == "move" and tel is not None \
                    and math.hypot(arg[0] - tel.pose[0], arg[1] - tel.pose[1]) > LONG_MOVE_MM:
                wait = FIX_WAIT_LONG_S
            return self.now - self._still_since < wait   # wait a little for fresh ones
        x, y, th = still[-1][1]
        ox, oy, oth = tel.pose
        min_mm, min_rad = (FIX_MIN_SETTLE_MM, FIX_MIN_SETTLE_RAD) if step in ("enter", "settle") \
            else (FIX_MIN_MM, FIX_MIN_RAD)
        if math.hypot(x - ox, y - oy) < min_mm and abs(_wrap(th - oth)) < min_rad:
            return False
        self.fixes_applied += 1
        self._send("fix", self.client.set_pose(x, y, th), motion=False)
        return True

    def _behind_on_axis(self, node: Node, within_mm: float | None = None) -> bool:
        pose = self.pose
        if pose is None or not node.has_position:
            return False
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        along = (node.x_mm - x) * c + (node.y_mm - y) * s
        lateral = -(node.x_mm - x) * s + (node.y_mm - y) * c
        return (along < -ARRIVE_MM and abs(lateral) <= REVERSE_LATERAL_MM
                and (within_mm is None or along >= -within_mm))

    def _next_leg_step(self) -> None:
        node = self._leg_node
        while self._leg:
            step, arg = self._leg[0]
            if self._correct_from_camera(step, arg):
                return
            self._leg_step = self._leg.popleft()
            if step == "undock":
                tel = self.client.telemetry
                if tel is None or tel.state == "DOCKED" or (tel.state == "IDLE" and tel.bumper):
                    # One firmware undock all the way to a node behind on the lane axis (its
                    # mouth), as a direct run backs out; the reverse step then has nothing left.
                    dist = 0.0                # the firmware's UNDOCK_MM
                    if self._leg and self._leg[0][0] == "reverse" and self.pose is not None:
                        tx, ty = self._leg[0][1]
                        px, py, pth = self.pose
                        back = -((tx - px) * math.cos(pth) + (ty - py) * math.sin(pth))
                        dist = min(max(back, PARAMS["UNDOCK_MM"].min), PARAMS["UNDOCK_MM"].max)
                    self._send("undock", self.client.undock(dist))
                    return
                # Not docked as far as the firmware knows (stopped in the lane, e.g. by its
                # link watchdog): it refuses UNDOCK, so back straight out with a MOVE.
                self.docked = self.in_lane = False
                if self._leg and self._leg[0][0] == "reverse":
                    continue                  # the next step reverses to the node
                self._send("undock", self.client.move(-PARAMS["UNDOCK_MM"].default,
                                                      self.turn_speed, self.accel))
                return
            x, y, th = self.pose
            if step == "reverse":
                along = (arg[0] - x) * math.cos(th) + (arg[1] - y) * math.sin(th)
                if along < -ARRIVE_MM:
                    self._send("reverse", self.client.move(along, self.turn_speed, self.accel))
                    return
                continue
            if step == "turn":
                dx, dy = arg[0] - x, arg[1] - y
                d = math.hypot(dx, dy)
                if d > ARRIVE_MM:
                    a = _wrap(math.atan2(dy, dx) - th)
                    if d < SHORT_BACK_MM and abs(a) > math.pi / 2 and self._leg \
                            and self._leg[0][0] == "move":
                        # A short way to a point behind: backwards, not a half turn first.
                        a = _wrap(a - math.pi)
                        self._leg[0] = ("back", self._leg[0][1])
                    if abs(a) > (arg[2] if len(arg) > 2 else ALIGN_RAD):
                        if self._back_off_before_turn(step, arg, a):
                            return
                        self._send("turn", self.client.turn(a, self.turn_speed, self.accel))
                        return
            elif step in ("move", "back"):
                d = math.hypot(arg[0] - x, arg[1] - y)
                if d > ARRIVE_MM:
                    edge = self.edges[0] if self.edges else None
                    v = self.speed if edge is None or edge.max_speed_mm_s is None \
                        else min(self.speed, edge.max_speed_mm_s)
                    if step == "back":
                        d, v = -d, min(v, self.turn_speed)
                    self._send("move", self.client.move(d, v, self.accel))
                    return
            elif step == "align":
                theta, tol = arg
                a = _wrap(theta - th)
                if abs(a) > tol:
                    if self._back_off_before_turn(step, arg, a):
                        return
                    self._send("align", self.client.turn(a, self.turn_speed, self.accel))
                    return
            elif step == "nudge":
                if abs(arg) > 1.0:
                    self._send("move", self.client.move(arg, self.turn_speed, self.accel))
                    return
            elif step == "enter":
                if not self._enter(arg):
                    continue
            elif step == "settle":
                if not self._settle(arg):
                    continue
        # nothing left to drive: the robot is there
        self._leg_node = None
        self._leg_failures = 0
        self._pass_nodes(every=True)
        self._reach(node)

    def _back_off_before_turn(self, step: str, arg: tuple, angle: float) -> bool:
        """A turn in place that would sweep a cliff sensor over a tape (tape_sweep): reverse
        along the heading first, the way the robot came, far enough to clear it; the turn
        is then planned again from there (once: True if the back-off went out)."""
        if not self.tapes or self._backed_off or self.docked or self.in_lane \
                or abs(angle) < BACK_OFF_MIN_TURN_RAD \
                or not turn_sweeps_tape(self.pose, angle, self.tapes):
            return False
        back = back_off_for_turn(self.pose, arg[:2] if step == "turn" else None,
                                 arg[0] if step == "align" else None, self.tapes)
        if not back:
            return False                  # nothing clears it within reach: turn as planned
        self._backed_off = True
        self.tape_backoffs += 1
        self._leg.appendleft((step, arg))
        self._send("reverse", self.client.move(-back, self.turn_speed, self.accel))
        return True

    def _command_failed(self, kind: str, cmd: Command) -> None:
        text = f"{cmd.describe()}: {cmd.error or cmd.event}"
        if kind == "dock":
            self.in_lane = True          # the next leg backs out of the lane first
        if self._running is not None:
            self._finish_action("FAILED", text)
            return
        # The leg is planned again from where the robot stands, up to LEG_RETRIES times.
        self._leg.clear()
        self._leg_node = None
        self._passing = []
        self._leg_failures += 1
        level = "FATAL" if self._leg_failures >= LEG_RETRIES else "WARNING"
        self._error("moveFailed", level, text,
                    {"nodeId": self.nodes[0].node_id} if self.nodes else None)

    # ------------------------------------------------------------------ actions
    def _start_action(self, st: ActionState) -> None:
        self._running, self._running_since = st, self.now
        st.status = "RUNNING"
        kind, p = st.action.action_type, st.action.parameters
        self._force_state = True
        if kind == "finePositioning":
            self._send("dock", self.client.dock())
        elif kind in ("pick", "drop"):
            load_id = str(p.get("loadId", "vessel"))
            self.loads = [{"loadId": load_id, "loadType": "vessel", "loadPosition": "top"}] \
                if kind == "pick" else []
            self._finish_action("FINISHED")
        elif kind == "waitForTrigger":
            pass                                 # ends by the instant action 'trigger'
        elif kind == "startCharging":
            if not self.docked:
                self._finish_action("FAILED", "not docked on a charger")
        elif kind == "stopCharging":
            if self.docked:
                self._send("undock", self.client.undock())
            else:
                self._finish_action("FINISHED")
        elif kind == "initPosition":
            try:
                x, y, th = (float(p["x"]) * 1000.0, float(p["y"]) * 1000.0, float(p["theta"]))
            except (KeyError, TypeError, ValueError):
                self._finish_action("FAILED", "initPosition needs numbers x, y (m), theta (rad)")
                return
            self._pending_init = (str(p.get("lastNodeId", "")) or None)
            self._send("init", self.client.set_pose(x, y, th))

    def _command_done_for_action(self, kind: str) -> None:
        st = self._running
        if kind == "dock":
            self.docked = True
            self._finish_action("FINISHED")
        elif kind == "undock":
            self.docked = False
            self._finish_action("FINISHED")
        elif kind == "init":
            self.position_initialized = True
            self._start_pose = None
            if self._pending_init:
                self.last_node_id = self._pending_init
            self._finish_action("FINISHED")
        else:
            self._finish_action("FINISHED" if st else "FAILED")

    def _poll_action(self) -> None:
        st = self._running
        if st.status != "RUNNING":                 # ended from outside (trigger, cancel)
            self._running = None
            self._force_state = True
            return
        if st.action.action_type == "startCharging":
            tel = self.client.telemetry
            if tel is not None and tel.charging_state in CHARGING_STATES:
                self._finish_action("FINISHED")
            elif self.now - self._running_since > CHARGE_WAIT_S:
                self._finish_action("FAILED", "no charging source (is the station a charger?)")

    def _finish_action(self, status: str, why: str | None = None) -> None:
        st = self._running
        self._running = None
        if st is None:
            return
        st.status, st.result = status, why
        if status == "FAILED":
            self._error("actionFailed", "WARNING", why or "action failed",
                        {"actionId": st.action.action_id})
        self._force_state = True

    # ------------------------------------------------------------------ state out
    def _node_wire(self, n: Node) -> dict[str, Any]:
        out: dict[str, Any] = {"nodeId": n.node_id, "sequenceId": n.sequence_id,
                               "released": n.released}
        if n.has_position:
            pos = {"x": n.x_mm / 1000.0, "y": n.y_mm / 1000.0, "mapId": n.map_id or self.map_id}
            if n.theta is not None:
                pos["theta"] = n.theta
            out["nodePosition"] = pos
        return out

    def _position(self) -> dict[str, Any] | None:
        tel = self.client.telemetry
        if tel is None:
            return None
        x, y, th = tel.pose
        return {"x": x / 1000.0, "y": y / 1000.0, "theta": _wrap(th), "mapId": self.map_id,
                "positionInitialized": self.position_initialized}

    def _velocity(self) -> dict[str, float]:
        moving = self._cmd is not None and self._cmd_kind in ("move", "dock", "undock")
        return {"vx": round(self.speed / 1000.0, 3) if moving else 0.0, "vy": 0.0,
                "omega": 0.0}

    def state_body(self) -> dict[str, Any]:
        tel = self.client.telemetry
        soc = tel.soc_pct if tel is not None else None
        battery: dict[str, Any] = {"batteryCharge": round(soc, 1) if soc is not None else 0.0,
                                   "charging": bool(tel is not None and
                                                    tel.charging_state in CHARGING_STATES)}
        if tel is not None:
            battery["batteryVoltage"] = tel.battery_mv / 1000.0
        body: dict[str, Any] = {
            "orderId": self.order.order_id if self.order else "",
            "orderUpdateId": self.order.order_update_id if self.order else 0,
            "lastNodeId": self.last_node_id, "lastNodeSequenceId": self.last_node_seq,
            "nodeStates": [self._node_wire(n) for n in self.nodes],
            "edgeStates": [{"edgeId": e.edge_id, "sequenceId": e.sequence_id,
                            "released": e.released} for e in self.edges],
            "driving": ((self._cmd is not None and self._cmd_kind not in ("init", "fix"))
                        or (self._stopping is not None and not self._stopping.finished)
                        or bool(tel is not None and tel.moving)),
            "paused": self.paused,
            "newBaseRequest": False,
            "actionStates": [s.as_wire() for s in self.actions.values()],
            "batteryState": battery,
            "operatingMode": "AUTOMATIC",
            "errors": list(self.errors),
            "information": list(self.information),
            "safetyState": {"eStop": "NONE", "fieldViolation": False},
            "loads": list(self.loads),
        }
        pos = self._position()
        if pos is not None:
            body["agvPosition"] = pos
            body["velocity"] = self._velocity()
        return body

    def _publish_periodic(self) -> None:
        # Every change sets _force_state; changes closer than MIN_STATE_GAP_S share a message.
        since = self.now - self._last_state_at
        if since >= self.state_period or (self._force_state and since >= MIN_STATE_GAP_S):
            self.publish("state", self.state_body())
            self._last_state_at = self.now
            self._force_state = False
        if self.now - self._last_vis_at >= self.visualization_period:
            pos = self._position()
            if pos is not None:
                self.publish("visualization", {"agvPosition": pos, "velocity": self._velocity()})
            self._last_vis_at = self.now
