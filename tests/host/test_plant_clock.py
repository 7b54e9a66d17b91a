"""The shared clock of a time-scaled world (model/plant_clock.py, model/clock.py): every
process reading it agrees, time stays continuous when the world changes its rate, the world
lowers its rate while it falls behind, the overrun guard counts plant time, and the commands
refuse the clock for anything that may be a real device."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from pipeless.cli import main
from pipeless.execute import loop_guard
from pipeless.model import clock
from pipeless.model.host_address import uri_on_loopback
from pipeless.model.plant_clock import ClockFileError, SharedClock
from pipeless.session.serve_plant import _RateGovernor

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _real_clock():
    yield
    clock._shared = None       # each test leaves the process on the real clock


def test_readers_agree_with_the_world_and_time_stays_continuous(tmp_path):
    world = SharedClock(tmp_path / "c", create_rate=4.0, epoch=1_000_000.0)
    reader = SharedClock(tmp_path / "c")
    m0, e0, rate = reader.now()
    assert rate == 4.0 and abs(e0 - 1_000_000.0 - m0) < 1e-6   # epoch and monotonic move together
    time.sleep(0.1)
    m1, _, _ = reader.now()
    assert 0.38 < m1 - m0 < 0.4 + 4 * 0.05                      # 4 plant seconds per wall second
    world.set_rate(1.5)
    m2, _, rate = reader.now()
    assert rate == 1.5 and 0 <= m2 - m1 < 0.2                    # no jump at the change
    time.sleep(0.1)
    m3, _, _ = reader.now()
    assert 0.14 < m3 - m2 < 0.15 + 1.5 * 0.05
    w, r = world.now(), reader.now()
    assert abs(w[0] - r[0]) < 0.01 and abs(w[1] - r[1]) < 0.01


def test_a_file_that_is_not_a_clock_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ClockFileError, match="not a clock"):
        SharedClock(tmp_path / "notes.txt")
    with pytest.raises(ClockFileError, match="missing"):
        SharedClock(tmp_path / "missing")
    (tmp_path / "zeros").write_bytes(bytes(SharedClock(tmp_path / "ok", create_rate=2)._map.size()))
    with pytest.raises(ClockFileError, match="not a clock"):
        SharedClock(tmp_path / "zeros")


def test_the_process_functions_follow_the_clock_file(tmp_path):
    assert clock.time_scale() == 1.0
    assert abs(clock.plant_epoch() - time.time()) < 0.01
    world = SharedClock(tmp_path / "c", create_rate=5.0)
    clock.use_clock_file(tmp_path / "c")
    assert clock.time_scale() == 5.0
    c = clock.WallClock()
    w0 = time.monotonic()
    c.sleep_until(1.0)                 # one plant second: a fifth of a wall second
    assert 0.19 <= time.monotonic() - w0 < 0.5 and c.now() >= 1.0
    world.set_rate(2.0)
    assert clock.time_scale() == 2.0


class _Clock:
    def __init__(self):
        self.rates = []

    def set_rate(self, rate):
        self.rates.append(rate)


class _Camera:
    def __init__(self):
        self.dropped = 0
        self.server = type("S", (), {"missed": 0})()


def _decide(gov, lag_s, camera=None):
    gov._next = 0.0                    # a decision at every call
    gov.step(lag_s, camera)
    return gov.rate


def test_the_world_slows_down_while_it_lags_and_speeds_up_again():
    gov = _RateGovernor(_Clock(), 6.0)
    assert _decide(gov, 0.001 * 6) == 6.0                # keeps up: stays at its maximum
    rates = [_decide(gov, 0.5) for _ in range(12)]       # half a plant second behind, again and again
    assert rates == sorted(rates, reverse=True) and rates[-1] == 1.0   # never below the real clock
    cam = _Camera()
    up = [_decide(gov, 0.0, cam) for _ in range(30)]
    assert up == sorted(up) and up[-1] == 6.0            # and back to the maximum
    cam.server.missed += 3                               # a client could not take three frames
    assert _decide(gov, 0.0, cam) < 6.0
    cam.dropped += 1                                     # the renderer was still busy
    before = gov.rate
    assert _decide(gov, 0.0, cam) < before
    assert gov.clock.rates[-1] == gov.rate and gov.figures(1.0)["lowest_rate"] == 1.0


def test_the_overrun_guard_counts_plant_time(monkeypatch):
    stopped = []
    guard = loop_guard.OverrunGuard(loop_guard.DeviceMeter(), lambda: stopped.append(1), limit_s=0.1)
    monkeypatch.setattr(loop_guard, "time_scale", lambda: 10.0)
    guard.begin()
    time.sleep(0.02)                   # 20 ms of the wall clock is 200 ms of plant time
    over = guard.end()
    assert over is not None and over.tick_s >= 0.2 and stopped == [1]


@pytest.mark.parametrize("uri,local", [
    ("sim://agv1", True), ("serial://socket://127.0.0.1:5000", True), ("udp://127.0.0.1:9000", True),
    ("vda5050://c1@localhost:1883", True), ("http://[::1]:8080/s.mjpg", True),
    ("serial:///dev/ttyUSB0", False), ("serial://COM3", False), ("udp://192.168.1.5:3202", False),
    ("vda5050://c1@10.0.0.5:1883", False), ("mqtt://broker.lab:1883", False), ("0", False),
    ("/dev/video0", False), ("rtsp://camera.lab/stream", False)])
def test_only_loopback_and_simulated_devices_count_as_local(uri, local):
    assert uri_on_loopback(uri) is local


def _invoke(*args):
    return CliRunner(mix_stderr=False).invoke(main, [str(a) for a in args])


def test_commands_refuse_the_clock_for_real_devices(tmp_path):
    SharedClock(tmp_path / "world.clock", create_rate=3.0)
    doc = yaml.safe_load((REPO / "examples" / "plants" / "default.yaml").read_text())
    for i, agv in enumerate(doc["agvs"]):
        agv["uri"] = f"serial://socket://127.0.0.1:{6000 + i}"
    doc["agvs"][1]["uri"] = "serial:///dev/ttyUSB0"      # one real robot among simulated ones
    plant = tmp_path / "lab.yaml"
    plant.write_text(yaml.safe_dump(doc, sort_keys=False))
    r = _invoke("run", REPO / "examples" / "recipes" / "small.yaml", "--plant", plant,
                "--clock", tmp_path / "world.clock")
    assert r.exit_code == 2, r.stderr
    assert f"{plant}:" in r.stderr and "serial:///dev/ttyUSB0" in r.stderr and "real clock" in r.stderr

    r = _invoke("vda5050", "vehicle", "serial:///dev/ttyUSB0", "--broker", "mqtt://127.0.0.1:1",
                "--serial", "c1", "--clock", tmp_path / "world.clock")
    assert r.exit_code == 2 and "AGV_URI" in r.stderr, r.stderr
    r = _invoke("vda5050", "vehicle", "sim://agv1", "--broker", "mqtt://10.1.1.1:1883",
                "--serial", "c1", "--clock", tmp_path / "world.clock")
    assert r.exit_code == 2 and "--broker" in r.stderr, r.stderr
    r = _invoke("locate", "http://192.168.1.20:8080/stream.mjpg", "--clock", tmp_path / "world.clock")
    assert r.exit_code == 2 and "FRAMES" in r.stderr, r.stderr
    r = _invoke("vda5050", "vehicle", "sim://agv1", "--broker", "mqtt://127.0.0.1:1",
                "--serial", "c1", "--clock", plant)           # not a clock file
    assert r.exit_code == 2 and "--clock" in r.stderr and "not a clock" in r.stderr, r.stderr


def test_a_scaled_world_needs_its_clock_file(tmp_path):
    r = _invoke("sim", "serve", "--plant", REPO / "examples" / "plants" / "default.yaml",
                "--time-scale", "4")
    assert r.exit_code == 2 and "--clock FILE" in r.stderr, r.stderr
    r = _invoke("sim", "serve", "--pty", "--time-scale", "4", "--clock", tmp_path / "c")
    assert r.exit_code == 2, r.stderr
