"""End to end on the emulated Mega image: `pipeless run` (its scripting API, run_recipe)
with one AGV and a one-layer recipe, firmware="avr", for the first 30 s of plant time,
and the same window on the SIL core for comparison.

A whole one-layer run is several hundred plant seconds (about 0.5 s of CPU per emulated
second under simavr), too long for CI; the window covers boot, handshake, the first
leg under closed-loop control and the start of the next one.
"""

from __future__ import annotations

import json

import pytest
import yaml

from pipeless import REPO_ROOT
from pipeless.execute.run import run_recipe
from pipeless.sim.firmware import default_elf_path

WINDOW_S = 30.0
BAD_EVENTS = {"OI_FAULT", "WATCHDOG_STOP", "WHEEL_DROP", "DOCK_FAILED", "BUMP"}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("avr_run")
    doc = yaml.safe_load((REPO_ROOT / "examples" / "plants" / "default.yaml").read_text())
    doc["agvs"] = [a for a in doc["agvs"] if a["name"] == "agv1"]
    plant = d / "plant1.yaml"
    plant.write_text(yaml.safe_dump(doc))
    recipe = d / "one.yaml"
    recipe.write_text("name: one\npieces:\n  - name: chip\n    layers:\n"
                      "      - {colours: [red], volume_ml: 50}\n")
    return d, plant, recipe


def _run(files, firmware: str):
    d, plant, recipe = files
    journal = d / f"{firmware}.jsonl"
    result = run_recipe(recipe, plant, firmware=firmware, seed=0, journal_path=journal,
                        stop_after_plant_s=WINDOW_S, vision=False)
    lines = [json.loads(x) for x in journal.read_text().splitlines() if x.strip()]
    return result, lines


@pytest.fixture(scope="module")
def runs(files):
    if default_elf_path() is None:
        pytest.fail("the Mega image is missing: run `make firmware` (build/firmware/pipeless.elf)")
    return {fw: _run(files, fw) for fw in ("sil", "avr")}


def test_run_on_the_emulated_image(runs):
    result, lines = runs["avr"]
    assert result.status == "interrupted", result.message  # stopped by the window, not failed
    assert result.collisions == 0
    assert lines[0]["type"] == "run" and lines[0]["firmware"] == "avr"
    events = [x["code"] for x in lines if x["type"] == "event"]
    assert events[0] == "BOOT"
    assert not BAD_EVENTS & set(events), events
    assert sum(1 for x in lines if x["type"] == "cmd") > 50  # the image was driven
    ends = [x for x in lines if x["type"] == "task_end"]
    assert ends and all(x["ok"] for x in ends)


def test_same_tasks_as_the_sil_core(runs):
    def tasks(lines):
        return [(x["task"], x["ok"]) for x in lines if x["type"] == "task_end"]

    def cmd_names(lines):
        return [x["cmd"] for x in lines if x["type"] == "cmd" and x["cmd"] != "DRIVE"]

    sil, avr = runs["sil"][1], runs["avr"][1]
    assert tasks(avr) == tasks(sil)
    assert cmd_names(avr) == cmd_names(sil)
    t_sil = next(x["t"] for x in sil if x["type"] == "task_end")
    t_avr = next(x["t"] for x in avr if x["type"] == "task_end")
    assert abs(t_sil - t_avr) < 1.5  # same leg, within a few polls
