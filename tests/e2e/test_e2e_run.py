"""End to end: `pipeless run` on the simulated plant (firmware, camera and stations in the loop).

Short instances only (examples/recipes/small.yaml: one piece, two layers), so the whole file
stays within a few minutes. The demo itself is `make demo`; its figures come from
`pipeless bench run`.
"""

from __future__ import annotations

import json
import os
import random
from collections import Counter
from pathlib import Path

from pipeless.execute.journal import load_resume_state
from pipeless.execute.run import run_recipe

REPO_ROOT = Path(__file__).resolve().parents[2]

SMALL = str(REPO_ROOT / "examples" / "recipes" / "small.yaml")


def layer_done_counts(journal: Path) -> Counter:
    recs = [json.loads(line) for line in journal.read_text().splitlines() if line.strip()]
    return Counter((r["piece"], r["layer"]) for r in recs if r["type"] == "layer_done")


def test_short_run_completes(tmp_path):
    res = run_recipe(SMALL, journal_path=tmp_path / "j.jsonl", time_limit_s=2, report_dir=tmp_path / "rep")
    assert res.completed, res.message
    assert res.collisions == 0
    assert res.handovers and all(h["pos_mm"] <= 10.0 and h["head_deg"] <= 1.0 for h in res.handovers)
    assert layer_done_counts(tmp_path / "j.jsonl") == {("chip", 0): 1, ("chip", 1): 1}
    assert (tmp_path / "rep" / "index.html").exists() and (tmp_path / "rep" / "gantt.png").exists()
    # the physical limit bounds the plan and the run, and the report says it
    assert res.limit_s is not None and 0 < res.limit_s <= min(res.planned_makespan_s, res.makespan_s)
    assert abs(res.limit_ratio - res.makespan_s / res.limit_s) < 1e-3
    assert "physical limit" in (tmp_path / "rep" / "index.html").read_text()
    # where the time went: each AGV's budget (and the critical path's) adds up to the makespan
    tb = res.time_budget
    assert set(tb["agvs"]) == {"agv1", "agv2", "agv3", "agv4"}
    for agv, d in list(tb["agvs"].items()) + [("critical path", tb["critical_path"])]:
        assert abs(sum(d.values()) - res.makespan_s) <= 0.1, (agv, d, res.makespan_s)
    assert tb["agvs"]["agv1"]["driving"] > 0 and tb["agvs"]["agv1"]["station"] > 0
    assert (tmp_path / "rep" / "budget.png").stat().st_size > 1000


def test_kill_at_random_moment_and_resume_finishes_every_piece_once(tmp_path):
    seed = int(os.environ.get("PIPELESS_E2E_SEED", "7"))
    t_kill = random.Random(seed).uniform(40.0, 420.0)
    j = tmp_path / "j.jsonl"
    first = run_recipe(SMALL, journal_path=j, time_limit_s=2, stop_after_plant_s=t_kill)
    assert first.status == "interrupted"
    # A power cut also tears the last line of the journal.
    data = j.read_bytes()
    j.write_bytes(data[:-7])
    st = load_resume_state(j)
    assert st.torn_tail and not st.completed
    res = run_recipe(None, resume=j, time_limit_s=2)
    assert res.completed, f"killed at {t_kill:.0f} s: {res.message}"
    assert res.collisions == 0
    assert layer_done_counts(j) == {("chip", 0): 1, ("chip", 1): 1}, f"killed at {t_kill:.0f} s"
    recs = [json.loads(line) for line in j.read_text().splitlines()]
    # No station step was done twice for a layer (skipped steps are journaled as such).
    steps = Counter((r["piece"], r["layer"], r["op"], r["station"]) for r in recs
                    if r["type"] == "task_end" and r.get("op") in ("fill", "mix") and r.get("ok")
                    and not r.get("skipped"))
    assert all(n == 1 for n in steps.values()), steps


def test_link_death_stops_the_agv_and_ends_resumable(tmp_path):
    j = tmp_path / "j.jsonl"
    # at t=27 s agv1 drives its first long leg at full speed (~185 mm/s)
    res = run_recipe(SMALL, journal_path=j, time_limit_s=2, faults="kill-link=agv1@27")
    assert res.status == "stopped" and "link lost to agv1" in res.message and "--resume" in res.message
    f = res.link_death["agv1"]          # ground truth, measured by the executor every tick
    assert f["speed_at_kill_mm_s"] > 150, f"agv1 was not driving fast when its link died: {f}"
    # Issue 6: the AGV stops within 0.6 s of its link dying. "Stopped" = both true wheel
    # speeds <= 10 mm/s (execute/result.py STOPPED_BELOW_MM_S), which leaves < 1 mm to go.
    assert f["stopped_s"] is not None and f["stopped_s"] <= 0.6, f
    assert f["travelled_after_stopped_mm"] < 1.0, f
    # the firmware watchdog (250 ms) commanded the Create to 0 first; exact 0 comes ~0.2 s
    # after "stopped" (the servo's exponential tail)
    assert res.stop_latency_s["agv1"] <= 0.3
    assert res.rest_latency_s["agv1"] <= 0.9
    assert res.collisions == 0
    st = load_resume_state(j)
    assert not st.completed and st.ended.status == "stopped"
    # The link is back: the resumed run finishes every layer exactly once.
    res = run_recipe(None, resume=j, time_limit_s=2)
    assert res.completed, res.message
    assert res.collisions == 0
    assert layer_done_counts(j) == {("chip", 0): 1, ("chip", 1): 1}


def test_faults_run_completes_without_collision(tmp_path):
    res = run_recipe(SMALL, journal_path=tmp_path / "j.jsonl", time_limit_s=2,
                     faults="radio-loss=0.05,latency=100ms,jitter=50ms,camera-drop=0.02")
    assert res.collisions == 0
    assert res.completed, res.message


def test_battery_scenario_exchanges_and_completes(tmp_path):
    res = run_recipe(str(REPO_ROOT / "examples" / "recipes" / "battery-exchange.yaml"),
                     str(REPO_ROOT / "examples" / "plants" / "battery.yaml"),
                     journal_path=tmp_path / "j.jsonl", time_limit_s=2)
    assert res.completed, res.message
    assert [(e["low"], e["spare"]) for e in res.exchanges] == [("agv1", "agv4")]
    assert res.exchanges[0]["low_battery"] < 30.0
    assert res.collisions == 0
    # the exchange is in the time budget: both AGVs it swaps wait for it a while
    agvs = res.time_budget["agvs"]
    assert agvs["agv1"]["waiting_battery"] > 0 and agvs["agv4"]["waiting_battery"] > 0, agvs
    for agv, d in agvs.items():
        assert abs(sum(d.values()) - res.makespan_s) <= 0.1, (agv, d, res.makespan_s)
