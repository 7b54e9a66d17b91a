"""Commands against the simulated robot (real firmware core in the loop): what the robot
actually did is checked on the simulator's ground truth, not only on the client's word."""

import math

import pytest

from pipeless.agv import CommandError
from pipeless.protocol import PARAMS


def _pose(s):
    return s.sim.robots["agv1"].pose


def test_move_ends_with_move_done_and_the_robot_really_moved(sim_session):
    s = sim_session
    c = s.client("agv1")
    p0 = _pose(s)
    cmd = s.execute(c.move(300, 150), timeout=10)
    p1 = _pose(s)
    assert cmd.event == "MOVE_DONE" and not cmd.inferred and cmd.attempts == 1
    assert abs(cmd.detail - 300) <= 5
    assert math.hypot(p1.x - p0.x, p1.y - p0.y) == pytest.approx(300, abs=15)


def test_backwards_move_and_turn(sim_session):
    s = sim_session
    c = s.client("agv1")
    p0 = _pose(s)
    s.execute(c.move(-150, 100), timeout=10)
    p1 = _pose(s)
    assert (p1.x - p0.x) * math.cos(p0.theta) + (p1.y - p0.y) * math.sin(p0.theta) < -120
    cmd = s.execute(c.turn(math.pi / 2, 100), timeout=10)
    p2 = _pose(s)
    assert cmd.event == "TURN_DONE"
    turned = (p2.theta - p1.theta + math.pi) % (2 * math.pi) - math.pi
    assert turned == pytest.approx(math.pi / 2, abs=math.radians(4))


def test_drive_then_stop(sim_session):
    s = sim_session
    c = s.client("agv1")
    p0 = _pose(s)
    s.execute(c.drive(100, 100), 2)
    s.run_for(1.0)
    assert c.telemetry.state == "DRIVE"
    s.execute(c.stop(), 2)
    s.run_for(0.5)
    p1 = _pose(s)
    moved = math.hypot(p1.x - p0.x, p1.y - p0.y)
    s.run_for(0.5)
    assert 60 < moved < 140
    assert _pose(s).x == pytest.approx(p1.x, abs=1)     # stopped stays stopped
    assert c.telemetry.state == "IDLE"


def test_param_get_set_and_out_of_range_nack(sim_session):
    s = sim_session
    c = s.client("agv1")
    # the default comes from protocol/messages.yaml through the generated firmware table
    assert s.execute(c.get_param("watchdog_ms"), 2).value == PARAMS["WATCHDOG_MS"].default == 250
    s.execute(c.set_param("WATCHDOG_MS", 800), 2)
    assert s.execute(c.get_param("WATCHDOG_MS"), 2).value == 800
    assert c.params["WATCHDOG_MS"] == 800
    with pytest.raises(ValueError, match="outside 100..10000"):
        c.set_param("WATCHDOG_MS", 5)
    with pytest.raises(ValueError, match="unknown parameter"):
        c.get_param("NOPE")
    # bypass the host-side check: the firmware itself must refuse it
    raw = c._command("SET_PARAM", param=2, value=5)
    s.wait(raw, 2)
    assert raw.status == "nacked" and raw.error == "OUT_OF_RANGE"
    with pytest.raises(CommandError, match="refused by the AGV: OUT_OF_RANGE"):
        raw.result()


def test_undock_when_not_docked_is_refused(sim_session):
    s = sim_session
    c = s.client("agv1")
    cmd = s.wait(c.undock(), 3)
    assert cmd.status == "nacked" and cmd.error == "BAD_STATE"


def test_second_motion_while_moving_is_busy_and_stop_ends_the_first(sim_session):
    s = sim_session
    c = s.client("agv1")
    first = c.move(1000, 100)
    s.run_until(lambda: first.status == "acked", 2, "first move acked")
    second = s.wait(c.move(100, 100), 2)
    assert second.error == "BUSY"
    s.execute(c.stop(), 2)
    s.wait(first, 3)
    assert first.finished and not first.ok


def test_value_errors_before_anything_is_sent(sim_session):
    c = sim_session.client("agv1")
    with pytest.raises(ValueError, match="MOVE to sim://agv1"):
        c.move(10 ** 10)
    with pytest.raises(ValueError, match="DRIVE"):
        c.drive(40000, 0)


def test_stop_cancels_a_motion_not_yet_acknowledged(sim_session):
    # Lose the MOVE on the way down: a retry after the STOP would start the robot again.
    s = sim_session
    c = s.client("agv1")
    sim = s.sim
    sim.faults.kill_link("agv1", "down")
    move = c.move(500, 150)
    s.run_for(0.1)
    sim.faults.restore_link("agv1", "down")
    stop = c.stop()
    assert move.status == "failed" and "cancelled by STOP" in move.error
    s.execute(stop, 2)
    p0 = sim.robots["agv1"].pose
    s.run_for(1.5)
    p1 = sim.robots["agv1"].pose
    assert math.hypot(p1.x - p0.x, p1.y - p0.y) < 1 and c.stats.failures == 0
    with pytest.raises(CommandError, match="cancelled by STOP"):
        move.result()


def test_set_pose_then_odometry_continues_from_it(sim_session):
    s = sim_session
    c = s.client("agv1")
    s.execute(c.set_pose(1000, -250, math.radians(90)), 2)
    s.execute(c.move(100, 150), 10)
    n = c.stats.telemetry
    s.run_until(lambda: c.stats.telemetry > n, 1, "telemetry")
    x, y, h = c.telemetry.pose
    assert x == pytest.approx(1000, abs=5) and y == pytest.approx(-150, abs=8)
    assert h == pytest.approx(math.pi / 2, abs=0.05)
    # headings are wrapped before sending: 270° goes out as -90°
    cmd = s.execute(c.set_pose(0, 0, math.radians(270)), 2)
    assert cmd.fields["heading_mrad"] == -1571
