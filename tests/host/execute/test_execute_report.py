"""The run report renders from a RunResult (no simulator needed)."""

from __future__ import annotations

from pipeless.execute.result import RunResult
from pipeless.model.plant import load_plant
from pipeless.report import write_report


def _result(**over) -> RunResult:
    """A completed one-AGV run with one hand-over, its series and `over` replacing fields."""
    fields = dict(
        recipe="r.yaml", plant="p", strategy="event", seed=0, status="completed", message="ok", completed=True,
        makespan_s=100.0, planned_makespan_s=90.0, pieces_done=1, pieces_total=1, layers_done=1, layers_total=1,
        min_sep_mm=600.0, min_sep_pair=["agv1", "agv2"], collisions=0,
        handovers=[{"agv": "agv1", "role": "agv1", "station": "mixer", "t": 10.0, "pos_mm": 3.0, "head_deg": 0.4,
                    "est_pos_mm": 3.1, "est_head_deg": 0.3, "within": True, "attempt": 1}],
        worst_pos_mm=3.0, worst_heading_deg=0.4, handovers_within=1, wall_s=5.0, realtime_factor=20.0, journal="j",
        link={"agv1": {"frames_in": 10, "rtt_mean": 0.03}})
    fields.update(over)
    res = RunResult(**fields)
    res.series = {"trajectories": {"agv1": [(0, 0.0, 0.0), (1, 100.0, 50.0)]},
                  "tasks": [{"role": "agv1", "op": "mix", "start": 10.0, "end": 40.0}],
                  "planned": [{"kind": "mix", "agv": "agv1", "start": 8.0, "end": 36.0}],
                  "battery": {"agv1": [(0.0, 90.0), (50.0, 89.0)]}, "t_offset": 0.0}
    return res


def test_report_files(tmp_path):
    res = _result()
    res.limit_s, res.limit_ratio, res.limit = 80.0, 1.25, {"kind": "optimum", "clear_s": 2.0, "dock_s": 7.0}
    acts = ["driving", "docking", "station", "waiting_station", "waiting_agv", "waiting_hardening",
            "waiting_battery", "idle"]
    res.time_budget = {"makespan_s": 100.0, "activities": acts,
                       "agvs": {"agv1": dict(zip(acts, [40.0, 10.0, 30.0, 5.0, 5.0, 0.0, 0.0, 10.0]))},
                       "critical_path": dict(zip(acts, [50.0, 10.0, 40.0, 0.0, 0.0, 0.0, 0.0, 0.0]))}
    index = write_report(res, load_plant(), tmp_path)
    text = index.read_text()
    assert "mixer" in text and "within 10 mm" in text
    assert "physical limit" in text and "80.0 s (proven optimum" in text and "1.25× the limit" in text
    assert "Where the time went" in text and "critical path" in text
    assert "resume" not in text.split("Link statistics")[1]  # a run that was never resumed
    for name in ("gantt.png", "trajectories.png", "handovers.png", "battery.png", "overview.png", "budget.png"):
        assert (tmp_path / name).stat().st_size > 1000


def _journal(path, records):
    import json
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def test_a_resumed_run_report_shows_the_history_before_the_interrupt(tmp_path):
    from pipeless.report.history import read_history

    j = tmp_path / "journal.jsonl"
    _journal(j, [
        {"type": "run", "t": 0.0, "recipe": "r.yaml"},
        {"type": "pose", "t": 1.0, "agv": "agv1", "x": 0, "y": 0, "gx": 0.0, "gy": 0.0, "battery": 99.0},
        {"type": "pose", "t": 2.0, "agv": "agv2", "x": 300, "y": 0, "gx": 300.0, "gy": 0.0, "battery": 98.0},
        {"type": "task_start", "t": 5.0, "task": "p.L0.fill", "op": "fill", "role": "agv1", "agv": "agv1", "station": "fill_by"},
        {"type": "task_end", "t": 20.0, "task": "p.L0.fill", "op": "fill", "role": "agv1", "agv": "agv1", "ok": True},
        {"type": "event", "t": 21.0, "code": "COLLISION", "agvs": ["agv1", "agv2"], "dist_mm": 330.0},
        {"type": "task_start", "t": 22.0, "task": "p.L0.mix", "op": "mix", "role": "agv1", "agv": "agv1", "station": "mixer"},
        {"type": "end", "t": 30.0, "status": "interrupted"},
        {"type": "run", "t": 30.0, "recipe": "r.yaml"},
        {"type": "resume", "t": 30.0, "from_t": 30.0},
        {"type": "pose", "t": 31.0, "agv": "agv1", "x": 50, "y": 0, "gx": 50.0, "gy": 0.0, "battery": 97.0},
        {"type": "handover", "t": 35.0, "agv": "agv1", "role": "agv1", "station": "mixer", "pos_mm": 4.0,
         "head_deg": 0.5, "est_pos_mm": 4.2, "est_head_deg": 0.4, "within": True, "attempt": 1},
    ])
    h = read_history(j)
    assert [p[0] for p in h.trajectories["agv1"]] == [1.0, 31.0]  # before and after the interrupt
    assert [(t["op"], t["start"], t["end"]) for t in h.tasks] == [("fill", 5.0, 20.0)]  # the cut mix is no task
    assert h.collisions == [{"t": 21.0, "agvs": ["agv1", "agv2"], "x": 150.0, "y": 0.0}]
    assert h.resumes == [30.0] and h.battery["agv1"][-1] == (31.0, 97.0)

    res = RunResult(
        recipe="r.yaml", plant="p", strategy="event", seed=0, status="completed", message="ok", completed=True,
        makespan_s=60.0, planned_makespan_s=50.0, pieces_done=1, pieces_total=1, layers_done=1, layers_total=1,
        min_sep_mm=330.0, min_sep_pair=["agv1", "agv2"], collisions=1, handovers=[], worst_pos_mm=4.0,
        worst_heading_deg=0.5, handovers_within=1, wall_s=5.0, realtime_factor=20.0, journal=str(j), resumed=True,
        faults={"radio_loss": 0.05, "kill_link": [["agv2", 25.0]]})
    res.series = {"trajectories": {"agv1": [(31, 50.0, 0.0)]}, "tasks": [], "planned": [],
                  "battery": {"agv1": [(1.0, 97.0)]}, "t_offset": 30.0}
    text = write_report(res, load_plant(), tmp_path / "report").read_text()
    assert "resumed at 30 s" in text and "agv1 and agv2 at 21 s" in text
    assert "radio loss 5 %" in text and "link of agv2 killed at 25 s" in text
    assert "<td>35.0</td>" in text  # the hand-over of the resumed part, from the journal
    assert "RTT mean [ms]" in text and "over the run since it was resumed at 30 s" in text


def test_report_words_and_legends_name_only_what_happened(tmp_path, monkeypatch):
    """No 'exchange', 'failed' or 'a battery exchange' legend entries in a run without them;
    the camera's figures in words, rounded; hand-over figures with one number of decimals."""
    import matplotlib.axes

    labels = []
    real = matplotlib.axes.Axes.legend

    def legend(ax, *args, **kw):
        labels.extend(h.get_label() for h in kw.get("handles") or [])
        return real(ax, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "legend", legend)
    res = _result(handovers=[{"agv": "agv1", "role": "agv1", "station": "mixer", "t": 10.0, "pos_mm": 3.0,
                              "head_deg": 0.09, "est_pos_mm": 3.14159, "est_head_deg": 0.3, "within": True,
                              "attempt": 1}],
                  vision={"frames": 2187, "dropped": 0, "detections": 8748, "localize_ms_mean": 9.16549,
                          "latency_s": 0.08})
    text = write_report(res, load_plant(), tmp_path).read_text()
    assert "mix" in labels and not {"exchange", "failed", "a battery exchange", "pickup"} & set(labels), labels
    assert "2187 frames, 0 dropped, 8748 tag detections; localizing 9.2 ms per frame (mean); frame latency 80 ms" in text
    assert "localize_ms_mean" not in text and "9.16549" not in text
    assert "<td>0.09</td>" in text and "<td>3.1</td>" in text and "3.14159" not in text


def test_gantt_labels_have_one_tick_each_and_never_overlap_for_1_to_6_agvs():
    import matplotlib.pyplot as plt

    from pipeless.report import gantt_figure

    for n in range(1, 7):
        roles = [f"a{i + 1}" for i in range(n)]
        res = _result()
        res.series = {"tasks": [{"role": r, "op": "fill", "start": 10.0, "end": 40.0} for r in roles],
                      "planned": [{"kind": "fill", "agv": r, "start": 8.0, "end": 36.0} for r in roles],
                      "t_offset": 0.0}
        fig = gantt_figure(res, None)
        ax = fig.axes[0]
        fig.canvas.draw()
        labels = [t for t in ax.get_yticklabels() if t.get_text()]
        assert sorted(t.get_text() for t in labels) == sorted(f"{r}  {w}" for r in roles for w in ("plan", "actual"))
        boxes = sorted((t.get_window_extent() for t in labels), key=lambda b: b.y0)
        for lower, upper in zip(boxes, boxes[1:]):
            assert lower.y1 <= upper.y0, f"{n} AGVs: tick labels overlap"
        # each label sits at its own bar: plan above actual within a role's row
        ys = {t.get_text(): t.get_position()[1] for t in labels}
        for i, r in enumerate(roles):
            assert ys[f"{r}  plan"] > ys[f"{r}  actual"] and abs(ys[f"{r}  plan"] - ys[f"{r}  actual"]) < 1
            if i:  # a1 on top, then a2 …
                assert ys[f"{roles[i - 1]}  actual"] > ys[f"{r}  plan"]
        plt.close(fig)
