"""A RunControl stop request ends a running run like Ctrl-C: status interrupted, the
journal's end record, resumable."""

from pathlib import Path

from pipeless.execute.journal import load_resume_state
from pipeless.execute.run import run_recipe
from pipeless.execute.run_control import RunControl

SMALL = Path(__file__).resolve().parents[3] / "examples" / "recipes" / "small.yaml"


def test_a_stop_request_ends_the_run_like_ctrl_c(tmp_path):
    control = RunControl()
    seen = []

    def progress(p):
        seen.append(p["t"])
        if p["t"] >= 20.0:
            control.request_stop("stop from a test")
            control.request_stop("a second request changes nothing")

    j = tmp_path / "j.jsonl"
    res = run_recipe(str(SMALL), journal_path=j, time_limit_s=2, on_progress=progress,
                     control=control)
    assert res.status == "interrupted" and "--resume" in res.message
    assert control.stop_reason == "stop from a test"
    st = load_resume_state(j)
    assert not st.completed and st.ended.status == "interrupted"
    assert max(seen) < 30.0     # it stopped at once, not at the end of the recipe


def test_a_stop_request_ends_the_recovery_of_a_resumed_run(tmp_path):
    """A resume first brings the vessels on AGVs back to storage (the plan's first moves); a
    stop then ends it too."""
    j = tmp_path / "j.jsonl"
    first = run_recipe(str(SMALL), journal_path=j, time_limit_s=2, stop_after_plant_s=60.0)
    assert first.status == "interrupted"
    assert load_resume_state(j).vessels["chip"]["at"].startswith("agv:"), "nothing to recover at 60 s"
    control = RunControl()
    control.request_stop("stop during the recovery")
    res = run_recipe(None, resume=j, time_limit_s=2, control=control)
    assert res.status == "interrupted" and "--resume" in res.message, res.message
    st = load_resume_state(j)
    assert not st.completed and st.ended.status == "interrupted"
    assert st.ended.message.startswith("stop during the recovery"), st.ended.message
    # Stopped before the recovery moved anything: the vessel is still on its AGV.
    assert st.vessels["chip"]["at"].startswith("agv:"), st.vessels
