"""The serial path end to end: `pipeless sim serve --pty` (a simulated AGV in real time on a
pseudo-terminal) and the serial:// transport + AGV client + CLI on the other side."""

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pipeless.session import open_session

PIPELESS = Path(sys.executable).with_name("pipeless")


@pytest.fixture(scope="module")
def pty_agv():
    proc = subprocess.Popen([str(PIPELESS), "sim", "serve", "--pty", "--agv", "agv1",
                             "--seed", "0", "--duration", "60", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    path = proc.stdout.readline().strip()
    if not path.startswith("/dev/"):
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"sim serve --pty did not print a device: {path!r} {out} {err}")
    yield path, proc
    proc.send_signal(signal.SIGTERM)
    try:
        proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


def test_handshake_move_and_telemetry_over_a_real_pty(pty_agv):
    path, proc = pty_agv
    with open_session([f"serial://{path}?baud=57600"]) as s:
        c = s.client()
        assert c.connected and c.info["robot_id"] == 1
        s.run_until(lambda: c.stats.telemetry >= 3, 3.0, "three telemetry frames")
        t0 = c.telemetry
        cmd = s.execute(c.move(100, 200), timeout=5)
        assert cmd.event == "MOVE_DONE" and abs(cmd.detail - 100) <= 10, cmd.as_dict()
        n = c.stats.telemetry
        s.run_until(lambda: c.stats.telemetry > n, 1.0, "telemetry after the move")
        assert c.telemetry.distance_mm - t0.distance_mm == pytest.approx(100, abs=12)
        assert c.telemetry.t_ms > t0.t_ms
        st = c.stats
        assert st.crc_errors == st.decode_errors == 0 and st.rtt_samples >= 1, st
        # real time over a pty: the radio model's ~35 ms plus scheduling on a busy machine
        assert st.rtt_max < 1.0, st


def test_cli_info_over_the_pty(pty_agv):
    path, _ = pty_agv
    r = subprocess.run([str(PIPELESS), "agv", "info", f"serial://{path}", "--json"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["robot_id"] == 1 and info["oi_model"] == "CREATE1"
    assert info["telemetry"]["fw_state_name"] in ("IDLE", "INIT")
    assert info["rtt_ms"]["samples"] >= 1


def test_cli_turn_over_the_pty(pty_agv):
    path, _ = pty_agv
    r = subprocess.run([str(PIPELESS), "agv", "turn", f"serial://{path}", "--angle", "-45",
                        "--speed", "150", "--json"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["event"] == "TURN_DONE"
    assert math.degrees(out["detail"] / 1000) == pytest.approx(-45, abs=3)
