"""Ctrl-C while a command plans: the command ends with the interrupted status (130) and
nothing after the plan happens: `plan` writes and prints no plan, `run` moves no AGV and
leaves no journal. (The solver's own SIGINT handling would instead end the search as if its
time had run out, and the command would carry on with the schedule found so far.)"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
DEMO = str(ROOT / "examples/recipes/demo.yaml")
PIPELESS = str(Path(sys.executable).parent / "pipeless")
# A budget far beyond the test's patience: a command that ignored the interrupt would
# still be scheduling when the test gives up on it.
LONG_BUDGET = "120"


def _interrupt_while(args: list[str], planning, cwd: Path) -> tuple[int, str, float]:
    """Start `pipeless ARGS`, wait until planning(process) says it plans, send SIGINT one
    second later; (exit code, stderr, seconds from the signal to the end)."""
    p = subprocess.Popen([PIPELESS, *args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not planning(p) and time.monotonic() < deadline:
            assert p.poll() is None, p.stderr.read()
            time.sleep(0.1)
        time.sleep(1.0)  # well inside the scheduler's budget
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        _out, err = p.communicate(timeout=30)
        return p.returncode, err, time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_ctrl_c_while_plan_schedules_ends_it_with_130(tmp_path):
    seen = []

    def scheduling(p) -> bool:
        seen.append(p.stderr.readline())  # plan says "planning: scheduling …" first
        return "scheduling" in seen[-1]

    out = tmp_path / "plan.json"
    code, err, took = _interrupt_while(["plan", DEMO, "--time-limit", LONG_BUDGET, "--out", str(out)],
                                       scheduling, tmp_path)
    assert code == 130 and "interrupted" in err, (code, seen, err)
    assert not out.exists() and "makespan" not in err
    assert took < 20, f"the interrupt took {took:.1f} s to end the command"


def test_ctrl_c_while_run_plans_moves_nothing_and_leaves_no_journal(tmp_path):
    journal = tmp_path / "j.jsonl"   # written just before the run plans
    code, err, took = _interrupt_while(["run", DEMO, "--time-limit", LONG_BUDGET, "--journal", str(journal),
                                        "--quiet"], lambda p: journal.exists(), tmp_path)
    assert code == 130 and "interrupted while" in err and "no AGV was moved" in err, (code, err)
    assert not journal.exists(), journal.read_text()[:500]
    assert took < 20, f"the interrupt took {took:.1f} s to end the run"
