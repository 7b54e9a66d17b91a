"""Recipe and plant files: every kind of mistake is reported with its exact line and column."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipeless.model.plant import DEFAULT_PLANT, PlantError, load_plant
from pipeless.planning.recipe import RecipeError, load_recipe

ROOT = Path(__file__).resolve().parents[3]


def _errors(exc) -> list[str]:
    return exc.errors


def _recipe_error(tmp_path, text, plant=None):
    f = tmp_path / "r.yaml"
    f.write_text(text)
    with pytest.raises(RecipeError) as ei:
        load_recipe(f, plant)
    return f, _errors(ei.value)


def _has(errors, f, line, col, *words):
    for e in errors:
        if e.startswith(f"{f}:{line}:{col}: ") and all(w in e for w in words):
            return True
    raise AssertionError(f"no error at {line}:{col} with {words}; got:\n" + "\n".join(errors))


def test_examples_load():
    plant = load_plant(DEFAULT_PLANT)
    assert {"storage", "mixer", "fill_by", "fill_rb"} <= set(plant.stations)
    for r in (ROOT / "examples" / "recipes").glob("*.yaml"):
        rec = load_recipe(r, plant)
        assert rec.pieces and all(p.layers for p in rec.pieces)
    demo = load_recipe(ROOT / "examples/recipes/demo.yaml", plant)
    assert len(demo.pieces) == 3 and all(2 <= len(p.layers) <= 3 for p in demo.pieces)
    assert demo.pieces[1].layers[1].colours == {"blue": 40.0, "yellow": 40.0}
    abstract = load_plant(ROOT / "examples/plants/abstract-matrix.yaml")
    assert abstract.travel_times["storage"]["mixer"] == 4


# --- recipe mistakes -------------------------------------------------------------------

RECIPE_CASES = [
    # (kind, text, line, col, words)
    ("yaml syntax", "pieces:\n  - name: a\n    layers: [\n", 4, 1, ("not valid YAML",)),
    ("top not mapping", "- 1\n- 2\n", 1, 1, ("mapping",)),
    ("missing pieces", "name: x\n", 1, 1, ("missing the required key 'pieces'",)),
    ("unknown top key", "name: x\npeices: []\npieces:\n  - {name: a, layers: [{colours: [red], volume_ml: 5}]}\n", 2, 1, ("unknown key 'peices'", "expected one of")),
    ("pieces not list", "pieces: 3\n", 1, 9, ("must be a list",)),
    ("empty pieces", "pieces: []\n", 1, 9, ("must not be empty",)),
    ("piece without name", "pieces:\n  - layers: [{colours: [red], volume_ml: 5}]\n", 2, 5, ("missing the required key 'name'",)),
    ("duplicate piece name", "pieces:\n  - {name: a, layers: [{colours: [red], volume_ml: 5}]}\n  - {name: a, layers: [{colours: [red], volume_ml: 5}]}\n", 3, 12, ("used twice",)),
    ("layers not list", "pieces:\n  - name: a\n    layers: {colours: [red]}\n", 3, 13, ("must be a list",)),
    ("colours wrong type", "pieces:\n  - name: a\n    layers:\n      - {colours: 5, volume_ml: 5}\n", 4, 19, ("list of colours or a mapping",)),
    ("list without volume", "pieces:\n  - name: a\n    layers:\n      - {colours: [red]}\n", 4, 9, ("needs 'volume_ml'",)),
    ("volume not number", "pieces:\n  - name: a\n    layers:\n      - {colours: [red], volume_ml: lots}\n", 4, 37, ("must be a number",)),
    ("volume negative", "pieces:\n  - name: a\n    layers:\n      - {colours: [red], volume_ml: -3}\n", 4, 37, ("must be > 0",)),
    ("volume too big", "pieces:\n  - name: a\n    layers:\n      - {colours: [red], volume_ml: 5000}\n", 4, 37, ("≤ 1000",)),
    ("ml per colour not number", "pieces:\n  - name: a\n    layers:\n      - colours: {red: x}\n", 4, 24, ("millilitres of 'red'",)),
    ("both mapping and volume", "pieces:\n  - name: a\n    layers:\n      - {colours: {red: 4}, volume_ml: 5}\n", 4, 29, ("must not be given too",)),
    ("colour twice", "pieces:\n  - name: a\n    layers:\n      - {colours: [red, red], volume_ml: 5}\n", 4, 25, ("listed twice",)),
    ("duplicate key", "pieces:\n  - name: a\n    name: b\n    layers: [{colours: [red], volume_ml: 5}]\n", 3, 5, ("duplicate key 'name'",)),
    ("unknown layer key", "pieces:\n  - name: a\n    layers:\n      - {colours: [red], volume_ml: 5, speed: 3}\n", 4, 40, ("unknown key 'speed'",)),
]


@pytest.mark.parametrize("kind,text,line,col,words", RECIPE_CASES, ids=[c[0] for c in RECIPE_CASES])
def test_recipe_mistakes(tmp_path, kind, text, line, col, words):
    f, errs = _recipe_error(tmp_path, text)
    _has(errs, f, line, col, *words)


def test_unknown_colour_needs_the_plant(tmp_path):
    plant = load_plant()
    f, errs = _recipe_error(tmp_path, "pieces:\n  - name: a\n    layers:\n      - {colours: [red, green], volume_ml: 5}\n", plant)
    _has(errs, f, 4, 25, "'green' is not offered", "expected one of")


def test_every_error_is_listed_at_once(tmp_path):
    f, errs = _recipe_error(tmp_path, "pieces:\n  - name: a\n    layers:\n      - {colours: [red], volume_ml: -1}\n"
                                      "  - name: a\n    layers: 7\n")
    assert len(errs) == 3, errs
    assert all(re.match(rf"{re.escape(str(f))}:\d+:\d+: ", e) for e in errs)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(RecipeError, match="cannot read recipe file"):
        load_recipe(tmp_path / "nope.yaml")


# --- plant mistakes --------------------------------------------------------------------

def _plant_text(**replace) -> str:
    text = DEFAULT_PLANT.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def _plant_error(tmp_path, text):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(PlantError) as ei:
        load_plant(f)
    return f, ei.value.errors


def _line_of(text, needle):
    i = text.index(needle)
    return text.count("\n", 0, i) + 1, i - (text.rfind("\n", 0, i) + 1) + 1


PLANT_CASES = [
    # (kind, replacements, text the error must point at, words)
    ("station type", {"type: mixing": "type: mixer"}, "mixer\n    approach: [930", ("station type must be one of",)),
    ("approach short", {"approach: [930, 20, 0]": "approach: [930, 20]"}, "[930, 20]", ("[x_mm, y_mm, heading_deg]",)),
    ("approach off floor", {"approach: [930, 20, 0]": "approach: [3930, 20, 0]"}, "[3930", ("outside the floor",)),
    ("capacity not int", {"capacity: 6": "capacity: six"}, "six", ("must be an integer",)),
    ("filling without colours", {"    colours: [black, yellow]\n": ""}, "name: fill_by", ("needs 'colours'",)),
    ("storage times missing", {"times: {pickup: 8, pickup_docked: 4, dropoff: 8}": "times: {pickup: 8, dropoff: 8}"},
     "{pickup: 8, dropoff", ("missing 'pickup_docked'",)),
    ("negative limit", {"speed_mm_s: 200 ": "speed_mm_s: -5 "}, "-5 ", ("must be > 0",)),
    ("unknown limit", {"accel_mm_s2: 200": "acceleration: 200"}, "acceleration", ("unknown key 'acceleration'",)),
    ("duplicate robot id", {"robot_id: 2,": "robot_id: 1,"}, "1, model: create1, uri: \"sim://agv2", ("robot_id 1 is used twice",)),
    # The camera could never tell it from the others: said at load, not when a run builds its localizer.
    ("robot id without a marker", {"robot_id: 3,": "robot_id: 5,"}, "5, model: create1, uri: \"sim://agv3",
     ("robot_id 5 has no LED marker", "1, 2, 3, 4")),
    ("start_docked unknown", {"start_docked: charger1": "start_docked: charger9"}, "charger9", ("names no station",)),
    ("floor inverted", {"x_min: -1600, x_max: 1600": "x_min: 1600, x_max: -1600"}, "-1600, y_min", ("must be greater than x_min",)),
    ("bad uri", {'uri: "sim://agv3"': 'uri: "agv3"'}, '"agv3"', ("not a transport URI", "sim://NAME")),
    ("unknown top key", {"hardening_s: 60": "hardenning_s: 60"}, "hardenning_s", ("unknown key 'hardenning_s'",)),
    ("park off floor", {"park: [-1400, 650, -90]": "park: [-1400, 6500, -90]"}, "[-1400, 6500", ("outside the floor",)),
    # No plan could pass the check from these: said at load, not after routing.
    ("starts overlap", {"start: [-200, 0, 0]": "start: [-200, -150, 0]"}, "[-200, -150, 0]",
     ("'agv2' starts 350 mm from AGV 'agv1'", "need 460 mm")),
    ("parks overlap", {"park: [-1400, 650, -90]": "park: [-1400, -400, -90]"}, "[-1400, -400, -90]",
     ("'agv3' parks 250 mm from AGV 'agv2'",)),
    ("two AGVs docked in one lane", {"start: [-200, 500, 0]": "start_docked: charger1"}, "charger1, spare",
     ("'agv4' starts docked at charger1, where AGV 'agv3' starts",)),
    # The second 'storage' is the mixer renamed: the plant still has its one storage station.
    ("duplicate station name", {"name: mixer": "name: storage"}, "storage\n    type: mixing", ("used twice",)),
]


@pytest.mark.parametrize("kind,repl,needle,words", PLANT_CASES, ids=[c[0] for c in PLANT_CASES])
def test_plant_mistakes(tmp_path, kind, repl, needle, words):
    text = _plant_text(**repl)
    f, errs = _plant_error(tmp_path, text)
    assert text.count(needle) == 1, needle
    line, col = _line_of(text, needle)
    _has(errs, f, line, col, *words)


def test_a_duplicate_station_name_is_the_only_complaint(tmp_path):
    f, errs = _plant_error(tmp_path, _plant_text(**{"name: mixer": "name: storage"}))
    assert len(errs) == 1 and "used twice" in errs[0], errs


def test_plant_travel_matrix_mistakes(tmp_path):
    text = (ROOT / "examples/plants/abstract-matrix.yaml").read_text()
    text = text.replace("fill_rb: {mixer: 3}", "fill_rb: {mixr: 3}")
    f, errs = _plant_error(tmp_path, text)
    line, col = _line_of(text, "mixr: 3")
    _has(errs, f, line, col, "unknown place 'mixr'")
    assert any("no time between 'mixer' and 'fill_rb'" in e for e in errs)
