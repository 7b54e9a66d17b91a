"""The time budget (execute/time_budget.py) from a hand-made journal: per AGV it partitions
the makespan, and the critical path follows the AGV a wait was for."""

from __future__ import annotations

import pytest

from pipeless.execute.time_budget import time_budget


def _act(t, agv, activity, on=None):
    return {"type": "event", "t": t, "agv": agv, "code": "ACTIVITY", "activity": activity, "role": agv, "on": on}


# agv1 drives 0–10, docks 10–15, waits for agv2 (which holds the station) 15–30, works 30–50,
# then waits for its piece to harden (stored by agv2 at 52) until 82, picks up 82–90, idle.
# agv2 drives 0–12, works at the station 12–30, drives 30–50, stores 50–52, idle after.
RECORDS = [
    _act(0.0, "agv1", "driving"), _act(0.0, "agv2", "driving"),
    _act(10.0, "agv1", "docking"), _act(12.0, "agv2", "station"),
    _act(15.0, "agv1", "waiting_station", on="agv2"),
    _act(30.0, "agv1", "station"), _act(30.0, "agv2", "driving"),
    _act(50.0, "agv1", "waiting_hardening"), _act(50.0, "agv2", "station"),
    {"type": "task_end", "t": 52.0, "task": "p.L0.store", "op": "store", "piece": "p", "layer": 0,
     "agv": "agv2", "ok": True},
    {"type": "layer_done", "t": 52.0, "piece": "p", "layer": 0},
    _act(52.0, "agv2", "idle"),
    {"type": "task_start", "t": 82.0, "task": "p.L1.pickup", "op": "pickup", "piece": "p", "layer": 1, "agv": "agv1"},
    _act(82.0, "agv1", "station"), _act(90.0, "agv1", "idle"),
]


def test_each_agv_budget_adds_up_to_the_makespan():
    b = time_budget(RECORDS, 0.0, 90.0)
    assert b["makespan_s"] == 90.0
    for agv, d in b["agvs"].items():
        assert sum(d.values()) == pytest.approx(90.0, abs=0.1), agv
    assert b["agvs"]["agv1"] == {"driving": 10.0, "docking": 5.0, "station": 28.0, "waiting_station": 15.0,
                                 "waiting_agv": 0.0, "waiting_hardening": 32.0, "waiting_battery": 0.0,
                                 "idle": 0.0}
    assert b["agvs"]["agv2"]["idle"] == 38.0 and b["agvs"]["agv2"]["station"] == 20.0


def test_the_critical_path_follows_the_hardening_and_the_agv_waited_for():
    b = time_budget(RECORDS, 0.0, 90.0)
    segs = b["critical_path_segments"]
    # Back from 90: agv1's pick-up, then the hardening since agv2 stored the layer at 52;
    # from there the path is agv2's store, drive and station work (which agv1's wait at
    # 15–30 was for) and its first drive.
    assert segs == [[0.0, 12.0, "driving", "agv2"], [12.0, 30.0, "station", "agv2"],
                    [30.0, 50.0, "driving", "agv2"], [50.0, 52.0, "station", "agv2"],
                    [52.0, 82.0, "waiting_hardening", "agv1"], [82.0, 90.0, "station", "agv1"]]
    assert sum(b["critical_path"].values()) == pytest.approx(90.0, abs=0.1)


def test_an_agv_without_activity_events_before_its_first_is_idle():
    b = time_budget([_act(5.0, "agv1", "driving")], 0.0, 10.0)
    assert b["agvs"]["agv1"]["idle"] == 5.0 and b["agvs"]["agv1"]["driving"] == 5.0
