"""Executor parts without the simulator: plan → actions, faults option, lane mouth, classic corners."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import pytest

from pipeless.execute.actions import PlanError, build_actions
from pipeless.execute.departure import undock_distance
from pipeless.execute.faults import FaultSpecError, parse_faults
from pipeless.planning.view import MOUTH_MM, planning_plant, tape_guards
from pipeless.model.plant import load_plant


def wp(x, y, h, t):
    return [x, y, h, t, 0.0, 0.0]


def leg(i, kind, station, wps, deps=()):
    return NS(index=i, kind=kind, task=f"t{i}", station=station, waypoints=wps, deps=list(deps))


def task(tid, kind, station, agv, start, end, piece="p", layer=0, dock=5.0, undock=5.0):
    return NS(id=tid, kind=kind, station=station, agv=agv, start=start, end=end, piece=piece, layer=layer,
              detail={"dock_s": dock, "undock_s": undock})


def simple_plan():
    a_legs = [leg(0, "move", "storage", [wp(0, 0, 0, 0), wp(500, 0, 0, 5)]),
              leg(1, "dock", "storage", [wp(500, 0, 0, 5), wp(900, 0, 0, 10)]),
              leg(2, "undock", "storage", [wp(900, 0, 0, 18), wp(500, 0, 0, 23)])]
    b_legs = [leg(0, "move", "storage", [wp(0, 900, 0, 0), wp(400, 900, 0, 20), wp(500, 500, 0, 30)],
                  deps=[NS(waypoint=1, agv="a", leg=2, reached=1)]),
              leg(1, "dock", "storage", [wp(500, 0, 0, 30), wp(900, 0, 0, 35)])]
    tasks = [task("p.L0.pickup", "pickup", "storage", "a", 5, 23),
             task("q.L0.pickup", "pickup", "storage", "b", 30, 48, piece="q")]
    routes = NS(agvs={"a": NS(legs=a_legs), "b": NS(legs=b_legs)})
    return NS(schedule=NS(tasks=tasks), routes=routes)


def test_actions_interleave_legs_and_station_tasks():
    acts = build_actions(simple_plan(), 60.0)
    assert [x.kind for x in acts["a"]] == ["move", "dock", "op", "undock"]
    assert acts["a"][2].op == "pickup" and acts["a"][2].station == "storage"
    b_move = acts["b"][0]
    assert b_move.deps[0].agv == "a" and b_move.waypoint_s[1] == pytest.approx(400.0)
    # station order: b docks at storage only after a has undocked from it
    assert acts["b"][1].after == [("a", 3)]


def test_a_gate_inside_a_dock_or_undock_gates_its_start():
    # The firmware docks and undocks in one motion that cannot be held part-way: a plan's
    # dependency at a later waypoint of such a leg must hold the leg before it starts, or
    # the AGV backs out while the AGV it waits for is still on its way past the mouth.
    plan = simple_plan()
    plan.routes.agvs["a"].legs[2].deps.append(NS(waypoint=1, agv="b", leg=0, reached=2))
    plan.routes.agvs["a"].legs[1].deps.append(NS(waypoint=1, agv="b", leg=0, reached=1))
    acts = build_actions(plan, 60.0)
    undock, dock = acts["a"][3], acts["a"][1]
    assert (undock.kind, dock.kind) == ("undock", "dock")
    assert [(d.waypoint, d.agv, d.leg, d.reached) for d in undock.deps] == [(0, "b", 0, 2)]
    assert [(d.waypoint, d.agv, d.leg, d.reached) for d in dock.deps] == [(0, "b", 0, 1)]
    # a move keeps its gates where the plan put them: the follower holds at the waypoint
    assert acts["b"][0].deps[0].waypoint == 1


def test_op_without_docking_is_a_plan_error():
    plan = simple_plan()
    plan.schedule.tasks.append(task("p.L0.mix", "mix", "mixer", "a", 40, 60))
    with pytest.raises(PlanError, match="not preceded by docking at mixer"):
        build_actions(plan, 60.0)


def test_faults_option():
    fs = parse_faults("radio-loss=0.05,latency=100ms,jitter=50ms,camera-drop=0.02,kill-link=agv2@120")
    assert (fs.radio_loss, fs.latency_s, fs.jitter_s, fs.camera_drop) == (0.05, 0.1, 0.05, 0.02)
    assert fs.kill_link == [("agv2", 120.0)]
    for bad, msg in [("radio-loss=2", "between 0 and 1"), ("latency=fast", "with its unit"), ("latency=100", "with its unit"),
                     ("jitter=-5ms", "negative"), ("kill-link=agv2@-1", "negative"),
                     ("warp=1", "unknown fault"), ("kill-link=agv2", "AGV@SECONDS"), ("loss", "KEY=VALUE"),
                     # Not numbers, and a radio too slow for any handshake (the run said "unreachable").
                     ("latency=nanms", "not a number"), ("latency=infms", "at most 1 s"), ("jitter=2s", "at most 1 s"),
                     ("kill-link=agv2@nan", "not a time"), ("kill-link=agv2@inf", "not a time")]:
        with pytest.raises(FaultSpecError, match=msg):
            parse_faults(bad)


def test_planning_view_moves_approaches_out_of_the_lane_mouth():
    plant = load_plant()
    view = planning_plant(plant)
    for name, st in plant.stations.items():
        v = view.stations[name]
        assert math.hypot(v.approach.x - st.approach.offset(-MOUTH_MM).x,
                          v.approach.y - st.approach.offset(-MOUTH_MM).y) < 1e-6
        assert v.docked_pose.x == pytest.approx(st.docked_pose.x) and v.docked_pose.y == pytest.approx(st.docked_pose.y)
        assert undock_distance(st) == pytest.approx(st.lane_mm + MOUTH_MM)
    assert all(a.battery_pct == 100.0 for a in view.agvs)
    # guards never sit on the straight lane entry
    for (x0, x1, y0, y1) in tape_guards(plant):
        for st in plant.stations.values():
            ap = st.approach
            dx, dy = (x0 + x1) / 2 - ap.x, (y0 + y1) / 2 - ap.y
            across = -dx * math.sin(ap.theta) + dy * math.cos(ap.theta)
            along = dx * math.cos(ap.theta) + dy * math.sin(ap.theta)
            if -400 < along < 0:
                assert abs(across) > st.tape_offset_mm + 30


def test_only_the_event_strategy_with_direct_agvs_plans_curves():
    import dataclasses

    from pipeless.execute.run import _curves

    plant = load_plant()
    assert _curves("event", plant) and not _curves("classic", plant)
    agvs = [dataclasses.replace(plant.agvs[0], uri="vda5050://c1@127.0.0.1:1883")] + list(plant.agvs[1:])
    assert not _curves("event", dataclasses.replace(plant, agvs=agvs))
