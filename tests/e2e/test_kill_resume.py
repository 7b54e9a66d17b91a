"""SIGKILL at 20 random points of one run, each followed by a resume: every fill and mix is
done exactly once, every layer finished exactly once, no vessel lost.

The run is examples/recipes/small.yaml (one piece, two layers) on the default simulated
plant with the SIL firmware. Each segment is a child process that kills itself (SIGKILL, no clean-up of any kind) right before
or right after its K-th journal write, K drawn from a seeded generator; the journal writes
happen everywhere in the run (commands, events, poses, task ends, PLC commands), so the kills
land in every phase: planning, a resume's put-back moves, driving, docking, at the stations.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from collections import Counter
from pathlib import Path

from pipeless.execute.journal import load_resume_state

REPO_ROOT = Path(__file__).resolve().parents[2]
PLANT = str(REPO_ROOT / "examples" / "plants" / "default.yaml")
RECIPE = REPO_ROOT / "examples" / "recipes" / "small.yaml"
KILLS = 20

# The child: run (or resume) and SIGKILL itself at journal write number K.
CHILD = r"""
import os, signal, sys
from pipeless.execute import journal
from pipeless.execute.run import run_recipe

recipe, plant, path, resume, k, before = sys.argv[1:7]
k, before = int(k), before == "1"
write, count = journal.Journal.write, [0]

def killing_write(self, *args, **kw):
    count[0] += 1
    if count[0] == k and before:
        os.kill(os.getpid(), signal.SIGKILL)
    write(self, *args, **kw)
    if count[0] == k:
        os.kill(os.getpid(), signal.SIGKILL)

journal.Journal.write = killing_write
if resume == "1":
    res = run_recipe(None, resume=path, time_limit_s=1)
else:
    res = run_recipe(recipe, plant, journal_path=path, time_limit_s=1)
sys.exit(0 if res.completed else 1)
"""


def segment(recipe, journal, resume: bool, k: int, before: bool) -> int:
    proc = subprocess.run([sys.executable, "-c", CHILD, str(recipe), PLANT, str(journal),
                           "1" if resume else "0", str(k), "1" if before else "0"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode in (0, -9), proc.stderr[-3000:]
    return proc.returncode


def test_sigkill_at_20_random_points_then_resume_does_everything_once(tmp_path):
    rng = random.Random(19)
    recipe = RECIPE
    j = tmp_path / "j.jsonl"
    kills, rc = 0, -9
    while kills < KILLS and rc == -9:
        # the first segment must at least write the run record, or there is nothing to resume
        k = rng.randint(2 if kills == 0 else 1, 150)
        rc = segment(recipe, j, kills > 0, k, rng.random() < 0.5)
        kills += rc == -9
        if rc == -9:
            st = load_resume_state(j)   # every killed journal reads (no located error)
            assert not st.completed
    assert kills == KILLS, f"the run finished after only {kills} kills; draw later kill points"
    assert segment(recipe, j, True, 10**9, False) == 0   # the last resume runs to the end

    st = load_resume_state(j)
    assert st.completed and st.resumes == KILLS
    assert st.vessels["chip"]["at"] == "storage"
    recs = [json.loads(line) for line in j.read_text().splitlines()]
    assert Counter((r["piece"], r["layer"]) for r in recs if r["type"] == "layer_done") == \
        {("chip", 0): 1, ("chip", 1): 1}
    done = Counter((r["layer"], r["op"]) for r in recs if r["type"] == "task_end" and r["ok"]
                   and r.get("op") in ("fill", "mix") and not r.get("skipped"))
    assert done == {(0, "fill"): 1, (0, "mix"): 1, (1, "fill"): 1, (1, "mix"): 1}, done
