"""`pipeless agv …` on sim://agv1, and its exit codes and error lines."""

import json
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipeless.cli import main
from pipeless.link.pty_bridge import PtyBridge


def _run(*args):
    return CliRunner(mix_stderr=False).invoke(main, ["agv", *args])


def test_info_json_on_sim():
    r = _run("info", "sim://agv1", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["robot_id"] == 1 and d["protocol"] == d["host_protocol"]
    assert "CLOSED_LOOP_MOVE" in d["capabilities"] or d["capabilities"] is not None
    assert d["telemetry"]["soc_pct"] > 0


def test_move_text_and_json():
    r = _run("move", "sim://agv1", "--distance", "200", "--speed", "200")
    assert r.exit_code == 0, r.stderr
    assert "MOVE_DONE" in r.stdout and "RTT" in r.stdout
    r = _run("move", "sim://agv1", "--distance", "200", "--speed", "200", "--json")
    d = json.loads(r.stdout)
    assert d["ok"] and abs(d["odometry"]["distance_mm"] - 200) <= 10


def test_turn_drive_param_telemetry():
    r = _run("turn", "sim://agv1", "--angle", "90", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["event"] == "TURN_DONE"
    r = _run("drive", "sim://agv1", "--left", "100", "--right", "100", "--for", "0.5", "--json")
    assert r.exit_code == 0, r.stderr
    assert 20 < json.loads(r.stdout)["odometry"]["distance_mm"] < 80
    r = _run("param", "sim://agv1", "dock_speed_mm_s", "120", "--json")
    d = json.loads(r.stdout)
    assert r.exit_code == 0 and d["value"] == 120 and d["previous"] == 100
    r = _run("telemetry", "sim://agv1", "--count", "3", "--json")
    d = json.loads(r.stdout)
    assert [t["t_ms"] for t in d["telemetry"]] == sorted(t["t_ms"] for t in d["telemetry"])
    assert len(d["telemetry"]) == 3


def test_bad_input_exit_codes():
    r = _run("info", "tcp://x:1")
    assert r.exit_code == 2 and "unknown transport scheme" in r.stderr and "Traceback" not in r.stderr
    r = _run("info", "serial:///dev/does-not-exist")
    assert r.exit_code == 3 and "/dev/does-not-exist" in r.stderr
    r = _run("info", "sim://agv9")
    assert r.exit_code == 2 and "agv9" in r.stderr and "agv1" in r.stderr
    r = _run("param", "sim://agv1", "NOPE")
    assert r.exit_code == 2 and "unknown parameter" in r.stderr
    r = _run("param", "sim://agv1", "WATCHDOG_MS", "1")
    assert r.exit_code == 2 and "outside" in r.stderr
    r = _run("undock", "sim://agv1")
    assert r.exit_code == 1 and "BAD_STATE" in r.stderr


def test_version_mismatch_exit_code_over_a_pty(scripted_peer):
    peer = scripted_peer(version=(9, 0))
    stop = threading.Event()
    with PtyBridge() as bridge:
        def serve():
            while not stop.is_set():
                bridge.pump(peer)
                time.sleep(0.002)
        th = threading.Thread(target=serve, daemon=True)
        th.start()
        try:
            r = _run("info", f"serial://{bridge.path}")
        finally:
            stop.set()
            th.join(2)
    assert r.exit_code == 2, (r.stdout, r.stderr)
    assert "9.0" in r.stderr and f"make flash PORT={bridge.path}" in r.stderr


def test_link_budget_of_two_agvs():
    r = _run("link", "sim://agv1", "sim://agv2", "--for", "3", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(d["agvs"]) == {"agv1", "agv2"}
    for per in d["agvs"].values():
        # TELEMETRY (53 bytes on the wire) 5 times a second is most of the inbound traffic;
        # outbound, 25 keep-alives/s of 10 bytes (PING) while moving
        assert 250 <= per["bytes_in_per_s"] < 600 and 0 < per["bytes_out_per_s"] < 300
        assert per["rtt_ms"]["samples"] > 5
    assert d["total_bytes_per_s"] == pytest.approx(
        sum(p["bytes_in_per_s"] + p["bytes_out_per_s"] for p in d["agvs"].values()), abs=0.5)


def test_a_missing_firmware_build_is_configuration_in_every_command(tmp_path, monkeypatch):
    """--firmware avr without `make avrsim`: one message saying how to build it and exit 2
    (configuration) from every command that starts a simulated AGV, not 3 (unreachable)."""
    monkeypatch.setenv("PIPELESS_FW_AVR", str(tmp_path / "not-built.so"))
    small = str(Path(__file__).resolve().parents[3] / "examples/recipes/small.yaml")
    for args in (["agv", "info", "sim://agv1"], ["agv", "move", "sim://agv1", "--distance", "10"],
                 ["agv", "link", "sim://agv1", "--for", "0.5"], ["sim", "serve", "--pty", "--duration", "1"],
                 ["run", small, "--quiet", "--report", str(tmp_path / "rep")]):
        r = CliRunner(mix_stderr=False).invoke(main, [*args, "--firmware", "avr"])
        assert r.exit_code == 2 and "not-built.so does not exist" in r.stderr, (args, r.exit_code, r.stderr)


def test_telemetry_of_an_agv_it_cannot_reach_prints_no_empty_table(tmp_path):
    r = _run("telemetry", f"serial://{tmp_path / 'no-such-port'}", "--count", "2")
    assert r.exit_code == 3 and "cannot open" in r.stderr, r.stderr
    assert r.stdout.strip() == "", r.stdout


def test_stop_gives_up_on_a_silent_robot_within_its_timeout(tmp_path):
    """`pipeless stop --timeout 1`: the operator hears within about a second which robot did
    not answer; the handshake does not wait its own 5 s first."""
    import socket

    import yaml

    ports = []
    for _ in range(2):   # two free UDP ports: the robot's (nobody listens) and the host's
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        ports.append(s)
    silent, local = (s.getsockname()[1] for s in ports)
    for s in ports:
        s.close()
    doc = yaml.safe_load((Path(__file__).resolve().parents[3] / "examples/plants/default.yaml").read_text())
    doc["agvs"] = [dict(doc["agvs"][0], uri=f"udp://127.0.0.1:{silent}?local={local}")]
    plant = tmp_path / "p.yaml"
    plant.write_text(yaml.safe_dump(doc))
    t0 = time.monotonic()
    r = CliRunner(mix_stderr=False).invoke(main, ["stop", "--plant", str(plant), "--timeout", "1"])
    took = time.monotonic() - t0
    assert r.exit_code == 3 and "within 1 s" in r.stdout + r.stderr, (r.stdout, r.stderr)
    assert took < 4.0, f"stop took {took:.1f} s with --timeout 1"
