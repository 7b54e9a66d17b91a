"""The lane approach (mouth → dock approach pose) and skipped planned waits, closed around a
small kinematic Create model with noisy, late camera fixes (test-only model).

What must hold: the AGV ends within 10 mm / 1° of the approach pose, and no cliff sensor
ever sees a tape while a wheel drives forward (in Safe mode that drops the Create to
Passive) — also after an overshoot, a lateral offset at the mouth, and a MODE_CHANGE.
"""

from __future__ import annotations

import math
import random

import pytest

from pipeless.control import FollowerConfig, Lane, MoveFollower, PoseEstimator, TimedPath, WheelLimiter
from pipeless.control.geometry import compose, pose_error, relative, wrap

WB = 258.0
APPROACH = (500.0, 200.0, math.radians(90.0))   # a lane heading +y
LANE = Lane(APPROACH, 160.0, 9.5, -100.0, 300.0)


def in_lane(dx: float, dy: float, dth_deg: float):
    """A pose given in the approach frame, in plant coordinates."""
    return compose(APPROACH, (dx, dy, math.radians(dth_deg)))


def drive(follower: MoveFollower, start, t_end=60.0, seed=1, mode_change_at=None, entry_ok=lambda t: True,
          cmd_delay=0.0):
    rng = random.Random(seed)
    x, y, th = start
    est = PoseEstimator(initial=start)
    cmd = (0.0, 0.0)
    sent = []   # (applies_at, wheel speeds): a slow radio delivers commands late
    t, pending, next_cam, next_ctrl = 0.0, [], 0.0, 0.0
    forward_on_tape = 0
    ox = oy = oth = 0.0
    while t < t_end and not follower.done:
        if abs(t / 0.2 - round(t / 0.2)) < 1e-6:
            est.on_odometry(t, ox, oy, oth)
        if t >= next_cam - 1e-9:
            z = (x + rng.gauss(0, 1.0), y + rng.gauss(0, 1.0), wrap(th + rng.gauss(0, math.radians(0.3))))
            pending.append((t + 0.12, t, z))
            next_cam += 0.1
        for item in [p for p in pending if p[0] <= t]:
            est.on_camera(item[1], item[2])
            pending.remove(item)
        if mode_change_at is not None and t >= mode_change_at:
            follower.on_mode_change(t)
            mode_change_at = None
        if t >= next_ctrl - 1e-9:
            want = follower.step(t, est.pose(t), entry_ok=entry_ok(t))
            est.on_command(t, *want)
            sent.append((t + cmd_delay * (0.5 + rng.random()), want))
            next_ctrl += 0.05
        while sent and sent[0][0] <= t:
            cmd = sent.pop(0)[1]
        l, r = round(cmd[0]) * 1.01, round(cmd[1]) * 0.99   # uncalibrated wheels
        v, w = (l + r) / 2, (r - l) / WB
        x += v * 0.01 * math.cos(th)
        y += v * 0.01 * math.sin(th)
        th = wrap(th + w * 0.01)
        vo, wo = (round(cmd[0]) + round(cmd[1])) / 2, (round(cmd[1]) - round(cmd[0])) / WB
        ox += vo * 0.01 * math.cos(oth)
        oy += vo * 0.01 * math.sin(oth)
        oth = wrap(oth + wo * 0.01)
        if (cmd[0] > 0 or cmd[1] > 0) and LANE.on_tape(relative(APPROACH, (x, y, th)), 0.0):
            forward_on_tape += 1
        t = round(t + 0.01, 6)
    return (x, y, th), t, forward_on_tape


def lane_follower(start, cfg=None):
    return MoveFollower(TimedPath([(0.0, *start)]), WheelLimiter(WB, 200.0, 200.0), cfg or FollowerConfig(),
                        lane=LANE)


@pytest.mark.parametrize("start", [(-300, -18, -3.0), (-300, 15, 6.0), (-310, 4, -40.0), (-280, -2, 25.0)])
def test_from_the_mouth_reaches_the_approach_pose_without_touching_a_tape(start):
    p0 = in_lane(*start)
    f = lane_follower(p0)
    pose, t, on_tape = drive(f, p0)
    pos, head = pose_error(pose, APPROACH)
    assert f.done and f.within_tolerance, (f.state, f.lane_phase)
    assert pos <= 10.0 and math.degrees(head) <= 1.0, (pos, math.degrees(head))
    assert on_tape == 0
    assert t < 15.0, t


@pytest.mark.parametrize("start", [(-300, -28, 3.0), (-300, 17, -5.0)])
def test_a_slow_radio_still_keeps_the_sensors_off_the_tapes(start):
    """Commands arrive 50-150 ms late (the faults demo's radio); large lateral error at the mouth."""
    p0 = in_lane(*start)
    cfg = FollowerConfig(lane_speed_mm_s=100.0, lane_slow_mm_s=45.0, lane_max_turn_rad_s=0.3)  # as _for_link softens
    f = lane_follower(p0, cfg)
    pose, t, on_tape = drive(f, p0, cmd_delay=0.1, seed=4)
    pos, head = pose_error(pose, APPROACH)
    assert on_tape == 0
    assert f.done and pos <= 10.0 and math.degrees(head) <= 1.0, (pos, math.degrees(head), f.lane_phase)


def test_overshoot_is_backed_out_straight_not_turned():
    """22 mm past the approach pose and 7 mm aside: turning to face the goal (the old
    final approach) would swing a side sensor onto the tape."""
    p0 = in_lane(22.0, 7.0, 1.0)
    f = lane_follower(p0)
    f.lane_phase = "straight"
    pose, t, on_tape = drive(f, p0)
    pos, head = pose_error(pose, APPROACH)
    assert f.done and pos <= 10.0 and math.degrees(head) <= 1.0, (pos, math.degrees(head))
    assert on_tape == 0


def test_mode_change_in_the_lane_backs_off_and_drives_in_again():
    p0 = in_lane(-300, 3, 0.0)
    f = lane_follower(p0)
    pose, t, on_tape = drive(f, p0, mode_change_at=2.0)
    assert f.mode_changes == 1 and f.done and f.within_tolerance
    assert pose_error(pose, APPROACH)[0] <= 10.0 and on_tape == 0


def test_waits_at_the_mouth_until_the_lane_is_free():
    p0 = in_lane(-300, 0, 0.0)
    f = lane_follower(p0)
    pose, t, _ = drive(f, p0, t_end=5.0, entry_ok=lambda t: False)
    assert not f.done and relative(APPROACH, pose)[0] < -290.0   # still at the mouth
    f2 = lane_follower(p0)
    pose, t, _ = drive(f2, p0, entry_ok=lambda t: t > 5.0)
    assert f2.done and t > 5.0 and pose_error(pose, APPROACH)[0] <= 10.0


def test_lane_turn_safety_geometry():
    # On the approach pose a small turn is safe; an 18° one puts a side sensor on a tape.
    assert LANE.turn_safe((0.0, 0.0, 0.0), math.radians(3.0), 4.0)
    assert not LANE.turn_safe((0.0, 4.0, 0.0), math.radians(18.0), 0.0)
    # At the mouth any turn is safe: the tapes start 200 mm ahead.
    assert LANE.turn_safe((-300.0, 0.0, 0.0), math.pi, 4.0)


def test_planned_waits_are_skipped_but_not_past_a_hold():
    # 600 mm in 4 s, a 10 s planned wait, 600 mm more in 4 s, 6 s trailing wait.
    pts = [(0.4 * i, 60.0 * i, 0.0, 0.0) for i in range(11)]
    pts += [(14.0 + 0.4 * i, 600.0 + 60.0 * i, 0.0, 0.0) for i in range(11)]
    pts.append((24.0, 1200.0, 0.0, 0.0))
    path = TimedPath(pts)
    assert path.idle_end(5.0) == pytest.approx(14.0) and path.idle_end(2.0) == 2.0
    assert path.idle_end(20.0) == pytest.approx(24.0)
    cfg = FollowerConfig(pos_tol_mm=40.0, heading_tol_rad=math.radians(5.0), settle_s=0.0)
    f = MoveFollower(path, WheelLimiter(WB), cfg)
    start = (0.0, 0.0, 0.0)
    pose, t, _ = drive(f, start, t_end=40.0)
    assert f.done and pose_error(pose, path.end)[0] <= 40.0
    assert t < 14.0, t                      # both waits skipped (planned: 24 s)
    assert f.idle_skipped_s > 12.0
    # A dependency hold inside the wait (plan time 8 s) is respected: tau stops there.
    f2 = MoveFollower(path, WheelLimiter(WB), cfg)
    tt, x = 0.0, 0.0
    while tt < 12.0:
        cmd = f2.step(tt, (x, 0.0, 0.0), hold_tau=8.0)
        x += (cmd[0] + cmd[1]) / 2 * 0.05
        tt += 0.05
    assert f2.state == "track" and f2.tau <= 8.0 + 1e-9 and x <= 600.0 + 15.0
