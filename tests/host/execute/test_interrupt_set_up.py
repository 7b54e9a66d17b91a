"""Ctrl-C after the plant is opened and before the run loop starts (building the executor)
ends the run as one while planning does: exit 130, STOP to the robots and the session closed,
a fresh run's journal deleted, a resumed run's journal still resumable."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeless.execute import run as run_mod
from pipeless.execute.journal import load_resume_state
from pipeless.execute.run import RunError, run_recipe
from pipeless.execute.run_control import RunControl

SMALL = Path(__file__).resolve().parents[3] / "examples" / "recipes" / "small.yaml"


def _ctrl_c_in_executor(monkeypatch) -> list[str]:
    """Ctrl-C arrives while the executor is built; returns what the run did about it."""
    calls: list[str] = []
    stop_all = run_mod._stop_all
    monkeypatch.setattr(run_mod, "_stop_all", lambda session: (calls.append("stop"), stop_all(session)))

    def interrupted(strategy, plant, actions, rig, *args, **kw):
        close = rig.session.close
        rig.session.close = lambda: (calls.append("close"), close())
        raise KeyboardInterrupt

    monkeypatch.setattr(run_mod, "_make_executor", interrupted)
    return calls


def test_a_fresh_run_leaves_no_journal(tmp_path, monkeypatch):
    calls = _ctrl_c_in_executor(monkeypatch)
    j = tmp_path / "j.jsonl"
    with pytest.raises(RunError, match="interrupted before the run started") as e:
        run_recipe(str(SMALL), journal_path=j, time_limit_s=1, use_agvs=1)
    assert e.value.exit_code == 130
    assert calls == ["stop", "close"]
    assert not j.exists()


def test_a_resumed_run_stays_resumable(tmp_path, monkeypatch):
    control = RunControl()
    j = tmp_path / "j.jsonl"

    def progress(p):
        if p["t"] >= 15.0:
            control.request_stop("first part")

    first = run_recipe(str(SMALL), journal_path=j, time_limit_s=1, use_agvs=1, on_progress=progress, control=control)
    assert first.status == "interrupted"
    before = load_resume_state(j)
    calls = _ctrl_c_in_executor(monkeypatch)
    with pytest.raises(RunError, match="interrupted before the run started") as e:
        run_recipe(None, resume=str(j), time_limit_s=1)
    assert e.value.exit_code == 130 and calls == ["stop", "close"]
    after = load_resume_state(j)   # still a journal one can resume from, at the same point
    assert not after.completed
    # (the STOPs sent are journaled: the time line may move on by a tick or two, never back)
    assert after.finished_layers == before.finished_layers and before.t <= after.t < before.t + 1.0
