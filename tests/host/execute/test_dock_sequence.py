"""The one dock and undock sequence (execute/dock_sequence.py) that the executor and the
battery exchange run: DOCK only once the stop has reached the firmware, a failed
dock backed out and approached again up to the attempt limit, an undocking stopped on the
way finished from where the AGV stands, every outcome journaled."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from pipeless.control import FollowerConfig
from pipeless.control.limits import WheelLimiter
from pipeless.execute import exchange, executor
from pipeless.execute.departure import undock_distance
from pipeless.execute.dock_sequence import DockSequence, UndockSequence, dock_max_mm
from pipeless.model.plant import load_plant


@pytest.fixture(scope="module")
def station():
    return load_plant(None).stations["mixer"]


class Journal:
    def __init__(self) -> None:
        self.records: list[tuple[str, float, dict]] = []

    def write(self, kind: str, t: float, **fields) -> None:
        self.records.append((kind, t, fields))

    def codes(self) -> list[str]:
        return [f["code"] for kind, _, f in self.records if kind == "event"]


class Robot:
    """An AgvRuntime stand-in: records commands, integrates its wheel speeds exactly."""

    def __init__(self, pose) -> None:
        self.name = "agv1"
        self.docked_at = None
        self.stop_delivered = True
        self.limiter = WheelLimiter()
        self.x, self.y, self.th = pose
        self.sent: list[tuple[str, dict]] = []
        self.wheels = (0.0, 0.0)
        self.t = None

    def pose(self, now):
        return (self.x, self.y, self.th)

    def command(self, name, **kw):
        self.sent.append((name, kw))
        return SimpleNamespace(finished=False, ok=False, event=None, error=None, detail=0)

    def back_out(self, distance_mm):
        return self.command("UNDOCK", distance_mm=distance_mm)

    def drive(self, now, left, right):
        if self.t is not None:
            dt = now - self.t
            v, w = (self.wheels[0] + self.wheels[1]) / 2, (self.wheels[1] - self.wheels[0]) / self.limiter.wheelbase_mm
            self.x += v * math.cos(self.th) * dt
            self.y += v * math.sin(self.th) * dt
            self.th += w * dt
        self.t, self.wheels = now, (left, right)

    def halt(self, now):
        self.drive(now, 0.0, 0.0)


def _finish(cmd, ok=True, event=None, error=None):
    cmd.finished, cmd.ok, cmd.event, cmd.error = True, ok, event, error


def _approach(st):
    return (st.approach.x, st.approach.y, st.approach.theta)


def test_dock_goes_out_once_the_stop_is_delivered_and_ends_docked(station):
    rt, j = Robot(_approach(station)), Journal()
    rt.stop_delivered = False
    seq = DockSequence(rt, station, j, 0.0, follower_cfg=FollowerConfig)
    seq.step(0.5)
    assert rt.sent == []                       # BUSY otherwise: the firmware still drives
    rt.stop_delivered = True
    seq.step(0.6)
    assert rt.sent == [("DOCK", {"max_distance_mm": dock_max_mm(station)})]
    _finish(seq.cmd)
    seq.step(0.7)
    assert seq.done and seq.ok and rt.docked_at == "mixer"
    assert j.codes() == ["DOCKED"]


def test_dock_is_sent_anyway_when_the_stop_is_not_acknowledged(station):
    rt = Robot(_approach(station))
    rt.stop_delivered = False
    seq = DockSequence(rt, station, Journal(), 10.0, follower_cfg=FollowerConfig, max_mm=999.0)
    seq.step(11.0)
    assert rt.sent == []
    seq.step(12.5)
    assert rt.sent == [("DOCK", {"max_distance_mm": 999.0})]


def test_failed_dock_backs_out_approaches_again_and_docks(station):
    ap = station.approach
    inside = (ap.x + 120 * math.cos(ap.theta), ap.y + 120 * math.sin(ap.theta), ap.theta)
    rt, j = Robot(inside), Journal()
    handovers = []
    seq = DockSequence(rt, station, j, 0.0, follower_cfg=FollowerConfig,
                       on_handover=lambda t, attempt: handovers.append((attempt, rt.pose(t))))
    _finish(seq.cmd, ok=False, event="DOCK_FAILED")
    seq.step(0.1)
    name, kw = rt.sent[-1]
    assert (name, kw["distance_mm"], kw["speed_mm_s"]) == ("MOVE", pytest.approx(-180.0), 80.0)
    # The reverse took it back to the approach pose (the firmware's closed-loop MOVE).
    rt.x, rt.y = ap.x - 60 * math.cos(ap.theta), ap.y - 60 * math.sin(ap.theta)
    _finish(seq.cmd)
    t = 0.2
    while not handovers and t < 120.0:
        seq.step(t)
        t += 0.05
    assert handovers, "the lane approach did not end"
    attempt, pose = handovers[0]
    assert attempt == 2
    assert math.hypot(pose[0] - ap.x, pose[1] - ap.y) <= FollowerConfig().pos_tol_mm
    seq.step(t)
    assert rt.sent[-1][0] == "DOCK"
    _finish(seq.cmd)
    seq.step(t + 0.1)
    assert seq.ok and seq.attempts == 2
    assert j.codes() == ["DOCK_FAILED", "DOCKED"]
    assert j.records[0][2]["attempt"] == 1


def test_dock_gives_up_after_its_attempts_with_the_reason(station):
    rt, j = Robot(_approach(station)), Journal()
    seq = DockSequence(rt, station, j, 0.0, follower_cfg=FollowerConfig, max_attempts=1)
    _finish(seq.cmd, ok=False, error="NACK BUSY")
    seq.step(0.1)
    assert seq.done and not seq.ok and rt.docked_at is None
    assert "docking at mixer failed 1 times (last: NACK BUSY)" in seq.error
    assert j.codes() == ["DOCK_FAILED"]


def test_undock_stopped_by_the_watchdog_finishes_from_where_it_stands(station):
    d = station.docked_pose
    rt, j = Robot((d.x, d.y, d.theta)), Journal()
    rt.docked_at = "mixer"
    seq = UndockSequence(rt, station, j, 0.0)
    assert rt.sent == [("UNDOCK", {"distance_mm": undock_distance(station)})]
    _finish(seq.cmd, ok=False, event="WATCHDOG_STOP")
    seq.step(0.1)
    assert rt.sent[-1][0] == "UNDOCK" and 0 < rt.sent[-1][1]["distance_mm"] <= undock_distance(station)
    assert j.codes() == ["UNDOCK_RETRY"]
    _finish(seq.cmd)
    seq.step(0.2)
    assert seq.ok and rt.docked_at is None
    assert j.codes() == ["UNDOCK_RETRY", "UNDOCKED"]


def test_undock_refused_ends_with_the_reason(station):
    rt, j = Robot(_approach(station)), Journal()
    seq = UndockSequence(rt, station, j, 0.0, distance_mm=300.0)
    assert rt.sent == [("UNDOCK", {"distance_mm": 300.0})]
    _finish(seq.cmd, ok=False, event="BUMP", error="NACK BAD_STATE")
    seq.step(0.1)
    assert seq.done and not seq.ok
    assert seq.error == "undocking from mixer failed: NACK BAD_STATE"


def test_executor_and_exchange_dock_through_the_sequence():
    # None of them sends DOCK or backs out of a lane by itself any more.
    import inspect
    for mod in (executor, exchange):
        src = inspect.getsource(mod)
        assert "DockSequence(" in src
        assert '"DOCK"' not in src and ".back_out(" not in src, mod.__name__
