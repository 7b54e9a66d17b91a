"""End to end on a plant the planner was not tuned on: the default plant with the mixer and a
filling station moved, an obstacle in the middle of the floor, the spare taken out and a
fourth AGV standing in a corner. `pipeless run` plans it, routes around the obstacle and the
AGVs that get no work, and finishes every layer once without a collision."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from pipeless.execute.run import run_recipe

ROOT = Path(__file__).resolve().parents[2]


def _unseen_plant(tmp_path: Path) -> Path:
    text = (ROOT / "examples/plants/default.yaml").read_text()
    for old, new in (("approach: [930, 20, 0]", "approach: [930, 600, 0]"),
                     ("approach: [20, -1240, -90]", "approach: [600, -1240, -90]"),
                     ("obstacles: []", "obstacles: [{x_min: 200, x_max: 500, y_min: -300, y_max: 300}]"),
                     ('start_docked: charger1, spare: true}', "start: [1200, 1500, 180]}")):
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "unseen.yaml"
    path.write_text(text)
    return path


def test_run_on_an_unseen_plant_with_an_obstacle(tmp_path):
    plant = _unseen_plant(tmp_path)
    journal = tmp_path / "j.jsonl"
    res = run_recipe(str(ROOT / "examples/recipes/small.yaml"), plant, journal_path=journal, time_limit_s=2,
                     use_agvs=2)
    assert res.completed, res.message
    assert res.collisions == 0
    recs = [json.loads(line) for line in journal.read_text().splitlines() if line.strip()]
    done = Counter((r["piece"], r["layer"]) for r in recs if r["type"] == "layer_done")
    assert done == {("chip", 0): 1, ("chip", 1): 1}
