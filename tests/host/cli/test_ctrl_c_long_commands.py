"""Ctrl-C ends every long-running command with exit 130 (the rule in cli.py), whichever way
the command ends: a server that waits for it (dashboard), a loop that turns SIGINT into a flag
so that it can close its resources (sim serve), a live table (agv telemetry --count 0) and a
stream reader (locate on a live camera). The VDA 5050 vehicle bridge is in
tests/host/vda5050/test_broker_unreachable.py, beside its broker."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
PIPELESS = str(Path(sys.executable).parent / "pipeless")


def interrupt_when(args: list[str], ready: str | None, stream: str = "stderr", timeout: float = 60.0,
                   after_s: float = 0.0):
    """Start `pipeless ARGS`, wait for `ready` on its stream (None: for `after_s` seconds of
    it running), send SIGINT; (code, stdout, stderr)."""
    p = subprocess.Popen([PIPELESS, *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    seen: list[str] = []
    got = threading.Event()

    def watch(fh):
        for line in fh:
            seen.append(line)
            if ready is not None and ready in line:
                got.set()

    src = p.stderr if stream == "stderr" else p.stdout
    other = p.stdout if stream == "stderr" else p.stderr
    rest: list[str] = []
    t1 = threading.Thread(target=watch, args=(src,), daemon=True)
    t2 = threading.Thread(target=lambda: rest.extend(other), daemon=True)
    t1.start()
    t2.start()
    try:
        if ready is None:
            time.sleep(after_s)
            assert p.poll() is None, f"ended by itself ({p.returncode}): {''.join(rest)[-1500:]}"
        else:
            assert got.wait(timeout), f"never ready ({p.poll()}): {''.join(seen)[-1500:]} {''.join(rest)[-1500:]}"
        p.send_signal(signal.SIGINT)
        code = p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    t1.join(5)
    t2.join(5)
    text = "".join(seen), "".join(rest)
    return (code, *((text[1], text[0]) if stream == "stderr" else text))


def test_dashboard_replay_server(tmp_path):
    j = tmp_path / "journal.jsonl"
    j.write_text(json.dumps({"type": "run", "t": 0.0, "recipe": "r.yaml", "recipe_sha256": "0",
                             "plant": str(REPO / "examples/plants/default.yaml"), "plant_sha256": "0"}) + "\n")
    code, _out, err = interrupt_when(["dashboard", str(j), "--bind", "127.0.0.1:0"], "Ctrl-C ends")
    assert code == 130, err
    assert "Traceback" not in err


def test_sim_serve_pty():
    code, _out, err = interrupt_when(["sim", "serve", "--pty"], "connect with")
    assert code == 130, err
    assert "served" in err and "Traceback" not in err  # it closed its robot and said so


def test_agv_telemetry_until_ctrl_c():
    # Off a terminal the live table is drawn once, when it ends: with the frames it got.
    code, out, err = interrupt_when(["agv", "telemetry", "sim://agv1", "--count", "0"], None, after_s=6.0)
    assert code == 130, err
    assert "telemetry sim://agv1" in out and "Traceback" not in err


def test_locate_on_a_live_camera_stream():
    from pipeless.vision.mjpeg import MjpegServer

    server = MjpegServer("127.0.0.1", 0, "/stream.mjpg")
    stop = threading.Event()

    def feed():
        image = np.zeros((1200, 1600, 3), np.uint8)  # the simulated camera's size
        while not stop.is_set():
            server.publish_image(image)
            time.sleep(0.1)

    threading.Thread(target=feed, daemon=True).start()
    try:
        code, out, err = interrupt_when(["locate", server.url, "--camera", "sim"], "robot(s)", stream="stdout")
    finally:
        stop.set()
        server.close()
    assert code == 130, err
    assert "0 robot(s)" in out and "Traceback" not in err


@pytest.mark.parametrize("args", [["sim", "serve", "--pty", "--duration", "0.5"]])
def test_a_command_that_ends_by_itself_is_still_0(args):
    r = subprocess.run([PIPELESS, *args], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
