"""`pipeless run --plan FILE` executes the plan `pipeless plan --out FILE` wrote, without
planning again, and only on the recipe and plant file it was made for: a stale, foreign or
damaged plan file is one located message, exit 2, before anything is opened."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipeless.cli import main
from pipeless.execute import run as run_mod
from pipeless.execute.journal import read_journal
from pipeless.execute.run import run_recipe

ROOT = Path(__file__).resolve().parents[3]
SMALL = ROOT / "examples/recipes/small.yaml"


def _cli(*args):
    return CliRunner(mix_stderr=False).invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    r = _cli("plan", SMALL, "--agvs", "1", "--time-limit", "3", "--out", out)
    assert r.exit_code == 0, r.stderr
    return out


def test_run_executes_the_plan_file_without_planning(plan_file, tmp_path, monkeypatch):
    def no_planning(*a, **k):
        raise AssertionError("run planned although it was given a plan")

    monkeypatch.setattr(run_mod, "_plan", no_planning)
    j = tmp_path / "j.jsonl"
    res = run_recipe(str(SMALL), journal_path=j, plan_path=plan_file, stop_after_plant_s=20.0)
    assert res.status == "interrupted"
    planned = [r for r in read_journal(j).records if r.TYPE == "plan"]
    written = json.loads(plan_file.read_text())
    assert len(planned) == 1 and planned[0].get("makespan") == written["schedule"]["makespan"]
    # the plan's own AGV choice (--agvs 1): the others only drive out of the way
    assert {t["agv"] for t in written["schedule"]["tasks"] if t["kind"] in ("fill", "mix")} == {"agv1"}
    # Resuming it plans from where the robots stand: a plan file has no place there.
    before = j.read_text()
    r = _cli("run", "--resume", j, "--plan", plan_file, "--quiet")
    assert r.exit_code == 2 and "--plan" in r.stderr and "--resume without --plan" in r.stderr, r.stderr
    assert j.read_text() == before


def test_a_stale_foreign_or_damaged_plan_is_bad_input(plan_file, tmp_path):
    edited = tmp_path / "small.yaml"
    edited.write_text(SMALL.read_text() + "\n# edited after planning\n")
    cases = [
        ([edited, "--plan", plan_file], ["made for the recipe file", str(edited)]),
        ([SMALL, "--plan", plan_file, "--plant", ROOT / "examples/plants/battery.yaml"], ["made for the plant file"]),
        ([SMALL, "--plan", plan_file, "--strategy", "classic"], ["arcs"]),
        ([SMALL, "--plan", plan_file, "--agvs", "2"], ["--agvs 2", "--agvs 1"]),
    ]
    junk = tmp_path / "junk.json"
    junk.write_text('{"format": 1, "recipe": "x"}')
    cases.append(([SMALL, "--plan", junk], [str(junk), "not a plan written by `pipeless plan --out`"]))
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    cases.append(([SMALL, "--plan", listed], [str(listed), "expected an object"]))
    cases.append(([SMALL, "--plan", tmp_path / "missing.json"], ["missing.json", "cannot read the plan"]))
    old = tmp_path / "old.json"
    d = json.loads(plan_file.read_text())
    d.pop("inputs")
    old.write_text(json.dumps(d))
    cases.append(([SMALL, "--plan", old], [str(old), "does not say which recipe and plant"]))
    rejected = tmp_path / "rejected.json"
    d = json.loads(plan_file.read_text())
    d["inputs"]["checked_ok"] = False   # as `plan --out` writes a plan its checker rejected
    rejected.write_text(json.dumps(d))
    cases.append(([SMALL, "--plan", rejected], [str(rejected), "independent check rejected"]))
    for args, words in cases:
        j = tmp_path / "j.jsonl"
        r = _cli("run", *args, "--journal", j, "--quiet")
        assert r.exit_code == 2, (args, r.exit_code, r.stderr)
        assert all(w in r.stderr for w in words) and "Traceback" not in r.stderr, (args, r.stderr)
        assert not j.exists()  # found before the run began
