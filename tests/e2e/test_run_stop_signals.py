"""SIGTERM and SIGHUP end `pipeless run` like Ctrl-C: the robots are stopped, the journal
gets its end record and the run can be resumed (exit 130), on the simulated plant."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
CLI = Path(sys.executable).parent / "pipeless"
RECIPE = REPO_ROOT / "examples" / "recipes" / "small.yaml"


def _start_commanding(args: list, journal: Path, read) -> subprocess.Popen:
    """`pipeless run ARGS --journal JOURNAL`, once it has sent the AGVs 20 commands."""
    run = subprocess.Popen([str(CLI), "run", *map(str, args), "--journal", str(journal), "--json", "--quiet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT)
    deadline = time.monotonic() + 240
    while sum(1 for r in read(journal) if r["type"] == "cmd") < 20:
        if run.poll() is not None:
            pytest.fail(f"the run ended by itself: {run.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            run.kill()
            pytest.fail("the run never started commanding the AGVs")
        time.sleep(0.2)
    return run


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_stop_signals_end_the_run_like_ctrl_c(tmp_path, sig, read_jsonl):
    journal = tmp_path / "run.jsonl"
    run = _start_commanding([RECIPE], journal, read_jsonl)
    try:
        run.send_signal(sig)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, err[-2000:]
    assert json.loads(out)["status"] == "interrupted"
    end = read_jsonl(journal)[-1]
    assert end["type"] == "end" and end["status"] == "interrupted", end
    assert "pipeless run --resume" in end["message"]


def test_pipeless_stop_ends_a_simulated_run_like_ctrl_c(tmp_path, read_jsonl):
    """`pipeless stop --plant` reaches the run through its stop channel (execute/stop_channel.py)."""
    plant = tmp_path / "plant.yaml"      # its own file: the stop reaches only this run
    plant.write_text((REPO_ROOT / "examples" / "plants" / "default.yaml").read_text())
    journal = tmp_path / "run.jsonl"
    run = _start_commanding([RECIPE, "--plant", plant], journal, read_jsonl)
    try:
        stop = subprocess.run([str(CLI), "stop", "--plant", str(plant), "--json"], capture_output=True,
                              text=True, timeout=120, cwd=REPO_ROOT)
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert stop.returncode == 0, stop.stdout + stop.stderr
    [r] = json.loads(stop.stdout)["runs"]
    assert (r["state"], r["status"], r["pid"]) == ("ended", "interrupted", run.pid), r
    assert run.returncode == 130, err[-2000:]
    assert json.loads(out)["status"] == "interrupted"
    end = read_jsonl(journal)[-1]
    assert end["type"] == "end" and end["status"] == "interrupted", end
    assert "pipeless stop" in end["message"] and "pipeless run --resume" in end["message"], end
    # The run's robots are gone with it: a second stop finds no run and nothing to do.
    again = subprocess.run([str(CLI), "stop", "--plant", str(plant), "--json"], capture_output=True,
                           text=True, timeout=120, cwd=REPO_ROOT)
    assert again.returncode == 0 and json.loads(again.stdout)["via"] == "none", again.stdout + again.stderr
