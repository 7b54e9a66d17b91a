"""The protective stop (execute/protective_stop.py) and what the executor does when an AGV
touches something no plan knows of."""

from __future__ import annotations

import json
import math

from pipeless.execute import run as run_mod
from pipeless.execute.protective_stop import blocking_agv, protective_field_mm
from pipeless.execute.run import run_recipe
from pipeless.sim import body as body_mod

FOOT, ACCEL = 330.0, 200.0


def test_driving_at_a_standing_agv_stops_before_it_can_no_longer_brake():
    other = {"b": ((1000.0, 0.0, 0.0), 0.0)}
    # Full speed towards it: the field is footprint + clearance + latency + v²/2a.
    field = protective_field_mm(FOOT, 200.0, ACCEL)
    assert math.isclose(field, 330 + 20 + 30 + 100)
    assert blocking_agv((1000.0 - field + 5, 0.0, 0.0), 200, 200, other, FOOT, ACCEL) == "b"
    assert blocking_agv((1000.0 - field - 5, 0.0, 0.0), 200, 200, other, FOOT, ACCEL) is None
    # Slowly, it may come closer (down to footprint + clearance at a crawl).
    assert blocking_agv((1000.0 - 400.0, 0.0, 0.0), 20, 20, other, FOOT, ACCEL) is None
    # Backwards towards it counts too.
    assert blocking_agv((1000.0 + 400.0, 0.0, 0.0), -200, -200, other, FOOT, ACCEL) == "b"


def test_turning_in_place_driving_away_and_passing_by_are_free():
    other = {"b": ((0.0, 0.0, 0.0), 0.0)}
    assert blocking_agv((360.0, 0.0, 0.0), -100, 100, other, FOOT, ACCEL) is None   # turn in place
    assert blocking_agv((360.0, 0.0, 0.0), 200, 200, other, FOOT, ACCEL) is None    # heading away
    assert blocking_agv((0.0, 470.0, 0.0), 200, 200, other, FOOT, ACCEL) is None    # side by side
    # Following an AGV that drives on at the same speed is no closing at all.
    ahead = {"b": ((400.0, 0.0, 0.0), 200.0)}
    assert blocking_agv((0.0, 0.0, 0.0), 200, 200, ahead, FOOT, ACCEL) is None
    # ... but if it has stopped, the follower must stop.
    stopped = {"b": ((400.0, 0.0, 0.0), 0.0)}
    assert blocking_agv((0.0, 0.0, 0.0), 200, 200, stopped, FOOT, ACCEL) == "b"


ONE_LAYER = """name: one
pieces:
  - name: dot
    layers:
      - {colours: [red], volume_ml: 50}
"""


def test_a_bump_on_the_way_stops_every_agv_and_ends_the_run(tmp_path, monkeypatch):
    """An object no plan knows of (a bucket on the floor) on the working AGV's first move:
    the firmware stops on the bumper, and the host must not drive it on into the object."""
    recipe = tmp_path / "one.yaml"
    recipe.write_text(ONE_LAYER)
    real_build, real_others = run_mod.build_actions, body_mod.Body.set_others
    bucket: list = []

    def build(plan, hardening_s):
        acts = real_build(plan, hardening_s)
        move = next(a for role in acts.values() for a in role if a.kind == "move" and a.station == "storage")
        x, y, _ = move.path.sample(move.path.t0 + 0.6 * (move.path.t_end - move.path.t0)).pose
        bucket.append((x, y, 60.0))
        return acts

    def with_bucket(self, others):
        real_others(self, tuple(others) + tuple(bucket))

    monkeypatch.setattr(run_mod, "build_actions", build)
    monkeypatch.setattr(body_mod.Body, "set_others", with_bucket)
    journal = tmp_path / "j.jsonl"
    res = run_recipe(recipe, journal_path=journal, time_limit_s=2)
    assert not res.completed
    assert "touched something" in res.message and "--resume" in res.message
    recs = [json.loads(line) for line in journal.read_text().splitlines() if line.strip()]
    contact = next(r for r in recs if r["type"] == "event" and r.get("code") == "UNEXPECTED_CONTACT")
    after = [r for r in recs if r["t"] > contact["t"]]
    # Nothing is driven after the contact: only STOPs go out, and the run ends at once.
    assert not [r for r in after if r["type"] == "cmd" and r.get("cmd") == "DRIVE"
                and (r.get("left") or r.get("right"))]
    end = next(r for r in recs if r["type"] == "end")
    assert end["status"] == "failed" and end["t"] - contact["t"] < 0.5
