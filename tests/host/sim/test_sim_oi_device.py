"""The simulated Create's OI, byte for byte (no firmware involved)."""

from __future__ import annotations

import math
import struct

import pytest

from pipeless.model.plant import Pose, load_plant
from pipeless.sim.body import Body
from pipeless.sim.oi_device import FULL, OFF, PASSIVE, SAFE, OIDevice, packet_size
from pipeless.sim.params import create_params_for
from pipeless.sim.rng import substream
from pipeless.sim.world import Floor

from dataclasses import replace

PLANT = load_plant()
FLOOR = Floor(PLANT)


def make(model: str = "create1", pose: Pose = Pose(0, 0, 0), **over):
    p = replace(create_params_for(model), **over)
    body = Body(p, pose, substream(1, "t", model), FLOOR)
    oi = OIDevice(body, substream(1, "oi", model), line_baud=115200 if p.model == 2 else 57600)
    return body, oi


def run(body, oi, seconds, t0=None):
    t = body.t if t0 is None else t0
    end = t + seconds
    while t < end - 1e-12:
        t = min(end, t + 0.005)
        body.advance(t, oi.on_sensor_tick)


def ask(oi, *cmd) -> bytes:
    oi.out.clear()
    oi.feed(bytes(cmd))
    r = bytes(oi.out)
    oi.out.clear()
    return r


def drive_direct(right, left):
    return [145] + list(struct.pack(">hh", right, left))


@pytest.mark.parametrize("model,pid,size", [
    ("create1", 0, 26), ("create1", 1, 10), ("create1", 2, 6), ("create1", 3, 10),
    ("create1", 4, 14), ("create1", 5, 12), ("create1", 6, 52), ("create1", 7, 1),
    ("create1", 19, 2), ("create1", 22, 2), ("create1", 24, 1), ("create1", 35, 1),
    ("create2", 100, 80), ("create2", 101, 28), ("create2", 106, 12), ("create2", 107, 9),
    ("create2", 43, 2), ("create2", 58, 1), ("create2", 6, 52),
])
def test_packet_sizes_on_the_wire(model, pid, size):
    body, oi = make(model)
    ask(oi, 128)
    assert packet_size(body.p.model, pid) == size
    assert len(ask(oi, 142, pid)) == size


def test_create1_has_no_create2_packets():
    body, oi = make("create1")
    ask(oi, 128)
    assert ask(oi, 142, 43) == b""
    assert ask(oi, 142, 100) == b""


def test_off_mode_answers_nothing_until_start():
    body, oi = make()
    assert oi.mode == OFF
    assert ask(oi, 142, 35) == b""
    assert ask(oi, 128, 142, 35) == bytes([PASSIVE])
    assert ask(oi, 131, 142, 35) == bytes([SAFE])
    assert ask(oi, 132, 142, 35) == bytes([FULL])


def test_passive_ignores_drive_and_safe_accepts_it():
    body, oi = make()
    ask(oi, 128, *drive_direct(200, 200))
    run(body, oi, 0.5)
    assert body.x == 0.0
    ask(oi, 131, *drive_direct(200, 200))
    # the wheels come up to 200 mm/s at the Create's speed-up limit (params.accel_up_mm_s2)
    run(body, oi, 0.5)
    assert body.x > 0.5 * body.p.accel_up_mm_s2 * 0.4 ** 2


def test_a_step_start_does_not_spin_the_tyres():
    """The wheels come up to speed at the Create's speed-up limit, and the ground follows
    them all the way: per encoder mm the robot moves the ground scale less the slip at
    the speed reached, during the start as later."""
    body, oi = make(slip_noise_sigma=0.0, wheel_scale_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(200, 200))
    run(body, oi, 0.3)
    p = body.p
    per_mm = body.x / (0.5 * (body.enc_l + body.enc_r))
    # (the upper bound allows the float rounding of the ratio itself)
    assert p.ground_scale * (1 - p.slip_k * (200 - p.slip_onset_mm_s) ** 2) <= per_mm <= p.ground_scale * (1 + 1e-12)


def test_query_list_order_signedness_and_big_endian():
    body, oi = make()
    ask(oi, 128, 132, *drive_direct(-150, 120))
    r = ask(oi, 149, 4, 41, 42, 35, 24)
    right, left, mode, temp = struct.unpack(">hhBb", r)
    assert (right, left, mode) == (-150, 120, FULL)
    assert r[0:2] == bytes([0xFF, 0x6A])  # -150 high byte first
    assert 15 <= temp <= 40


def test_drive_137_special_radii_and_manual_example():
    body, oi = make()
    ask(oi, 128, 132)
    ask(oi, 137, 255, 56, 1, 244)  # manual: -200 mm/s on a 500 mm radius
    assert struct.unpack(">hh", ask(oi, 149, 2, 39, 40)) == (-200, 500)
    b = body.p.wheelbase_mm
    assert body.cmd_r == pytest.approx(-200 * (500 + b / 2) / 500)
    assert body.cmd_l == pytest.approx(-200 * (500 - b / 2) / 500)
    ask(oi, 137, 0, 100, 0x80, 0x00)
    assert (body.cmd_l, body.cmd_r) == (100, 100)
    ask(oi, 137, 0, 100, 0xFF, 0xFF)  # clockwise in place
    assert (body.cmd_l, body.cmd_r) == (100, -100)
    ask(oi, 137, 0, 100, 0x00, 0x01)
    assert (body.cmd_l, body.cmd_r) == (-100, 100)


def test_drive_direct_clamps_to_500():
    body, oi = make()
    ask(oi, 128, 132, *drive_direct(900, -900))
    assert (body.cmd_r, body.cmd_l) == (500, -500)


def test_incomplete_command_waits_for_its_data_bytes():
    body, oi = make()
    ask(oi, 128, 132)
    assert ask(oi, 145, 0) == b""
    ask(oi, 100, 0)
    assert body.cmd_r == 0.0
    ask(oi, 100)        # last data byte: now it executes
    assert body.cmd_r == 100 and body.cmd_l == 100


def test_distance_delta_truncates_and_loses_the_fraction():
    body, oi = make(slip_noise_sigma=0.0, wheel_scale_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(50, 50))
    run(body, oi, 2.0)
    ask(oi, 142, 19)
    reads = []
    for _ in range(40):
        run(body, oi, 0.2)
        acc = body.dist_acc
        v = struct.unpack(">h", ask(oi, 142, 19))[0]
        assert v == int(acc)          # truncation toward zero
        assert body.dist_acc == 0.0   # and the fraction is gone
        reads.append(v)
    # 50 mm/s, read every 200 ms: about 10 mm per read minus the lost fractions.
    assert 8 <= min(reads) and max(reads) <= 11
    assert sum(reads) < 40 * 10.0


def test_fast_reads_at_low_speed_read_zero_like_the_2015_stream():
    body, oi = make(slip_noise_sigma=0.0, wheel_scale_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(50, 50))
    run(body, oi, 1.0)
    ask(oi, 142, 19)
    reads = []
    for _ in range(60):
        run(body, oi, 0.015)
        reads.append(struct.unpack(">h", ask(oi, 142, 19))[0])
    assert reads == [0] * 60
    assert body.x > 50 * (1.0 + 0.015 * 60) * 0.9


def test_negative_distance_truncates_toward_zero():
    body, oi = make(slip_noise_sigma=0.0, wheel_scale_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(-100, -100))
    run(body, oi, 1.0)
    ask(oi, 142, 19)
    run(body, oi, 0.2)
    acc = body.dist_acc
    v = struct.unpack(">h", ask(oi, 142, 19))[0]
    assert acc < 0 and v == math.trunc(acc) and v > acc


def test_distance_and_angle_saturate_at_16_bits():
    body, oi = make()
    ask(oi, 128)
    body.dist_acc = 40000.7
    body.angle_acc_deg = -50000.2
    assert struct.unpack(">hh", ask(oi, 149, 2, 19, 20)) == (32767, -32768)


def test_angle_counter_clockwise_positive():
    body, oi = make(slip_noise_sigma=0.0, wheel_scale_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(100, -100))
    run(body, oi, 1.0)
    angle = struct.unpack(">h", ask(oi, 142, 20))[0]
    assert angle > 30 and body.theta > 0


def test_create2_counts_wrap_and_follow_commanded_direction():
    body, oi = make("create2", slip_noise_sigma=0.0)
    ask(oi, 128, 132)
    body.counts_l = 65530
    body.counts_r = 3
    ask(oi, *drive_direct(-114, 114))
    run(body, oi, 0.5)
    left, right = struct.unpack(">HH", ask(oi, 149, 2, 43, 44))
    # left drove forward past 65535 and wrapped; right drove backwards below 0 and wrapped
    assert 0 < left < 1000
    assert 64000 < right <= 65535
    # Counts go up whenever the command is forward, even if the wheel is pushed backwards.
    body.cmd_l = body.w_l = 0.0
    body._sensor_tick()
    c0 = body.counts_l
    body.enc_l -= 10 * body.p.encoder_mm_per_count
    body._sensor_tick()
    assert body.counts_l == (c0 + 10) & 0xFFFF


def test_create2_speed_steps():
    body, oi = make("create2")
    ask(oi, 128, 132, *drive_direct(100, 50))
    assert body.cmd_r == pytest.approx(4 * 28.5) and body.cmd_l == pytest.approx(2 * 28.5)


def test_safe_mode_cliff_moving_forward_drops_to_passive():
    st = PLANT.stations["storage"]
    # Stand across the storage lane's tape and drive forward over it in Safe mode.
    (ax, ay), (bx, by) = st.tape_lines()[0]
    start = Pose((ax + bx) / 2, (ay + by) / 2 - 250, math.pi / 2)
    body, oi = make(pose=start)
    ask(oi, 128, 131, *drive_direct(100, 100))
    run(body, oi, 4.0)
    assert oi.mode == PASSIVE
    assert body.cmd_l == 0.0 and body.w_l == 0.0
    # In Full mode the same crossing does not stop the robot.
    body, oi = make(pose=start)
    ask(oi, 128, 132, *drive_direct(100, 100))
    run(body, oi, 4.0)
    assert oi.mode == FULL and body.y - start.y > 300


def test_wheel_drop_in_safe_mode_and_packet_7_bits():
    body, oi = make()
    ask(oi, 128, 131, *drive_direct(100, 100))
    run(body, oi, 0.3)
    body.wheel_drops = 0x0C
    run(body, oi, 0.05)
    assert oi.mode == PASSIVE and body.cmd_l == 0
    assert ask(oi, 142, 7)[0] & 0x0C == 0x0C


def test_stream_148_checksum():
    body, oi = make()
    ask(oi, 128)
    ask(oi, 148, 2, 29, 13)
    run(body, oi, 0.016)
    frame = bytes(oi.out)
    assert frame[0] == 19 and frame[1] == 5 and frame[2] == 29 and frame[5] == 13
    assert sum(frame[:8]) & 0xFF == 0


def test_unknown_opcodes_and_baud_change():
    body, oi = make()
    ask(oi, 0, 1, 2, 3, 255, 128)
    assert oi.mode == PASSIVE and oi.ignored_bytes == 5
    ask(oi, 129, 11)  # 115200 on a 57600 line: the robot stops understanding us
    assert ask(oi, 142, 35) == b""


@pytest.mark.parametrize("model,group,ids", [
    ("create1", 6, range(7, 43)), ("create1", 3, range(21, 27)), ("create2", 101, range(43, 59)),
    ("create2", 100, range(7, 59)),
])
def test_group_packet_is_its_singles_in_order(model, group, ids):
    body, oi = make(model, slip_noise_sigma=0.0, cliff_noise=0)
    ask(oi, 128, 132, *drive_direct(120, 80))
    run(body, oi, 1.0)
    body.dist_acc, body.angle_acc_deg = 12.7, -3.2
    whole = ask(oi, 142, group)
    body.dist_acc, body.angle_acc_deg = 12.7, -3.2
    singles = ask(oi, 149, len(ids), *ids)
    assert whole == singles
    assert len(whole) == packet_size(body.p.model, group)


def test_reading_distance_twice_gives_zero_the_second_time():
    body, oi = make()
    ask(oi, 128)
    body.dist_acc = 7.9
    assert struct.unpack(">hh", ask(oi, 149, 2, 19, 19)) == (7, 0)


def test_dropped_wheels_have_no_traction_in_full_mode():
    body, oi = make(slip_noise_sigma=0.0)
    ask(oi, 128, 132, *drive_direct(100, 100))
    body.wheel_drops = 0x0C
    run(body, oi, 1.0)
    assert oi.mode == FULL                  # Full mode: no reflex, the wheels turn...
    assert body.w_l > 90 and abs(body.x) < 1e-9  # ...but the robot goes nowhere
    assert ask(oi, 142, 7)[0] == 0x0C
