"""The stop paths of the hardware plant, proven on the loopback (`pipeless sim serve --plant
loopback.yaml`: the AGV's firmware on a simulated Create behind a TCP serial bridge, the PLC
simulator, the camera stream) with the real CLI on the wall clock.

Ground truth is the server's record every 10 ms (--truth-period 0.01) of what the Create's
OI was last told ("commanded") and what its wheels really do ("wheels"):

* SIGTERM to `pipeless run`: every AGV is told to stop within 0.1 s of the signal.
* `pipeless stop --plant` while the run goes: the run stops every AGV and ends resumable.
* `pipeless stop --plant` without a run: it opens the link itself and stops a robot that
  another host left turning (with a 10 s link watchdog, so only the stop can explain it).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path


REPO_ROOT = Path(__file__).resolve().parents[2]
RECIPE = REPO_ROOT / "examples" / "recipes" / "avr-one-layer.yaml"
CLI = Path(sys.executable).parent / "pipeless"
LOOPBACK_SERVE_ARGS = ("--truth-period", "0.01")   # for the `loopback` fixture (conftest.py)
STOP_BOUND_S = 0.1
# The simulated Create's wheel servo takes about 0.4 s from 100 mm/s to standing; generous
# for a loaded machine, far below what the firmware's link watchdog or the move would take.
STAND_BOUND_S = 1.5


def _moving(rec: dict) -> bool:
    return any(l or r for l, r in rec["commanded"].values())


def _fastest_wheel(rec: dict) -> float:
    return max(abs(w) for ws in rec["wheels"].values() for w in ws)


def _start_run_and_wait_driving(loopback, journal: Path, read, driving_s: float = 1.5) -> subprocess.Popen:
    run = subprocess.Popen([str(CLI), "run", str(RECIPE), "--plant", str(loopback["plant"]), "--journal",
                            str(journal), "--json", "--quiet"], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT)
    deadline = time.monotonic() + 120
    since = None
    while True:
        assert run.poll() is None, f"the run ended by itself: {run.stderr.read()[-3000:]}"
        assert time.monotonic() < deadline, "the AGV never drove for long within 120 s"
        recs = read(loopback["truth"])[-5:]
        if recs and all(_moving(r) for r in recs):
            since = since or time.monotonic()
            if time.monotonic() - since >= driving_s and _fastest_wheel(recs[-1]) >= 50.0:
                return run   # driving, and at speed (not the slow start of a leg)
        else:
            since = None
        time.sleep(0.05)


def _stop_times(truth: list[dict], after_wall: float) -> tuple[float, float, float]:
    """(wall time the OI was told 0 on every AGV, wall time every wheel stands, the fastest
    wheel speed at after_wall) from the ground truth after `after_wall`."""
    recs = [r for r in truth if r["wall"] >= after_wall]
    assert recs, "no ground truth after the stop"
    v0 = _fastest_wheel(recs[0])
    # From the last record that drives on, nothing is driven any more (a controller's
    # momentary zero before the stop does not count).
    last_driven = max((i for i, r in enumerate(recs) if _moving(r)), default=-1)
    assert last_driven + 1 < len(recs), "the AGV was never told to stop"
    told = recs[last_driven + 1]["wall"]
    still = next((r["wall"] for r in recs[last_driven + 1:]
                  if all(w == 0 for ws in r["wheels"].values() for w in ws)), None)
    assert still is not None, "the wheels never stood still"
    return told, still, v0


def _assert_ended_resumable(journal: list[dict]) -> None:
    end = journal[-1]
    assert end["type"] == "end" and end["status"] == "interrupted", end
    assert "pipeless run --resume" in end["message"], end


def test_pipeless_stop_stops_idle_robots_over_their_links(loopback, read_jsonl):
    """No run holds the link: a host that left its robot driving (a long TURN, the link
    watchdog at 10 s) went away; `pipeless stop` opens the link and stops it. (First in
    this file: the robot still stands in the open at its start pose.)"""
    from pipeless.model.plant import load_plant
    from pipeless.session import Session

    uri = load_plant(loopback["plant"]).agvs[0].uri
    s = Session([uri])
    try:
        s.connect()
        c = s.client()
        s.run_until(lambda: c.telemetry is not None, 3.0, "telemetry")
        if c.telemetry.state == "DOCKED":       # where an earlier run may have left it
            s.execute(c.undock(), 30.0)
        s.execute(c.set_param("WATCHDOG_MS", 10000), 3.0)
        turn = c.turn(12.0, 100)               # two turns in place, ~16 s
        s.run_until(lambda: turn.status not in ("queued", "sent"), 3.0, "the TURN's ACK")
        assert turn.status == "acked", turn.as_dict()
        s.run_for(1.0)
        assert c.telemetry.moving, f"the TURN ended by itself: {list(c.events)}"
    finally:
        for cl in s.clients.values():
            cl.transport.close()               # gone without a STOP
    t0 = time.time()
    stop = subprocess.run([str(CLI), "stop", "--plant", str(loopback["plant"]), "--json"],
                          capture_output=True, text=True, timeout=60, cwd=REPO_ROOT)
    t1 = time.time()
    assert stop.returncode == 0, stop.stdout + stop.stderr
    res = json.loads(stop.stdout)
    assert res["via"] == "links", res
    [agv] = res["agvs"]
    assert agv["stopped"] and agv["robot_id"] == 1, agv
    time.sleep(0.2 + STAND_BOUND_S)
    told, still, v0 = _stop_times(read_jsonl(loopback["truth"]), t0)
    print(f"pipeless stop (links): took {t1 - t0:.2f} s; the OI told to stop {told - t0:.2f} s after it "
          f"started, wheels standing after {still - t0:.2f} s")
    assert v0 > 20, "the robot was not driving when `pipeless stop` started"
    assert told <= t1 and still - told <= STAND_BOUND_S


def test_sigterm_stops_every_agv_within_100_ms(loopback, tmp_path, read_jsonl):
    journal = tmp_path / "run.jsonl"
    run = _start_run_and_wait_driving(loopback, journal, read_jsonl)
    t_signal = time.time()
    run.send_signal(signal.SIGTERM)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 130, err[-2000:]
    assert json.loads(out)["status"] == "interrupted"
    _assert_ended_resumable(read_jsonl(journal))
    time.sleep(0.2 + STAND_BOUND_S)     # ground truth up to the bounds
    told, still, v0 = _stop_times(read_jsonl(loopback["truth"]), t_signal)
    print(f"SIGTERM: wheels at {v0:.0f} mm/s; the OI told to stop {1000 * (told - t_signal):.0f} ms after "
          f"the signal, wheels standing after {1000 * (still - t_signal):.0f} ms")
    assert v0 > 20, f"the AGV was not driving at speed when the signal came ({v0} mm/s)"
    assert told - t_signal <= STOP_BOUND_S, f"stopped {told - t_signal:.3f} s after SIGTERM"
    assert still - t_signal <= STAND_BOUND_S


def test_pipeless_stop_stops_a_running_plant(loopback, tmp_path, read_jsonl):
    journal = tmp_path / "run.jsonl"
    run = _start_run_and_wait_driving(loopback, journal, read_jsonl)
    try:
        t0 = time.time()
        stop = subprocess.run([str(CLI), "stop", "--plant", str(loopback["plant"]), "--json"],
                              capture_output=True, text=True, timeout=90, cwd=REPO_ROOT)
        t1 = time.time()
        out, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert stop.returncode == 0, stop.stdout + stop.stderr
    res = json.loads(stop.stdout)
    assert res["via"] == "run" and len(res["runs"]) == 1, res
    r = res["runs"][0]
    assert (r["state"], r["status"], r["pid"]) == ("ended", "interrupted", run.pid), r
    assert run.returncode == 130, err[-2000:]
    _assert_ended_resumable(read_jsonl(journal))
    assert "pipeless stop" in read_jsonl(journal)[-1]["message"]
    time.sleep(0.2 + STAND_BOUND_S)
    told, still, v0 = _stop_times(read_jsonl(loopback["truth"]), t0)
    print(f"pipeless stop (run): took {t1 - t0:.2f} s; the OI told to stop {told - t0:.2f} s after it "
          f"started, wheels standing after {still - t0:.2f} s")
    assert v0 > 20
    assert told <= t1, "`pipeless stop` returned before the AGV was told to stop"
    # The command's start-up and the run's next tick; loose for a loaded machine.
    assert told - t0 <= 10.0, f"the AGV was told to stop {told - t0:.1f} s after `pipeless stop` started"
    assert still - told <= STAND_BOUND_S


def test_pipeless_stop_says_when_the_robot_is_not_the_one_the_plant_names(loopback, tmp_path):
    """Swapped URIs: the robot that answers is stopped all the same, and the plant-file line
    of the URI is named with the robot id that answered."""
    text = loopback["plant"].read_text()
    assert text.count("robot_id: 1") == 1
    wrong = tmp_path / "swapped.yaml"
    wrong.write_text(text.replace("robot_id: 1", "robot_id: 2"))
    stop = subprocess.run([str(CLI), "stop", "--plant", str(wrong), "--json"], capture_output=True, text=True,
                          timeout=60, cwd=REPO_ROOT)
    assert stop.returncode == 0, stop.stdout + stop.stderr
    [agv] = json.loads(stop.stdout)["agvs"]
    assert agv["stopped"] and agv["robot_id"] == 1, agv
    assert f"{wrong}:" in agv["warning"] and "robot 1" in agv["warning"] and "says 2" in agv["warning"], agv
