"""Resume anywhere: the demo, run as a user runs it (`pipeless run demo.yaml --report R` in
its own process), is interrupted with SIGINT — a user's Ctrl-C — at eight plant times
spread over the run, one interrupt after the other, each time resumed with `pipeless run
--resume R/journal.jsonl`. Every resume plans from where the AGVs really stand (docked, part
way down a lane, on the floor, carrying a vessel): a carrier goes on with its layer and puts
the vessel down in storage, all planned, routed and checked moves, and the run completes with every layer done exactly
once and no two AGVs ever touching. The longer sweep is `pipeless bench resume`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from pipeless.execute.resume_sweep import journal_outcome

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "examples/recipes/demo.yaml"
PIPELESS = [str(Path(sys.executable).parent / "pipeless")]
# Absolute plant seconds, counted across the resumes. Each resumed segment first gets every
# AGV out of the way — a carrier going on with its layer (the fills left, the mixer) and
# putting its vessel down — and every AGV home (under a minute of plant time), then goes on
# with the recipe, so 100 s apart every segment does some of both; the run, interrupted
# eight times, ends after ~1000 s, so the interrupts spread over all of it.
TIMES = [150.0, 250.0, 350.0, 450.0, 550.0, 650.0, 750.0, 850.0]
SEGMENT_WALL_S = 900  # one segment's wall-time limit on a loaded machine


def _last_t(journal: Path, pos: int, last: float) -> tuple[int, float]:
    """The newest plant time in the journal's complete lines after byte `pos`."""
    try:
        with open(journal, "rb") as fh:
            fh.seek(pos)
            data = fh.read()
    except FileNotFoundError:
        return pos, last
    end = data.rfind(b"\n") + 1
    for line in data[:end].splitlines():
        last = max(last, float(json.loads(line).get("t", last)))
    return pos + end, last


def _segment(args: list[str], journal: Path, interrupt_at: float | None) -> tuple[int, str, float]:
    """Run `pipeless run ARGS`; with interrupt_at, send it SIGINT once the journal reaches
    that plant time. Returns (exit code, stderr's tail, plant time at the interrupt)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(PIPELESS + ["run", *args, "--quiet", "--time-limit", "2"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    pos, last, sent = 0, -1.0, None
    deadline = time.monotonic() + SEGMENT_WALL_S
    try:
        while proc.poll() is None and time.monotonic() < deadline:
            if interrupt_at is not None and sent is None:
                pos, last = _last_t(journal, pos, last)
                if last >= interrupt_at:
                    proc.send_signal(signal.SIGINT)
                    sent = last
            time.sleep(0.05)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode is not None
    return proc.returncode, (out + err)[-2000:], sent


def test_demo_interrupted_eight_times_with_sigint_completes_every_layer_once(tmp_path):
    report = tmp_path / "R"
    journal = report / "journal.jsonl"
    stops = []
    for n, at in enumerate(TIMES + [None]):
        args = [str(DEMO), "--report", str(report)] if n == 0 else ["--resume", str(journal)]
        rc, tail, sent = _segment(args, journal, at)
        if at is None:
            assert rc == 0, tail
            break
        # Ctrl-C ends the run resumable: exit code 130, an 'interrupted' end record.
        assert rc == 130 and sent is not None, (at, rc, tail)
        ends = [json.loads(x) for x in journal.read_text().splitlines() if '"type":"end"' in x]
        assert ends[-1]["status"] == "interrupted", ends[-1]
        stops.append(ends[-1]["t"])
    # Eight interrupts, in order, each soon after its target.
    assert len(stops) == len(TIMES)
    for want, got in zip(TIMES, stops):
        assert want <= got < want + 30.0, (want, got)
    o = journal_outcome(journal)
    assert o["status"] == "completed" and o["resumes"] == len(TIMES), o
    assert o["layers_once"] == o["layers"] and not o["layers_repeated"] and not o["layers_missing"], o
    assert o["collision_events"] == 0, o


def test_one_agv_without_a_park_pose_stopped_while_carrying_resumes(tmp_path):
    """avr-test.yaml's only AGV has no park pose and there is no charger: stopped (a power
    cut) on its way into fill_rb's lane with the vessel aboard, the resume goes on with the
    layer — backs out, docks at fill_rb again, fills, mixes, puts the vessel down in storage
    — and then takes the AGV to its start pose in the plant file. The vessel is never put
    back into storage unfinished."""
    from pipeless.execute.run import run_recipe

    journal = tmp_path / "j.jsonl"
    first = run_recipe(ROOT / "examples/recipes/avr-one-layer.yaml", ROOT / "examples/plants/avr-test.yaml",
                       journal_path=journal, time_limit_s=1, stop_after_plant_s=45.0)
    assert first.status == "interrupted"
    recs = [json.loads(x) for x in journal.read_text().splitlines()]
    assert [r["at"] for r in recs if r["type"] == "vessel"][-1] == "agv:agv1"
    n0 = len(recs)
    res = run_recipe(None, resume=journal, time_limit_s=1)
    assert res.completed and res.collisions == 0, res.message
    recs = [json.loads(x) for x in journal.read_text().splitlines()][n0:]
    assert not any(r["type"] == "vessel" and r.get("recovered_from") for r in recs)
    ends = [r["task"] for r in recs if r["type"] == "task_end" and r.get("op")]
    assert ends == ["agv1.get_out_fill_fill_rb", "agv1.get_out_mix", "agv1.get_out_store"], ends
    o = journal_outcome(journal)
    assert o["layers_once"] == o["layers"] == 1 and o["collision_events"] == 0, o
