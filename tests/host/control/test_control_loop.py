"""Controllers and estimator closed around a small kinematic robot model (test-only).

The model: differential drive, wheel speeds quantized to 1 mm/s and scaled by a per-wheel
calibration error; odometry reported every 0.2 s with Gaussian drift; camera fixes with
noise, a capture-to-delivery latency and dropouts.
"""

from __future__ import annotations

import math
import random

import pytest

from pipeless.control import (ClassicController, FollowerConfig, MoveFollower, PoseEstimator,
                              TimedPath, WheelLimiter, pose_error, wrap)
from pipeless.control.estimator import FirmwareClock

WB = 258.0


class Robot:
    def __init__(self, pose, rng, scale=(1.01, 0.99)):
        self.x, self.y, self.th = pose
        self.rng = rng
        self.scale = scale
        self.cmd = (0.0, 0.0)
        # odometry frame = starts at the origin, drifts with noise
        self.ox = self.oy = self.oth = 0.0

    def step(self, dt):
        l, r = (round(c) for c in self.cmd)
        l *= self.scale[0]
        r *= self.scale[1]
        v, w = (l + r) / 2, (r - l) / WB
        self.x += v * dt * math.cos(self.th)
        self.y += v * dt * math.sin(self.th)
        self.th = wrap(self.th + w * dt)
        # the firmware believes nominal wheel speeds, plus a little noise
        lo, ro = round(self.cmd[0]), round(self.cmd[1])
        vo, wo = (lo + ro) / 2, (ro - lo) / WB
        wo += self.rng.gauss(0, 0.002)
        self.ox += vo * dt * math.cos(self.oth)
        self.oy += vo * dt * math.sin(self.oth)
        self.oth = wrap(self.oth + wo * dt)

    @property
    def pose(self):
        return (self.x, self.y, self.th)


def run_loop(robot, est, controller_step, t_end, rng, cam_sigma=(1.0, math.radians(0.3)),
             cam_period=0.1, cam_latency=0.12, drop=0.0, dt=0.01, ctrl_period=0.05):
    t = 0.0
    pending = []  # (deliver_at, capture_t, pose)
    next_cam = next_odo = next_ctrl = 0.0
    trace = []
    while t < t_end:
        if t >= next_odo - 1e-9:
            est.on_odometry(t, robot.ox, robot.oy, robot.oth)
            next_odo += 0.2
        if t >= next_cam - 1e-9:
            if rng.random() >= drop:
                z = (robot.x + rng.gauss(0, cam_sigma[0]), robot.y + rng.gauss(0, cam_sigma[0]),
                     wrap(robot.th + rng.gauss(0, cam_sigma[1])))
                pending.append((t + cam_latency, t, z))
            next_cam += cam_period
        for item in [p for p in pending if p[0] <= t]:
            est.on_camera(item[1], item[2])
            pending.remove(item)
        if t >= next_ctrl - 1e-9:
            p = est.pose(t)
            if p is not None:
                res = controller_step(t, p)
                if res is None:
                    return t, trace
                robot.cmd = res
                est.on_command(t, *res)
            next_ctrl += ctrl_period
        robot.step(dt)
        trace.append((t, robot.pose, robot.cmd))
        t += dt
    return t, trace


def curved_path(start, t_speed=150.0):
    # A quarter-circle left turn of radius 600 mm then a straight 400 mm, at ~150 mm/s.
    pts = []
    R = 600.0
    x0, y0, th0 = start
    T1 = (math.pi / 2 * R) / t_speed
    n = 60
    for i in range(n + 1):
        a = (math.pi / 2) * i / n
        pts.append((T1 * i / n, x0 + R * math.sin(a), y0 + R * (1 - math.cos(a)), th0 + a))
    x1, y1 = x0 + R, y0 + R
    T2 = 400.0 / t_speed
    for i in range(1, 21):
        pts.append((T1 + T2 * i / 20, x1, y1 + 400.0 * i / 20, math.pi / 2))
    # a 1 s ramp down/up is absent on purpose: the limiter must cope with the jump
    return TimedPath(pts)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_follower_reaches_approach_pose_within_10mm_1deg(seed):
    rng = random.Random(seed)
    start = (0.0, 0.0, 0.0)
    path = curved_path(start)
    robot = Robot((5.0, -8.0, math.radians(2.0)), rng)
    est = PoseEstimator(initial=robot.pose)
    lim = WheelLimiter(WB, 200.0, 200.0)
    f = MoveFollower(path, lim)
    speeds = []

    def step(t, p):
        if f.done:
            return None
        cmd = f.step(t, p)
        speeds.append(cmd)
        return cmd

    t, trace = run_loop(robot, est, step, 60.0, rng)
    assert f.done, f"follower never finished (state {f.state})"
    pos, head = pose_error(robot.pose, path.end)
    assert pos <= 10.0 and math.degrees(head) <= 1.0, (pos, math.degrees(head))
    assert f.within_tolerance
    assert max(max(abs(l), abs(r)) for l, r in speeds) <= 200.0 + 1e-6
    # acceleration limit between consecutive 50 ms commands
    for (l0, r0), (l1, r1) in zip(speeds, speeds[1:]):
        assert abs(l1 - l0) <= 200.0 * 0.05 + 1e-6 and abs(r1 - r0) <= 200.0 * 0.05 + 1e-6
    # it turned while moving: some commands have both wheels forward at different speeds
    assert any(l > 20 and r > 20 and abs(r - l) > 10 for l, r in speeds)
    # it took about the planned time (not a stop-and-turn crawl)
    assert t < path.duration + 15.0


def test_follower_lateral_offset_at_goal_is_corrected():
    """Ends the path 25 mm beside the goal, heading right: FINAL must fix it (may reverse)."""
    rng = random.Random(7)
    path = TimedPath([(0, 0, 0, 0), (4, 600, 0, 0)])
    robot = Robot((0.0, 25.0, 0.0), rng, scale=(1.0, 1.0))
    est = PoseEstimator(initial=robot.pose)
    f = MoveFollower(path, WheelLimiter(WB), FollowerConfig(k_y=0.0, k_theta=0.0))  # no lateral fix while tracking

    def step(t, p):
        return None if f.done else f.step(t, p)

    run_loop(robot, est, step, 60.0, rng)
    pos, head = pose_error(robot.pose, path.end)
    assert f.done and pos <= 10.0 and math.degrees(head) <= 1.0, (pos, math.degrees(head), f.state)


def test_hold_point_stops_before_it_and_resumes():
    rng = random.Random(3)
    path = TimedPath([(0, 0, 0, 0), (10, 1500, 0, 0)])
    robot = Robot((0.0, 0.0, 0.0), rng, scale=(1.0, 1.0))
    est = PoseEstimator(initial=robot.pose)
    f = MoveFollower(path, WheelLimiter(WB))
    hold = {"s": 600.0}
    max_x_while_held = []

    def step(t, p):
        if t > 12.0:
            hold["s"] = None  # the dependency is met at t = 12 s
        elif t > 8.0:
            max_x_while_held.append(robot.x)
        return None if f.done else f.step(t, p, hold_s=hold["s"])

    run_loop(robot, est, step, 40.0, rng)
    assert max(max_x_while_held) <= 600.0 + 15.0  # stopped at the hold point (small overshoot)
    assert min(max_x_while_held) >= 500.0        # ... and close to it, not far before
    assert f.done and pose_error(robot.pose, path.end)[0] <= 10.0


def test_estimator_latency_compensation_beats_naive():
    """Camera fixes 150 ms old while driving at 200 mm/s: applying them as 'now' is off by ~30 mm."""
    rng = random.Random(11)
    robot = Robot((0.0, 0.0, 0.0), rng, scale=(1.0, 1.0))
    est = PoseEstimator(initial=(0.0, 0.0, 0.0))
    naive = PoseEstimator(initial=(0.0, 0.0, 0.0))
    robot.cmd = (200.0, 200.0)
    t, pending, errs, errs_naive = 0.0, [], [], []
    while t < 5.0:
        if abs(t / 0.2 - round(t / 0.2)) < 1e-6:
            est.on_odometry(t, robot.ox, robot.oy, robot.oth)
            naive.on_odometry(t, robot.ox, robot.oy, robot.oth)
        if abs(t / 0.1 - round(t / 0.1)) < 1e-6:
            pending.append((t + 0.15, t, robot.pose))
        for item in [p for p in pending if p[0] <= t + 1e-9]:
            est.on_camera(item[1], item[2])
            naive.on_camera(t, item[2])  # wrong: as if captured now
            pending.remove(item)
        est.on_command(t, *robot.cmd)
        naive.on_command(t, *robot.cmd)
        if t > 2.0:
            errs.append(pose_error(est.pose(t), robot.pose)[0])
            errs_naive.append(pose_error(naive.pose(t), robot.pose)[0])
        robot.step(0.01)
        t = round(t + 0.01, 6)
    # robot.step already moved past t; compare against the pose at the same instant
    assert sum(errs) / len(errs) < 5.0
    assert sum(errs_naive) / len(errs_naive) > 15.0


def test_estimator_bridges_camera_dropout_and_corrects_drift():
    rng = random.Random(5)
    robot = Robot((100.0, 200.0, 0.5), rng, scale=(1.03, 0.97))  # badly calibrated wheels
    est = PoseEstimator(initial=robot.pose)
    robot.cmd = (120.0, 150.0)
    t = 0.0
    dropout = (3.0, 4.5)
    worst_in_dropout = 0.0
    final_err = None
    while t < 9.0:
        if abs(t / 0.2 - round(t / 0.2)) < 1e-6:
            est.on_odometry(t, robot.ox, robot.oy, robot.oth)
        if abs(t / 0.1 - round(t / 0.1)) < 1e-6 and not dropout[0] <= t < dropout[1]:
            est.on_camera(t, (robot.x + rng.gauss(0, 1), robot.y + rng.gauss(0, 1), robot.th))
        est.on_command(t, *robot.cmd)
        p = est.pose(t)
        err = pose_error(p, robot.pose)[0]
        if dropout[0] <= t < dropout[1]:
            worst_in_dropout = max(worst_in_dropout, err)
        final_err = err
        robot.step(0.01)
        t = round(t + 0.01, 6)
    assert worst_in_dropout < 60.0   # odometry carried it through 1.5 s without camera
    assert final_err < 6.0            # and the camera pulled it back afterwards
    assert est.camera_age(t) < 0.2


def test_estimator_rejects_outlier_then_resets_on_persistent_disagreement():
    est = PoseEstimator(initial=(0.0, 0.0, 0.0))
    for i in range(5):
        est.on_odometry(i * 0.2, 0.0, 0.0, 0.0)
    assert est.on_camera(0.8, (1.0, 0.0, 0.0))
    assert not est.on_camera(0.8, (500.0, 0.0, 0.0))  # one wild fix: rejected
    assert est.pose(0.8)[0] < 5.0
    results = [est.on_camera(0.8, (800.0, 0.0, 0.0)) for _ in range(5)]
    assert results[-1] and est.pose(0.8)[0] == pytest.approx(800.0)  # robot was moved: reset


def test_firmware_clock_uses_least_delayed_packet_and_wraps():
    fc = FirmwareClock()
    assert fc.to_host(1000, 11.05) == pytest.approx(11.05)
    assert fc.to_host(1200, 11.21) == pytest.approx(11.21)      # less delay: new offset
    assert fc.to_host(1400, 11.50) == pytest.approx(11.41, abs=1e-3)  # delayed packet
    t_before = fc.to_host(2**32 - 100, 11.41 + (2**32 - 1200 - 100) / 1000.0)
    t_after = fc.to_host(100, t_before + 0.2)
    assert t_after - t_before == pytest.approx(0.2, abs=1e-3)


@pytest.mark.parametrize("seed", [1, 2])
def test_classic_rotate_translate_rotate(seed):
    rng = random.Random(seed)
    robot = Robot((0.0, 0.0, 0.0), rng)
    est = PoseEstimator(initial=robot.pose)
    c = ClassicController([(500.0, 500.0), (500.0, 1200.0)], math.radians(180), WheelLimiter(WB))
    both_moving_and_turning = []

    def step(t, p):
        if c.done:
            return None
        cmd = c.step(t, p)
        l, r = cmd
        if abs(l) > 5 and abs(r) > 5 and l * r > 0 and abs(l - r) > 5:
            both_moving_and_turning.append(cmd)
        return cmd

    run_loop(robot, est, step, 120.0, rng)
    assert c.done
    pos, head = pose_error(robot.pose, (500.0, 1200.0, math.radians(180)))
    assert pos <= 70.0 + 15.0 and math.degrees(head) <= 2.5
    assert not both_moving_and_turning  # never turns while translating
    assert [ph for _, ph, _ in c.log] == ["rotate", "translate", "rotate", "translate", "final_rotate"]


def test_limiter_keeps_curvature_when_saturating():
    lim = WheelLimiter(WB, 200.0, 1e9)
    l, r = lim.command(400.0, 1.0, 0.05)
    assert max(abs(l), abs(r)) == pytest.approx(200.0)
    v, w = lim.wheels_to_unicycle(l, r)
    assert w / v == pytest.approx(1.0 / 400.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_follower_tracks_a_planned_arc_through_a_corner(seed):
    """A corner as the router plans it (planning/curves.py): the follower drives the arc
    with its curvature as feed-forward, close to the curve and in about the planned time,
    without stopping to turn."""
    from pipeless.model.plant import Limits
    from pipeless.planning.curves import blend_samples

    lim_plan = Limits(speed_mm_s=200.0, accel_mm_s2=200.0, turn_rate_rad_s=math.radians(90))
    rows = blend_samples([(0, 0), (1200, 0), (1200, 1200)], lim_plan, 0.1, WB)
    path = TimedPath([(k * 0.1, r[0], r[1], r[2]) for k, r in enumerate(rows)])
    rng = random.Random(seed)
    robot = Robot((0.0, 0.0, 0.0), rng)
    est = PoseEstimator(initial=robot.pose)
    f = MoveFollower(path, WheelLimiter(WB, 200.0, 200.0))
    off = []

    def step(t, p):
        if f.done:
            return None
        if f.state == "track":
            off.append(min(math.hypot(robot.x - r[0], robot.y - r[1]) for r in rows))
        return f.step(t, p)

    t, trace = run_loop(robot, est, step, 60.0, rng)
    assert f.done and f.within_tolerance
    assert max(off) < 20.0, f"{max(off):.1f} mm off the planned curve"
    # it kept moving through the corner: forward speed never dropped to a stop mid-way
    mid = [0.5 * (c[0] + c[1]) for tt, _, c in trace if 2.0 < tt < path.duration - 2.0]
    assert min(mid) > 50.0
    assert t < path.duration + 6.0
