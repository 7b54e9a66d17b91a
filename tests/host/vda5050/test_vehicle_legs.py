"""How the vehicle bridge drives an order's legs, in simulated time: the real firmware and
Create model on one simulated plant (its floor has the dock lanes' tape, so a robot whose
cliff sensors cross it is stopped as on the real plant), the plant camera's real
localizer correcting the odometry, and orders handed to the bridge as a broker would."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

from pipeless.model.create import HANDOVER_HEADING_TOL_DEG, HANDOVER_POS_TOL_MM
from pipeless.model.pose import Pose
from pipeless.model.plant import load_plant
from pipeless.session import Session
from pipeless.vda5050.bridge import SimCameraFixes
from pipeless.vda5050.factsheet import factsheet
from pipeless.vda5050.tape_sweep import plant_tapes
from pipeless.vda5050.vehicle import VehicleBridge

SERIAL = "legs"


class Bench:
    """One bridge on sim://agv1, started at `start` (x, y, theta) on the default plant."""

    def __init__(self, start: tuple[float, float, float], camera: bool = True,
                 tapes: bool = True) -> None:
        base = load_plant()
        spec = replace(base.agv("agv1"), start=Pose(*start), start_docked=None)
        self.plant = replace(base, agvs=[spec])
        self.session = Session(["sim://agv1"], plant=self.plant, seed=3)
        self.session.connect()
        self.cam = SimCameraFixes(self.session.sim, self.plant, "agv1", spec.robot_id, 3) \
            if camera else None
        self.commands: list[tuple[str, dict]] = []
        client = self.session.client()
        real_command = client._command

        def command(name, **kw):
            self.commands.append((name, kw))
            return real_command(name, **kw)

        client._command = command
        lim = self.plant.limits
        self.bridge = VehicleBridge(
            client, lambda *a: None, manufacturer="pipeless", serial=SERIAL,
            map_id=self.plant.name,
            factsheet=lambda: factsheet(self.bridge.headers, 0.0, "create1", lim, None, 1.0),
            speed_mm_s=lim.speed_mm_s, accel_mm_s2=lim.accel_mm_s2, start_pose=start,
            fix=(lambda: self.cam.latest) if camera else None,
            tapes=plant_tapes(self.plant) if tapes else ())
        self.inbox: list = []
        self.session.add_hook(self._hook)
        self.run_until(lambda: self.bridge.position_initialized, 5.0)

    def _hook(self, now: float) -> None:
        if self.cam is not None:
            self.cam.step(now)
        inbox, self.inbox = self.inbox, []
        self.bridge.step(now, now, inbox)

    def order(self, order_id: str, nodes: list[tuple]) -> None:
        """nodes: (nodeId, x_mm, y_mm, theta or None, actions), all released."""
        out_nodes, out_edges = [], []
        for i, (nid, x, y, th, actions) in enumerate(nodes):
            pos = {"x": x / 1000, "y": y / 1000, "mapId": self.plant.name}
            if th is not None:
                pos["theta"] = th
            out_nodes.append({"nodeId": nid, "sequenceId": 2 * i, "released": True,
                              "nodePosition": pos, "actions": actions})
            if i:
                out_edges.append({"edgeId": f"e{i}", "sequenceId": 2 * i - 1, "released": True,
                                  "startNodeId": nodes[i - 1][0], "endNodeId": nid,
                                  "actions": []})
        doc = {"headerId": 1, "timestamp": "2026-12-21T12:00:00.000Z", "version": "2.1.0",
               "manufacturer": "pipeless", "serialNumber": SERIAL, "orderId": order_id,
               "orderUpdateId": 0, "nodes": out_nodes, "edges": out_edges}
        self.inbox.append((f"uagv/v2/pipeless/{SERIAL}/order", json.dumps(doc).encode(), False))

    def run_until(self, done, limit_s: float) -> None:
        t0 = self.session.now
        while not done():
            assert self.session.now - t0 < limit_s, (
                f"not done within {limit_s} s of plant time; errors {self.bridge.errors}, "
                f"last node {self.bridge.last_node_id!r}")
            self.session.tick()

    def truth(self) -> tuple[float, float, float]:
        p = self.session.sim.robots["agv1"].pose
        return p.x, p.y, p.theta

    def close(self) -> None:
        self.session.close()


def _lane(station, pose) -> tuple[float, float, float]:
    """(along, lateral, heading error) of pose in the station's lane frame."""
    ap = station.approach
    c, s = math.cos(ap.theta), math.sin(ap.theta)
    dx, dy = pose[0] - ap.x, pose[1] - ap.y
    return dx * c + dy * s, -dx * s + dy * c, (pose[2] - ap.theta + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("station, along, lateral", [
    ("storage", -320.0, -34.0),     # a transit that ended beside the lane axis in its mouth
    ("mixer", -60.0, 7.0),          # a leg tried again from part-way into the lane
])
def test_dock_enters_the_lane_along_its_axis(station, along, lateral):
    """From a mouth missed sideways (as the multi-process run's second storage dock was)
    or from part-way in: the bridge gets onto the lane axis where turning is safe, drives
    straight in, reaches the approach node within the hand-over tolerance and docks, never
    turning between the tapes (its cliff sensors over the tape would end the move with
    MODE_CHANGE and fail the dock)."""
    st = load_plant().stations[station]
    ap = st.approach
    mouth = ap.offset(along, lateral)
    bench = Bench((mouth.x, mouth.y, ap.theta))
    try:
        dock = {"actionId": "dock-1", "actionType": "finePositioning", "blockingType": "HARD",
                "actionParameters": [{"key": "stationName", "value": station}]}
        bench.order("o1", [("here", mouth.x, mouth.y, None, []),
                           (station, ap.x, ap.y, ap.theta, [dock])])
        poses = []
        handover = []

        def done():
            along, lateral, dth = _lane(st, bench.truth())
            if bench.bridge._running is not None and not handover:
                handover.append((along, lateral, dth))       # finePositioning has started
            if not handover:
                poses.append((along, lateral, dth))
            st_ = bench.bridge.actions.get("dock-1")
            return st_ is not None and st_.status in ("FINISHED", "FAILED")

        bench.run_until(done, 90.0)
        assert bench.bridge.actions["dock-1"].status == "FINISHED", bench.bridge.errors
        assert bench.session.sim.robots["agv1"].docked_at == station
        along, lateral, dth = handover[0]
        assert math.hypot(along, lateral) <= HANDOVER_POS_TOL_MM, handover
        assert abs(math.degrees(dth)) <= HANDOVER_HEADING_TOL_DEG, handover
        assert not bench.bridge.errors, bench.bridge.errors
        # Up to the hand-over, between the tapes (which begin 100 mm before the approach
        # pose; the front cliff sensors are 147 mm ahead of the centre) it only drove along
        # the axis.
        inside = [(a, lat, d) for a, lat, d in poses if a > -260.0 and abs(lat) < 200.0]
        assert inside and all(abs(lat) < 10.0 and abs(math.degrees(d)) < 5.0
                              for a, lat, d in inside), [p for p in inside if abs(p[1]) >= 10 or abs(math.degrees(p[2])) >= 5][:5]
    finally:
        bench.close()


def test_nodes_on_a_straight_run_are_driven_through():
    """Released nodes on one straight run (a master keeps them where others wait for the
    vehicle to get) are passed in one MOVE, each reported reached as the robot gets past
    it, in order; the node with a theta at the end is stopped at and turned to."""
    x0, y0 = -200.0, -500.0
    bench = Bench((x0, y0, 0.0), camera=False)
    try:
        xs = [x0 + 150.0 * k for k in range(1, 5)]
        nodes = [("n0", x0, y0, None, [])] + [(f"n{k}", x, y0 + (2.0 if k == 2 else 0.0), None, [])
                                              for k, x in enumerate(xs[:-1], 1)]
        nodes.append(("n4", xs[-1], y0, math.pi / 2, []))
        bench.order("straight", nodes)
        seen: list[tuple[str, float]] = []

        def done():
            if not seen or seen[-1][0] != bench.bridge.last_node_id:
                seen.append((bench.bridge.last_node_id, bench.truth()[0]))
            return bench.bridge.last_node_id == "n4"

        bench.run_until(done, 30.0)
        moves = [kw for name, kw in bench.commands if name == "MOVE"]
        assert len(moves) == 1 and abs(moves[0]["distance_mm"] - 600) <= 10, moves
        assert [n for n, _ in seen if n] == ["n0", "n1", "n2", "n3", "n4"], seen
        # n1..n3 reported as it passed them: never before, and late by no more than the
        # telemetry's age (its poll period and the link) at 200 mm/s
        for (name, x), want in zip(seen[2:5], xs[:3]):
            assert want - 10.0 <= x <= want + 100.0, seen
        assert abs(bench.truth()[2] - math.pi / 2) < 0.05    # ALIGN_RAD and the turn's own error
    finally:
        bench.close()


def test_the_sweep_check_sees_the_turn_that_stopped_the_create():
    """The turn of the multi-process run's failure (MODE_CHANGE three times at the same
    corner): from that pose its sweep brings the front-left sensor onto the tape, and
    backing off 60 mm along the heading clears it; a turn in open floor needs none."""
    from pipeless.vda5050.tape_sweep import back_off_for_turn, turn_sweeps_tape

    tapes = plant_tapes(load_plant())
    pose = (109.44, 1058.97, 1.13686)
    assert turn_sweeps_tape(pose, 2.478, tapes)
    assert turn_sweeps_tape(pose, 2.478 - 2 * math.pi, tapes)   # the other way round too
    back = back_off_for_turn(pose, (-30.0, 980.0), None, tapes)
    assert back is not None and 0 < back <= 100
    x, y, th = pose
    bx, by = x - back * math.cos(th), y - back * math.sin(th)
    angle = math.atan2(980.0 - by, -30.0 - bx) - th
    assert not turn_sweeps_tape((bx, by, th), (angle + math.pi) % (2 * math.pi) - math.pi, tapes)
    assert back_off_for_turn((0.0, 0.0, 0.0), (500.0, 500.0), None, tapes) == 0.0


def test_from_that_corner_the_bridge_docks_at_fill_rb():
    """At that corner, 220 mm below fill_rb's lane, the bridge (with the plant's tapes, so it
    backs off before any turn whose sweep would touch one) gets onto the lane axis, enters
    and docks with no MODE_CHANGE."""
    ap = load_plant().stations["fill_rb"].approach
    corner = (109.4, 1059.0, 1.137)
    bench = Bench(corner)
    try:
        dock = {"actionId": "dock-1", "actionType": "finePositioning", "blockingType": "HARD",
                "actionParameters": [{"key": "stationName", "value": "fill_rb"}]}
        bench.order("o1", [("corner", corner[0], corner[1], None, []),
                           ("fill_rb", ap.x, ap.y, ap.theta, [dock])])

        def done():
            a = bench.bridge.actions.get("dock-1")
            return (a is not None and a.status in ("FINISHED", "FAILED")) or bench.bridge.errors

        bench.run_until(done, 120.0)
        assert bench.bridge.actions["dock-1"].status == "FINISHED", bench.bridge.errors
        assert bench.session.sim.robots["agv1"].docked_at == "fill_rb"
        assert not bench.bridge.errors, bench.bridge.errors
    finally:
        bench.close()
