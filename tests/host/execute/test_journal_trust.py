"""A journal you can trust: strict, located reading; bound to its recipe and plant; never
silently overwritten; durable before every PLC command."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipeless.execute import journal as jmod
from pipeless.execute.durable_stations import DurableStations
from pipeless.execute.journal import (EventCode, Journal, JournalError, file_sha256,
                                      load_resume_state)
from pipeless.execute.run import RunError, run_recipe
from pipeless.model.plant import DEFAULT_PLANT
from pipeless.protocol import SPEC
from pipeless.stations.base import DONE, DeviceOp, StationDriver

REPO_ROOT = Path(__file__).resolve().parents[3]
SMALL = REPO_ROOT / "examples" / "recipes" / "small.yaml"
ONE_LAYER = REPO_ROOT / "examples" / "recipes" / "avr-one-layer.yaml"


def run_rec(recipe=SMALL, plant=DEFAULT_PLANT, layers=2) -> dict:
    return {"type": "run", "t": 0, "recipe": str(recipe), "plant": None,
            "recipe_sha256": file_sha256(recipe), "plant_sha256": file_sha256(plant),
            "pieces": ["chip"], "layers": [["chip", i] for i in range(layers)]}


def layer0(agv_holds_vessel: bool) -> list[dict]:
    """Layer 0 of chip up to its mix; the vessel still on agv1 unless stored."""
    task = {"piece": "chip", "layer": 0, "agv": "agv1", "ok": True}
    recs = [{"type": "vessel", "t": 5, "piece": "chip", "at": "agv:agv1"},
            {"type": "task_end", "t": 9, "task": "chip.L0.fill", "op": "fill", "station": "fill_rb", **task},
            {"type": "task_end", "t": 20, "task": "chip.L0.mix", "op": "mix", "station": "mixer", **task}]
    if not agv_holds_vessel:
        recs.append({"type": "vessel", "t": 30, "piece": "chip", "at": "storage", "slot": 1})
    return recs


def write(path, records, tail: str = "") -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in records) + tail)


def error_of(path) -> str:
    with pytest.raises(JournalError) as info:
        load_resume_state(path)
    return str(info.value)


def test_a_consistent_journal_reads(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(False), {"type": "layer_done", "t": 31, "piece": "chip", "layer": 0}])
    st = load_resume_state(p)
    assert st.finished_layers == {("chip", 0)} and st.vessels["chip"]["at"] == "storage"


def test_forged_layer_done_for_a_vessel_still_on_an_agv_is_located(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True), {"type": "layer_done", "t": 31, "piece": "chip", "layer": 0}])
    msg = error_of(p)
    assert msg.startswith(f"{p}:5:") and "on agv1" in msg, msg


@pytest.mark.parametrize("forged, why", [
    ({"type": "layer_done", "t": 31, "piece": "chip", "layer": 1}, "never mixed"),
    ({"type": "layer_done", "t": 31, "piece": "chip", "layer": 7}, "no layer 8"),
    ({"type": "layer_done", "t": 31, "piece": "dot", "layer": 0}, "no layer 1"),
    ({"type": "end", "t": 40, "status": "completed"}, "says completed"),
])
def test_inconsistent_records_are_located(tmp_path, forged, why):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(False), forged])
    msg = error_of(p)
    assert msg.startswith(f"{p}:6:") and why in msg, msg


def test_a_layer_finished_twice_is_located(tmp_path):
    p = tmp_path / "j.jsonl"
    done = {"type": "layer_done", "t": 31, "piece": "chip", "layer": 0}
    write(p, [run_rec(), *layer0(False), done, done])
    assert error_of(p).startswith(f"{p}:7:")


@pytest.mark.parametrize("bad, why", [
    ({"type": "task_end", "t": 9, "piece": "chip", "layer": 0, "ok": True}, "no 'task'"),
    ({"type": "layer_done", "t": 9, "piece": "chip", "layer": "0"}, "'layer' must be int"),
    ({"type": "vessel", "t": 9, "piece": 3, "at": "storage"}, "'piece' must be str"),
    ({"type": "pose", "t": "late", "agv": "agv1", "x": 0, "y": 0, "th": 0}, "plant time"),
    ({"type": "event", "t": 9, "agv": "agv1", "code": "TELEPORTED"}, "not an EventCode"),
    ({"type": "end", "t": 9, "status": "great"}, "end status"),
    ({"type": "warp", "t": 9}, "unknown record type"),
    ({"type": "task_end", "t": 9}, "no 'task', 'ok'"),   # a record cut to valid JSON
    (["task_end"], "not a journal record"),
])
def test_malformed_records_are_located_errors(tmp_path, bad, why):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), {"type": "pose", "t": 1, "agv": "agv1", "x": 0, "y": 0, "th": 0}, bad])
    msg = error_of(p)
    assert msg.startswith(f"{p}:3:") and why in msg, msg


def test_truncated_record_before_the_end_is_located(tmp_path):
    p = tmp_path / "j.jsonl"
    lines = [json.dumps(r) for r in (run_rec(), *layer0(True))]
    lines[2] = lines[2][:25]  # cut mid-record, more records follow
    p.write_text("\n".join(lines) + "\n")
    msg = error_of(p)
    assert msg.startswith(f"{p}:3:") and "not a JSON record" in msg, msg


def test_torn_last_line_is_the_only_damage_accepted(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True)], tail='{"type":"task_end","t":31,"ta')
    st = load_resume_state(p)
    assert st.torn_tail and st.vessels["chip"]["at"] == "agv:agv1"


def test_every_firmware_event_is_an_event_code():
    firmware = set(SPEC.enums["event"].values.values()) if isinstance(SPEC.enums["event"].values, dict) \
        else {v.name for v in SPEC.enums["event"].values}
    assert firmware <= {c.value for c in EventCode}, firmware - {c.value for c in EventCode}
    assert jmod.is_event_code("EVENT_42")  # a newer firmware's code this host does not know


def test_every_event_code_the_host_writes_is_an_event_code():
    import re

    written = {m for f in (REPO_ROOT / "host" / "pipeless").rglob("*.py")
               for m in re.findall(r'code="([A-Z_]+)"', f.read_text())}
    assert written and written <= {c.value for c in EventCode}, written - {c.value for c in EventCode}


def test_resume_with_another_recipe_names_both_files(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True)])
    with pytest.raises(RunError) as info:
        run_recipe(ONE_LAYER, resume=p, time_limit_s=2)
    msg = str(info.value)
    assert msg.startswith(f"{p}:1:") and str(SMALL) in msg and str(ONE_LAYER) in msg, msg
    # the journal is untouched: no resume record was appended
    assert len(p.read_text().splitlines()) == 4


def test_resume_after_the_recipe_changed_says_so(tmp_path):
    recipe = tmp_path / "small.yaml"
    shutil.copy(SMALL, recipe)
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(recipe), *layer0(True)])
    recipe.write_text(recipe.read_text().replace("volume_ml: 50}", "volume_ml: 60}", 1))
    with pytest.raises(RunError, match=f"{recipe} has changed since the run started"):
        run_recipe(None, resume=p, time_limit_s=2)


def test_resume_with_another_plant_names_it(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True)])
    other = tmp_path / "plant.yaml"
    other.write_text(DEFAULT_PLANT.read_text() + "# my copy\n")
    with pytest.raises(RunError, match=f"{p}:1: this journal belongs to another plant: it was started "
                                       f"with the default plant, not {other}"):
        run_recipe(None, other, resume=p, time_limit_s=2)


def test_an_unfinished_journal_is_not_overwritten_without_force(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True)])
    before = p.read_text()
    with pytest.raises(JournalError, match=r"--journal .*unfinished run .*--resume .*--force"):
        Journal.create(p)
    rep = tmp_path / "rep"
    rep.mkdir()
    write(rep / "journal.jsonl", [run_rec(), {"type": "end", "t": 3, "status": "stopped"}])
    with pytest.raises(JournalError, match=r"--report .*unfinished run \(stopped\)"):
        Journal.create(rep / "journal.jsonl", flag="--report")
    (tmp_path / "notes.txt").write_text("my notes\n")
    with pytest.raises(JournalError, match="not a finished run's journal"):
        Journal.create(tmp_path / "notes.txt")
    assert p.read_text() == before
    Journal.create(p, force=True).close()
    assert p.read_text() == ""


def test_a_completed_journal_may_be_overwritten(tmp_path):
    p = tmp_path / "j.jsonl"
    write(p, [run_rec(ONE_LAYER, layers=1), *layer0(False), {"type": "layer_done", "t": 31, "piece": "chip", "layer": 0},
              {"type": "end", "t": 32, "status": "completed"}])
    Journal.create(p).close()


def test_cli_refuses_and_exits_2_naming_the_flag(tmp_path):
    from pipeless.cli import main

    p = tmp_path / "j.jsonl"
    write(p, [run_rec(), *layer0(True)])
    res = CliRunner().invoke(main, ["run", str(SMALL), "--journal", str(p), "--quiet"])
    assert res.exit_code == 2, res.output
    assert f"--journal {p}: holds an unfinished run" in res.output and "Traceback" not in res.output


class _Driver(StationDriver):
    def __init__(self, log):
        self.log = log

    def start(self, op, now):
        self.log.append("start")
        return 1

    def poll(self, handle, now):
        return DONE


def test_journal_is_on_disk_before_every_plc_command_and_after_every_task_end(tmp_path, monkeypatch):
    log: list[str] = []
    real = jmod.os.fsync
    monkeypatch.setattr(jmod.os, "fsync", lambda fd: (log.append("fsync"), real(fd)))
    j = Journal.create(tmp_path / "j.jsonl")
    j.write("run", 0, **{k: v for k, v in run_rec().items() if k not in ("type", "t")})
    drv = DurableStations(_Driver(log), j)
    drv.start(DeviceOp(3, "open", 500, duration_s=0.5), 1.0)
    assert log == ["fsync", "start"]
    j.write("task_end", 2.0, task="chip.L0.fill", piece="chip", layer=0, op="fill", ok=True)
    assert log[-1] == "fsync"
    j.write("pose", 2.1, agv="agv1", x=0, y=0, th=0)   # poses are flushed, not fsynced
    assert log.count("fsync") == 2
