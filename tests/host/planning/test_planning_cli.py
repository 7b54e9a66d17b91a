"""`pipeless plan`, `pipeless schedule`, `pipeless bench plan` from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import yaml
from click.testing import CliRunner

from pipeless.cli import main

ROOT = Path(__file__).resolve().parents[3]
SMALL = str(ROOT / "examples/recipes/small.yaml")


def _run(*args):
    return CliRunner(mix_stderr=False).invoke(main, list(args))


def test_schedule_json():
    r = _run("schedule", SMALL, "--time-limit", "3", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert {"makespan", "lower_bound", "gap", "proven_optimal", "tasks"} <= set(d)
    assert d["proven_optimal"] and d["tasks"]
    assert {"id", "piece", "layer", "kind", "station", "agv", "start", "end"} <= set(d["tasks"][0])


def test_plan_writes_report_and_plan(tmp_path):
    out = tmp_path / "plan.json"
    r = _run("plan", SMALL, "--time-limit", "3", "--out", str(out), "--report", str(tmp_path / "rep"), "--json")
    assert r.exit_code == 0, r.stderr + r.stdout
    d = json.loads(r.stdout)
    assert d["check"]["ok"] and d["check"]["acyclic"]
    assert (tmp_path / "rep" / "gantt.png").stat().st_size > 10000
    assert (tmp_path / "rep" / "paths.png").stat().st_size > 10000
    plan = json.loads(out.read_text())
    assert plan["format"] == 1 and set(plan["routes"]["agvs"]) >= {"agv1", "agv2"}


def test_invalid_recipe_is_a_located_error_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("pieces:\n  - name: a\n    layers:\n      - {colours: [purple], volume_ml: 10}\n")
    r = _run("plan", str(bad))
    assert r.exit_code != 0
    assert f"{bad}:4:20:" in r.stderr and "purple" in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_invalid_plant_is_a_located_error(tmp_path):
    bad = tmp_path / "plant.yaml"
    bad.write_text((ROOT / "examples/plants/default.yaml").read_text().replace("capacity: 6", "capacity: -1"))
    r = _run("schedule", SMALL, "--plant", str(bad))
    assert r.exit_code != 0 and f"{bad}:" in r.stderr and "capacity" in r.stderr


def test_bench_plan_json_keys():
    r = _run("bench", "plan", "--instances", "2", "--pieces", "1-2", "--layers", "1-2", "--time-limit", "2", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    for k in ("instances", "proven_optimal", "max_gap_pct", "max_solve_s", "router_ms_max", "router_wall_ms_max",
              "checker_violations", "min_sep_mm"):
        assert k in d
    assert d["instances"] == 2
    # The router's figure is the slowest group's CPU time over every attempt of every instance.
    assert d["router_ms_max"] == max(row["router_ms_max_group"] for row in d["rows"]) > 0


def test_plan_report_legends_name_only_what_is_drawn(tmp_path, monkeypatch):
    """The Gantt legend lists the task kinds the schedule has (no 'exchange' without one), the
    title counts in words ('1 piece'), and the paths legend marks an AGV that never moves."""
    import matplotlib.axes

    legends, titles = [], []
    real_legend, real_title = matplotlib.axes.Axes.legend, matplotlib.axes.Axes.set_title

    def legend(ax, *args, **kw):
        handles = kw.get("handles") or (args[0] if args else [])
        labels = list(args[1]) if len(args) > 1 else [h.get_label() for h in handles]
        legends.append(labels)
        return real_legend(ax, *args, **kw)

    def set_title(ax, text, *args, **kw):
        titles.append(text)
        return real_title(ax, text, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "legend", legend)
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title", set_title)
    r = _run("plan", SMALL, "--time-limit", "2", "--report", str(tmp_path / "rep"))
    assert r.exit_code == 0, r.stderr
    gantt_labels, paths_labels = legends
    assert "exchange" not in gantt_labels and {"pickup", "fill", "mix", "store", "travel"} <= set(gantt_labels)
    assert "1 piece," in titles[0] and "1 pieces" not in titles[0], titles[0]
    assert "agv4 (does not move)" in paths_labels, paths_labels


def test_agvs_that_may_not_be_moved_are_bad_input_before_planning(tmp_path):
    """--agvs counts and names only AGVs that may be moved; a plant where none may be moved
    is bad input too. Every command says so with exit 2 before it schedules anything."""
    text = (ROOT / "examples/plants/default.yaml").read_text()
    one_fixed = tmp_path / "one-fixed.yaml"
    one_fixed.write_text(text.replace('uri: "sim://agv2",', 'uri: "sim://agv2", movable: false,'))
    none_move = tmp_path / "none-move.yaml"
    none_move.write_text(text.replace('model: create1,', 'model: create1, movable: false,'))
    cases = [(one_fixed, ["--agvs", "4"], "give 1 to 3"),
             (one_fixed, ["--agvs", "agv3,agv2"], "'agv2' may not be moved"),
             (none_move, [], f"{none_move}: no AGV of plant")]
    for plant, flags, words in cases:
        for cmd in (["schedule"], ["plan"], ["run", "--quiet", "--report", str(tmp_path / "rep")]):
            r = _run(*cmd[:1], SMALL, *cmd[1:], "--plant", str(plant), *flags)
            assert r.exit_code == 2 and words in r.stderr, (cmd, flags, r.exit_code, r.stderr)
            assert "planning" not in r.stderr, r.stderr


def _strict_json(text: str):
    """JSON as every parser reads it: Infinity and NaN are not JSON."""
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


def _one_agv_plant(tmp_path) -> Path:
    doc = yaml.safe_load((ROOT / "examples/plants/default.yaml").read_text())
    doc["agvs"] = doc["agvs"][:1]
    one = tmp_path / "one.yaml"
    one.write_text(yaml.safe_dump(doc))
    return one


def test_a_short_gantt_keeps_its_legend_off_the_axis_label(tmp_path, monkeypatch):
    """Few rows (one AGV) make a short chart; the legend below it must still clear the label."""
    import matplotlib.figure

    boxes = []
    real_savefig = matplotlib.figure.Figure.savefig

    def savefig(fig, path, *args, **kw):
        if Path(path).name == "gantt.png":
            fig.canvas.draw()  # lays the label out where it is drawn
            r = fig.canvas.get_renderer()
            ax = fig.axes[0]
            boxes.append((ax.get_legend().get_window_extent(r), ax.xaxis.label.get_window_extent(r)))
        return real_savefig(fig, path, *args, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    red = tmp_path / "red.yaml"   # one filling station: five rows in all
    red.write_text("pieces:\n  - name: p\n    layers:\n      - {colours: [red], volume_ml: 30}\n")
    r = _run("plan", str(red), "--plant", str(_one_agv_plant(tmp_path)), "--time-limit", "1", "--report", str(tmp_path / "rep"))
    assert r.exit_code == 0, r.stderr
    [(legend, label)] = boxes
    assert legend.y1 < label.y0, f"the legend (top {legend.y1:.0f} px) covers the x label (bottom {label.y0:.0f} px)"


def test_a_single_agv_has_no_separation_and_says_so(tmp_path):
    """One AGV: no pair, so no separation. --json gives null (Python would write Infinity,
    which jq and browsers reject) and the text a dash, not 'inf mm'."""
    one = _one_agv_plant(tmp_path)
    r = _run("plan", SMALL, "--plant", str(one), "--time-limit", "1", "--json")
    assert r.exit_code == 0, r.stderr
    d = _strict_json(r.stdout)
    assert d["check"]["min_separation_mm"] is None and d["check"]["robust_min_separation_mm"] is None
    r = _run("plan", SMALL, "--plant", str(one), "--time-limit", "1")
    assert r.exit_code == 0 and "min separation — " in r.stdout and "inf" not in r.stdout, r.stdout
    r = _run("bench", "plan", "--plant", str(one), "--instances", "1", "--pieces", "1", "--layers", "1",
             "--time-limit", "1", "--json")
    assert r.exit_code == 0, r.stderr
    assert _strict_json(r.stdout)["rows"][0]["min_sep_mm"] is None


def test_an_agv_fixed_in_a_lane_the_recipe_needs_is_bad_input(tmp_path):
    text = (ROOT / "examples/plants/default.yaml").read_text()
    f = tmp_path / "p.yaml"
    f.write_text(text.replace("start_docked: charger1, spare: true}", "start_docked: mixer, spare: true, movable: false}"))
    for cmd in ("schedule", "plan"):
        r = _run(cmd, SMALL, "--plant", str(f), "--time-limit", "2")
        assert r.exit_code == 2, (cmd, r.stderr)
        assert f"{f}:" in r.stderr and "agv4 starts docked at 'mixer'" in r.stderr and "Traceback" not in r.stderr


def test_bench_plan_only_runs_the_chosen_instances_of_the_same_set():
    whole = _run("bench", "plan", "--instances", "3", "--pieces", "1", "--layers", "1", "--time-limit", "1", "--json")
    assert whole.exit_code == 0, whole.stderr
    part = _run("bench", "plan", "--instances", "3", "--pieces", "1", "--layers", "1", "--time-limit", "1",
                "--only", "3,2", "--json")
    assert part.exit_code == 0, part.stderr
    rows, chosen = json.loads(whole.stdout)["rows"], json.loads(part.stdout)
    assert [r["instance"] for r in chosen["rows"]] == [2, 3] and chosen["instances"] == 2
    for r in chosen["rows"]:
        same = rows[r["instance"] - 1]
        assert (r["agvs"], r["layers"], r["makespan"]) == (same["agvs"], same["layers"], same["makespan"])
    for bad in ("0", "4", "2,x", ""):
        r = _run("bench", "plan", "--instances", "3", "--only", bad)
        assert r.exit_code == 2 and "--only" in r.stderr and "Traceback" not in r.stderr, (bad, r.stderr)


def test_the_time_limit_bounds_the_wall_time_a_user_waits_for_the_schedule():
    """`schedule --time-limit T` takes at most T of wall time for the scheduling, the warm
    start and every round included (measured in the process, without the interpreter's
    start-up); and the bound holds where only it can end the search: a deterministic budget
    far beyond it."""
    import time

    from pipeless.planning.recipe import load_recipe
    from pipeless.planning.schedule import schedule
    from pipeless.model.plant import load_plant

    six = str(ROOT / "examples/recipes/six-by-three.yaml")
    recipe, plant = load_recipe(six), load_plant()
    t0 = time.perf_counter()
    sched = schedule(recipe, plant, time_limit_s=120.0, wall_limit_s=1.5)
    # (the solver notices its wall limit between steps: a busy machine makes those long)
    assert time.perf_counter() - t0 < 1.5 + 1.0 and sched.tasks
    assert sched.solver_capped and any("used the 1.5 s of wall time it was given" in w for w in sched.warnings), sched.warnings
    t0 = time.perf_counter()
    r = _run("schedule", six, "--time-limit", "1.5", "--json")
    took = time.perf_counter() - t0
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["tasks"] and d["makespan"] > 0
    # The schedule's own clock and the whole command (loading, checking, printing) on top.
    assert d["solve_s"] <= 1.5 + 1.0, d["solve_s"]
    assert took < 1.5 + 4.0, took
