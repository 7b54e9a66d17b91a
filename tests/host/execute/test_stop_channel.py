"""The stop channel of a running run (execute/stop_channel.py): found from the plant file
alone, private to its user, answering once the run has ended, and stale sockets cleared."""

from __future__ import annotations

import json
import os
import shutil
import socket
import stat
import tempfile
import threading
import time

import pytest

from pipeless.execute.run_control import RunControl
from pipeless.execute.stop_channel import STOP_REASON, StopChannel, plant_key, runtime_dir, stop_runs


@pytest.fixture
def plant(tmp_path, monkeypatch):
    # A short runtime directory of its own: socket paths are limited to 107 bytes.
    run = tempfile.mkdtemp(prefix="pl-", dir="/tmp")
    monkeypatch.setenv("XDG_RUNTIME_DIR", run)
    p = tmp_path / "plant.yaml"
    p.write_text("name: x\n")
    yield p
    shutil.rmtree(run, ignore_errors=True)


def test_a_stop_reaches_the_run_and_waits_for_its_end(plant):
    control = RunControl()
    channel = StopChannel.open(plant, control)
    assert channel.path.parent == runtime_dir()
    assert stat.S_IMODE(runtime_dir().stat().st_mode) == 0o700
    assert channel.path.name == f"stop-{plant_key(plant)}-{os.getpid()}.sock"

    def the_run() -> None:       # the run loop: sees the request at a tick, stops, ends
        while control.stop_reason is None:
            time.sleep(0.01)
        time.sleep(0.3)
        channel.finish("interrupted", "stopped; continue with `pipeless run --resume j.jsonl`", "j.jsonl")

    t = threading.Thread(target=the_run)
    t.start()
    t0 = time.monotonic()
    [res] = stop_runs(plant, timeout_s=10)
    t.join()
    assert control.stop_reason == STOP_REASON
    assert res["state"] == "ended" and res["status"] == "interrupted" and res["journal"] == "j.jsonl", res
    assert res["pid"] == os.getpid()
    assert time.monotonic() - t0 >= 0.3, "answered 'ended' before the run had ended"
    assert not channel.path.exists(), "the socket outlived its run"
    # The same plant by another name (a relative path) is the same key.
    assert plant_key(os.path.relpath(plant)) == plant_key(plant)


def test_a_run_that_does_not_end_in_time_is_reported_as_stopping(plant):
    control = RunControl()
    channel = StopChannel.open(plant, control)
    try:
        [res] = stop_runs(plant, timeout_s=0.5)
        assert res["state"] == "stopping" and control.stop_reason == STOP_REASON, res
    finally:
        channel.finish("interrupted", "late")


def test_other_plants_and_dead_runs_are_not_stopped(plant, tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text("name: y\n")
    control = RunControl()
    channel = StopChannel.open(other, control)
    # A socket file whose run died (nothing listens): removed, not counted.
    runtime_dir().mkdir(parents=True, exist_ok=True)
    dead = runtime_dir() / f"stop-{plant_key(plant)}-999999.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(dead))
    s.close()
    try:
        assert stop_runs(plant, timeout_s=1) == []
        assert not dead.exists()
        assert control.stop_reason is None
    finally:
        channel.finish("completed", "done")


def test_unknown_requests_are_refused_and_change_nothing(plant):
    control = RunControl()
    channel = StopChannel.open(plant, control)
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as c:
            c.settimeout(3)
            c.connect(str(channel.path))
            c.sendall(b'{"cmd": "drive"}\n')
            answer = json.loads(c.makefile("rb").readline())
        assert answer["state"] == "refused" and control.stop_reason is None, answer
    finally:
        channel.finish("completed", "done")
