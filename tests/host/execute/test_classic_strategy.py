"""The classic (2015) strategy's parts without the simulator: profile pieces, the gains of Garza et
al., Advanced AGV Drive Control in a Pipeless Plant, group project report, TU Dortmund, April 2015
and thresholds, the plant-wide pause, time slots and feed-forward."""

from __future__ import annotations

import math

import pytest

from pipeless.control import ClassicController, TimedPath, WheelLimiter
from pipeless.control.classic import ROTATION_DONE_RAD, TRANSLATION_DONE_MM
from pipeless.execute.actions import Action
from pipeless.execute.classic import ClassicExecutor, ClassicMove, motion_end, profile_pieces
from pipeless.execute.executor import Agent, ExecConfig
from pipeless.model.plant import load_plant

WB = 258.0


def _path(x0: float = 0.0) -> TimedPath:
    """From (x0, 0): turn in place 0 → 90° in 1 s, drive 1000 mm north in 5 s, stand 4 s."""
    samples = [(0.1 * i, x0, 0.0, math.radians(9 * i)) for i in range(11)]
    samples += [(1.0 + 0.1 * i, x0, 20.0 * i, math.pi / 2) for i in range(1, 51)]
    samples += [(6.0 + 0.5 * i, x0, 1000.0, math.pi / 2) for i in range(1, 9)]
    return TimedPath(samples)


def test_profile_pieces_split_turn_drive_wait():
    pieces = profile_pieces(_path())
    assert [p.kind for p in pieces] == ["R", "T", "W"]
    assert pieces[0].t1 == pytest.approx(1.0) and pieces[0].heading == pytest.approx(math.pi / 2)
    assert pieces[1].t0 == pytest.approx(1.0) and pieces[1].t1 == pytest.approx(6.0)
    assert motion_end(pieces) == pytest.approx(6.0)   # the rest of the window: correction time


def test_seed_thresholds_and_gains_per_millisecond():
    assert math.degrees(ROTATION_DONE_RAD) == pytest.approx(2.0) and TRANSLATION_DONE_MM == 70.0
    lim = WheelLimiter(WB, 200.0, 1e9)
    c = ClassicController([], math.radians(10.0), lim)
    left, right = c.step(0.0, (0.0, 0.0, 0.0))
    assert left == pytest.approx(-right)                       # in place
    w = (right - left) / WB
    assert w == pytest.approx(0.4 * math.radians(10.0), rel=1e-6)  # 4e-4 per ms
    c = ClassicController([(1000.0, 0.0)], None, WheelLimiter(WB, 200.0, 1e9), max_speed_mm_s=200.0)
    c.phase = "translate"
    left, right = c.step(0.0, (0.0, 0.0, 0.0))
    assert left == right == pytest.approx(200.0)               # 15e-3 per ms saturates at 200 mm/s
    c = ClassicController([(100.0, 0.0)], None, WheelLimiter(WB, 200.0, 1e9))
    c.phase = "translate"
    assert c.step(0.0, (50.0, 0.0, 0.0)) == (0.0, 0.0)          # within 7 cm: translation over
    assert c.phase == "done"


class _Journal:
    def __init__(self):
        self.records = []

    def write(self, record_type, t, **kw):
        self.records.append((record_type, t, kw))


class _Est:
    def stale(self, now):
        return False


class _Client:
    connected = True


class _Phys:
    def __init__(self, name, pose):
        self.name = name
        self._pose = pose
        self.limiter = WheelLimiter(WB, 200.0, 200.0)
        self.est = _Est()
        self.client = _Client()
        self.drives = []
        self.wheels_idle = True

    def pose(self, now):
        return self._pose

    def drive(self, now, left, right):
        self.drives.append((now, left, right))

    def halt(self, now):
        self.limiter.reset()
        self.drives.append((now, 0.0, 0.0))


def _executor(roles: dict[str, list[Action]], poses: dict[str, tuple]) -> ClassicExecutor:
    """A real ClassicExecutor on fake AGVs (no simulator, no stations)."""
    agvs = {r: _Phys(r, poses[r]) for r in roles}
    return ClassicExecutor(load_plant(None), roles, agvs, {r: r for r in roles}, None, _Journal(), ExecConfig())


def _move(role: str, path: TimedPath, start: float = 0.0) -> Action:
    a = Action("move", role, leg_index=0, station="park:x", path=path, planned_start=start,
               planned_end=start + path.duration)
    a.waypoint_s, a.waypoint_t = list(path.s), list(path.t)
    return a


def _running(ex: ClassicExecutor, role: str, now: float = 0.0) -> ClassicMove:
    agent = ex.agents[role]
    ex.start_action(agent, agent.current, now)
    return agent.follower


def test_rotation_in_the_profile_pauses_the_whole_plant():
    ex = _executor({"a": [_move("a", _path())], "b": [_move("b", _path(800.0))]},
                   {"a": (0.0, 0.0, 0.0), "b": (800.0, 0.0, math.pi / 2)})
    ma, mb = _running(ex, "a"), _running(ex, "b")
    assert ma.state == "track" and not ex.clock_paused()
    ex.run_move(ex.agents["a"], ex.agents["a"].current, 0.0)   # a: profile starts with a turn
    assert ma.corner and ma.rotating and ex.clock_paused()
    ex.advance_clock(0.5)
    assert ex.plan_clock == 0.0 and ma.tau == 0.0 and mb.tau == 0.0   # clock and profiles stand
    assert ex.rotation_pause_s == pytest.approx(0.5) and ex.rotation_pauses == 1
    # b is held still while a turns, even though its own profile would be turning too.
    ex.run_move(ex.agents["b"], ex.agents["b"].current, 0.05)
    assert ex.agents["b"].phys.drives[-1][1:] == (0.0, 0.0)
    ma.ctrl.phase = "done"     # a's P rotation reached 2°
    ex.run_move(ex.agents["a"], ex.agents["a"].current, 0.1)
    assert not ma.corner and not ex.clock_paused()
    ex.advance_clock(0.5)
    assert ex.plan_clock == pytest.approx(0.5) and ma.tau == pytest.approx(0.5)


def test_feed_forward_sends_the_profile_speed_straight():
    ex = _executor({"a": [_move("a", _path())]}, {"a": (0.0, 0.0, math.pi / 2)})
    m = _running(ex, "a")
    m.turned.add(0)                 # the turn is done
    m.tau = 3.04
    phys = ex.agents["a"].phys
    phys.limiter.reset(200.0, 200.0)
    ex.run_move(ex.agents["a"], ex.agents["a"].current, 0.0)
    _, left, right = phys.drives[-1]
    assert left == right == pytest.approx(200.0)   # 20 mm per 0.1 s, open loop, no steering


def test_final_correction_after_the_profile_and_end_of_move():
    ex = _executor({"a": [_move("a", _path())]}, {"a": (0.0, 0.0, 0.0)})
    m = _running(ex, "a")
    ex.agents["a"].phys._pose = (0.0, 990.0, math.pi / 2)   # where the profile brought it
    m.tau = 6.5                     # profile motion over at 6 s: correction time
    a = ex.agents["a"].current
    ex.run_move(ex.agents["a"], a, 0.0)
    assert m.state == "correct_end" and isinstance(m.ctrl, ClassicController)
    assert ex.reached("a", 0, len(a.waypoint_t) - 1)   # at the end for the dependency graph
    for k in range(1, 60):          # already within 7 cm and 2°: done after the stop
        ex.run_move(ex.agents["a"], a, 0.05 * k)
        if m.done:
            break
    assert m.done and a.state == "done"


def test_initial_correction_when_off_the_start_point():
    ex = _executor({"a": [_move("a", _path())]}, {"a": (-150.0, 0.0, 0.0)})
    m = _running(ex, "a")
    assert m.state == "correct_start" and m.ctrl.waypoints == [(0.0, 0.0)]
    assert not ex.reached("a", 0, 5)


def test_actions_wait_for_their_time_slot():
    dock = Action("dock", "a", leg_index=1, station="mixer", planned_start=12.0)
    ex = _executor({"a": [dock]}, {"a": (0.0, 0.0, 0.0)})
    agent = ex.agents["a"]
    assert "time slot" in ex.why_waiting(agent, dock, now=50.0)   # plant time does not count
    ex.plan_clock = 12.0
    assert ex.why_waiting(agent, dock, now=50.0) == ""


def test_correction_rotation_pauses_only_while_another_agv_follows_a_profile():
    ex = _executor({"a": [_move("a", _path())], "b": [_move("b", _path(800.0))]},
                   {"a": (0.0, 0.0, 0.0), "b": (800.0, 0.0, math.pi / 2)})
    ma, mb = _running(ex, "a"), _running(ex, "b")
    ma.state, ma.ctrl = "correct_end", ClassicController([], 1.0, ex.agents["a"].phys.limiter)
    assert ma.rotating and ex.clock_paused()        # b is feeding forward
    mb.state = "correct_end"
    assert not ex.clock_paused()                    # nobody follows a profile: no pause
    ex.paused_by = "b"                              # battery exchange: the plant pauses
    assert ex.clock_paused()
