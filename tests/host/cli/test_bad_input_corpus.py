"""Every command against a corpus of damaged files and bad flags.

The corpus is generated from the example files by many kinds of damage (binary garbage,
non-UTF-8 bytes, broken YAML, wrong shapes, every value of the wrong type, required keys
removed, unknown keys, geometry no AGV can use) and run through each command that reads
that kind of file. Each case must end with one message naming where the problem is, the
exit code of the rule (2 for bad input) and no traceback; none may start planning.
"""

from __future__ import annotations

import copy
import json
import random
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from pipeless.cli import main

REPO_ROOT = Path(__file__).resolve().parents[3]

RECIPE = REPO_ROOT / "examples" / "recipes" / "small.yaml"
PLANT = REPO_ROOT / "examples" / "plants" / "default.yaml"
CAMERA = REPO_ROOT / "calibration" / "sim-camera.yaml"

# Keys a validator must insist on, by the kind of mapping they sit in.
REQUIRED = {
    "recipe": [("pieces",), ("pieces", 0, "name"), ("pieces", 0, "layers"), ("pieces", 0, "layers", 0, "colours")],
    "plant": [("floor",), ("stations",), ("agvs",), ("floor", "x_min"), ("stations", 0, "name"),
              ("stations", 0, "type"), ("stations", 0, "approach"), ("stations", 0, "capacity"),
              ("agvs", 0, "name"), ("agvs", 0, "robot_id"), ("agvs", 0, "start")],
}


def _leaves(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _leaves(v, path + (i,))
    else:
        yield path, doc


def _set(doc, path, value):
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


def _delete(doc, path):
    for k in path[:-1]:
        doc = doc[k]
    del doc[path[-1]]


def _truncated_in_a_flow_list(raw: bytes) -> bytes:
    """The file cut just after the first '[' outside a comment (or one appended)."""
    at = 0
    for line in raw.splitlines(keepends=True):
        code = line.split(b"#")[0]
        if b"[" in code:
            return raw[: at + code.index(b"[") + 3]
        at += len(line)
    return raw + b"\nextra: [1"


def damaged(src: Path, required=()) -> list[tuple[str, bytes]]:
    """(label, file content) for many kinds of damage to the valid file `src`."""
    text = src.read_text()
    raw = text.encode()
    lines = text.splitlines(keepends=True)
    rng = random.Random(src.name)
    out = [(f"binary garbage {k}", bytes(rng.randrange(256) for _ in range(400))) for k in range(3)]
    mid = len(lines) // 2
    out += [
        ("empty file", b""),
        ("a bare number", b"42\n"),
        ("a list instead of a mapping", b"- a\n- b\n"),
        ("not UTF-8 in the middle", "".join(lines[:mid]).encode() + b"\xff\xfe oops\n" + "".join(lines[mid:]).encode()),
        ("a NUL byte", raw[: len(raw) // 3] + b"\x00" + raw[len(raw) // 3:]),
        ("an unclosed bracket", raw + b"\nextra: [1, 2\n"),
        ("a tab indent", raw + b"\nextra:\n\t- 1\n"),
        ("truncated inside a flow list", _truncated_in_a_flow_list(raw)),
        ("a duplicated top-level key", raw + b"\n" + lines[[i for i, ln in enumerate(lines) if ln[:1].isalpha()][0]].encode()),
        ("an unknown top-level key", raw + b"\nno_such_key: 1\n"),
    ]
    doc = yaml.safe_load(text)
    for path, value in _leaves(doc):
        bad = "zzz" if isinstance(value, (int, float)) else [1, 2]
        d = copy.deepcopy(doc)
        _set(d, path, bad)
        out.append((f"{'.'.join(map(str, path))} = {bad!r}", yaml.safe_dump(d, sort_keys=False).encode()))
    for path in required:
        d = copy.deepcopy(doc)
        _delete(d, path)
        out.append((f"{'.'.join(map(str, path))} removed", yaml.safe_dump(d, sort_keys=False).encode()))
    return out


def _geometry(doc) -> list[tuple[str, str, dict]]:
    """(label, the name the message must give, plant) for places no AGV can use."""
    cases = []
    for i, st in enumerate(doc["stations"]):
        x, y, _ = st["approach"]
        d = copy.deepcopy(doc)
        d["obstacles"] = [{"x_min": x - 450, "x_max": x + 450, "y_min": y - 450, "y_max": y + 450}]
        cases.append((f"approach of {st['name']} inside an obstacle", st["name"], d))
    # A wall across the plant just south of fill_rb's approach cuts it (and charger2) off.
    d = copy.deepcopy(doc)
    fill = next(s for s in d["stations"] if s["name"] == "fill_rb")
    y = fill["approach"][1] - 400
    d["obstacles"] = [{"x_min": d["floor"]["x_min"], "x_max": d["floor"]["x_max"], "y_min": y - 50, "y_max": y + 50}]
    for a in d["agvs"]:  # keep every AGV's own places south of the wall
        if a.get("park") and a["park"][1] > y - 300:
            a["park"] = [a["park"][0], y - 400, a["park"][2]]
    cases.append(("fill_rb walled off", "fill_rb", d))
    d = copy.deepcopy(doc)
    a = d["agvs"][0]
    d["obstacles"] = [{"x_min": a["start"][0] - 100, "x_max": a["start"][0] + 100,
                       "y_min": a["start"][1] - 100, "y_max": a["start"][1] + 100}]
    cases.append(("an AGV starting inside an obstacle", a["name"], d))
    d = copy.deepcopy(doc)
    d["agvs"][1]["uri"] = d["agvs"][0]["uri"]
    cases.append(("two AGVs on one link", d["agvs"][1]["name"], d))
    return cases


def _invoke(args: list[str]):
    r = CliRunner(mix_stderr=False).invoke(main, [str(a) for a in args])
    return r


class Failures(list):
    """Every case that broke the rule, reported together at the end of a test."""

    def check(self, r, args, where: str | None = None, code: int = 2) -> None:
        shown = f"{args}\n  exit {r.exit_code}\n  stdout: {r.stdout[-300:]}\n  stderr: {r.stderr[-600:]}"
        if r.exception is not None and not isinstance(r.exception, SystemExit):
            self.append(f"{shown}\n  raised {r.exception!r}")
        elif "Traceback" in r.stderr + r.stdout or "internal error" in r.stderr:
            self.append(f"{shown}\n  a traceback or an internal error")
        elif r.exit_code != code:
            self.append(f"{shown}\n  expected exit {code}")
        elif "error:" not in r.stderr.lower():
            self.append(f"{shown}\n  no error message")
        elif where is not None and where not in r.stderr:
            self.append(f"{shown}\n  the message does not name {where!r}")

    def done(self) -> None:
        assert not self, f"{len(self)} case(s) broke the rule:\n" + "\n".join(self)


# Commands that read a recipe (and a plant); "run" must reject before it plans anything.
RECIPE_COMMANDS = [["schedule"], ["plan"], ["run", "--quiet"]]


def test_every_damaged_recipe_is_one_located_message(tmp_path):
    fails = Failures()
    cases = damaged(RECIPE, REQUIRED["recipe"])
    assert len(cases) > 20
    for n, (label, content) in enumerate(cases):
        f = tmp_path / f"recipe{n}.yaml"
        f.write_bytes(content)
        # Structural damage goes through every command, value damage round-robin.
        cmds = RECIPE_COMMANDS if n < 13 else [RECIPE_COMMANDS[n % 3]]
        for cmd in cmds:
            args = cmd[:1] + [f] + cmd[1:] + ["--report", tmp_path / f"rep{n}"] * (cmd[0] == "run")
            r = _invoke(args)
            fails.check(r, (label, args), where=f"{f}:" if content else str(f))
            assert not (tmp_path / f"rep{n}").exists() or not any((tmp_path / f"rep{n}").iterdir()), \
                f"{label}: a run that never started left files"
    # bench run reads recipes too.
    f = tmp_path / "recipe0.yaml"
    fails.check(_invoke(["bench", "run", "--recipe", f, "--seed", "1"]), "bench run", where=f"{f}:")
    fails.done()


PLANT_COMMANDS = [["schedule", RECIPE, "--plant"], ["plan", RECIPE, "--plant"], ["run", RECIPE, "--quiet", "--plant"],
                  ["agv", "info", "sim://agv1", "--plant"], ["bench", "plan", "--instances", "1", "--plant"],
                  ["bench", "firmware", "--seconds", "1", "--plant"], ["stop", "--plant"]]

def test_every_damaged_plant_is_one_located_message(tmp_path):
    fails = Failures()
    cases = damaged(PLANT, REQUIRED["plant"])
    assert len(cases) > 80
    for n, (label, content) in enumerate(cases):
        f = tmp_path / f"plant{n}.yaml"
        f.write_bytes(content)
        cmds = PLANT_COMMANDS if n < 13 else [PLANT_COMMANDS[n % 3]]
        for cmd in cmds:
            args = cmd + [f]
            fails.check(_invoke(args), (label, args), where=f"{f}:" if content else str(f))
    fails.done()

def test_geometry_problems_name_the_station_and_its_line(tmp_path):
    fails = Failures()
    doc = yaml.safe_load(PLANT.read_text())
    for n, (label, name, d) in enumerate(_geometry(doc)):
        f = tmp_path / f"geo{n}.yaml"
        f.write_text(yaml.safe_dump(d, sort_keys=False))
        for cmd in PLANT_COMMANDS[:3]:
            args = cmd + [f]
            r = _invoke(args)
            fails.check(r, (label, args), where=f"{f}:")
            assert repr(name) in r.stderr, (label, r.stderr)
    fails.done()

def test_bad_flags_are_rejected_before_anything_runs(tmp_path):
    fails = Failures()
    report = tmp_path / "report"
    cases = [
        (["run", RECIPE, "--faults", "latency=100"], "latency=100"),
        (["run", RECIPE, "--faults", "jitter=-3ms"], "jitter"),
        (["run", RECIPE, "--faults", "radio-loss=2"], "radio-loss"),
        (["run", RECIPE, "--faults", "warp=9"], "warp"),
        (["run", RECIPE, "--faults", "kill-link=agv9@10", "--report", report], "agv9"),
        (["run", RECIPE, "--faults", "kill-link=agv1@soon"], "soon"),
        (["run", RECIPE, "--faults", ","], "empty item"),
        (["run", RECIPE, "--faults", "latency=10ms,,jitter=1ms"], "empty item"),
        (["run", RECIPE, "--faults", "latency=10ms,latency=20ms"], "latency=20ms"),
        (["run", RECIPE, "--faults", "kill-link=agv1@10,kill-link=agv1@20"], "kill-link=agv1@20"),
        (["run", RECIPE, "--faults", "station-fail=3,station-stuck=3"], "station-stuck=3"),
        (["run", RECIPE, "--strategy", "fastest"], "fastest"),
        (["run", RECIPE, "--agvs", "agv7"], "agv7"),
        (["run", RECIPE, "--agvs", "12"], "--agvs 12"),
        (["run", RECIPE, "--time-limit", "-1"], "time-limit"),
        (["run"], "RECIPE"),
        (["plan", RECIPE, "--agvs", "9"], "--agvs"),
        (["plan", RECIPE, "--agvs", "agv9"], "agv9"),
        (["schedule", RECIPE, "--agvs", ","], "--agvs"),
        (["schedule", RECIPE, "--time-limit", "abc"], "time-limit"),
        (["schedule", tmp_path / "missing.yaml"], "missing.yaml"),
        (["plan"], "RECIPE"),
        (["plan", RECIPE, "--out", tmp_path / "no-such-dir" / "plan.json"], "no-such-dir"),
        (["locate", "--ids", "a,b", "x.png"], "--ids"),
        (["locate", "--ids", "", "x.png"], "--ids"),
        (["locate", "--ids", "77", "x.png"], "77"),
        (["locate", tmp_path / "missing.png"], "missing.png"),
        (["calibrate", "--board", "15", "x.png"], "--board"),
        (["calibrate", "--square", "-2", "x.png"], "square"),
        (["calibrate"], "IMAGES"),
        (["calibrate", REPO_ROOT / "examples"], "no files directly in it"),
        (["agv", "info", "tcp://x:1"], "tcp://x:1"),
        (["agv", "info", "sim://agv9"], "agv9"),
        (["agv", "info", "serial:///dev/ttyUSB0?baud=abc"], "baud"),
        (["agv", "info", "udp://[::1:3202"], "brackets"),
        (["agv", "info", "serail:///dev/ttyUSB0"], "'serail'"),
        (["agv", "move", "sim://agv1", "--distance", "far"], "far"),
        (["bench", "plan", "--instances", "0"], "instances"),
        (["bench", "plan", "--pieces", "99"], "pieces"),
        (["bench", "resume", RECIPE, "--time-limit", "-1"], "time-limit"),
        (["bench", "resume", RECIPE, "--time-limit", "0"], "time-limit"),
        (["bench", "run", "--recipe", tmp_path / "missing.yaml"], "missing.yaml"),
        (["sim", "serve"], "--pty"),
        (["stop", "--timeout", "0"], "timeout"),
        (["stop", "--plant", tmp_path / "missing.yaml"], "missing.yaml"),
        (["no-such-command"], "no-such-command"),
    ]
    for args, where in cases:
        fails.check(_invoke(args), args, where=where)
    fails.done()
    assert not report.exists(), "a run that never started left a report directory or journal"

def test_damaged_images_camera_models_and_journals(tmp_path):
    fails = Failures()
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(bytes(random.Random(1).randrange(256) for _ in range(500)))
    text = tmp_path / "text.png"
    text.write_text("not an image\n")
    for img in (garbage, text):
        fails.check(_invoke(["locate", img]), ("locate", img), where=str(img))
        fails.check(_invoke(["calibrate", img, "--out", tmp_path / "cam.yaml"]), ("calibrate", img), where=str(img))
    assert not (tmp_path / "cam.yaml").exists()
    # (a camera model may carry extra keys: calibrate writes its figures there)
    for n, (label, content) in enumerate(c for c in damaged(CAMERA)[:13] if "unknown" not in c[0]):
        f = tmp_path / f"camera{n}.yaml"
        f.write_bytes(content)
        for args in (["locate", "--camera", f, garbage], ["calibrate", "--intrinsics", f, "--floor-points", f,
                                                           "--out", tmp_path / "c.yaml"]):
            fails.check(_invoke(args), (label, args), where=str(f))
    good = [json.dumps({"type": "run", "t": 0.0, "recipe": str(RECIPE), "plant": None, "strategy": "event",
                        "seed": 0, "firmware": "sil", "faults": {}, "pieces": [], "layers": []})]
    journals = {"binary": bytes(random.Random(2).randrange(256) for _ in range(300)), "empty": b"",
                "not json": b"hello\nworld\n", "a list": b"[1, 2]\n", "no run record": b'{"type": "end", "t": 1}\n',
                "run record of another shape": b'{"type": "run", "t": 0, "recipe": 5}\n',
                "unknown recipe": (good[0].replace(str(RECIPE), str(tmp_path / "gone.yaml")) + "\n").encode()}
    for label, content in journals.items():
        f = tmp_path / f"journal-{label.replace(' ', '-')}.jsonl"
        f.write_bytes(content)
        before = f.read_bytes()
        fails.check(_invoke(["run", "--resume", f, "--quiet"]), ("resume", label), where=str(f.name))
        assert f.read_bytes() == before, f"{label}: a rejected journal was changed"
    fails.done()

@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["--version"]])
def test_help_is_success(args):
    r = _invoke(args)
    assert r.exit_code == 0 and r.stdout


def test_help_states_the_exit_code_rule():
    out = _invoke(["--help"]).stdout
    for part in ("0 success", "1 ran and failed", "2 bad input", "3 a device or link", "130 interrupted",
                 "141 the reader of the output went away"):
        assert part in " ".join(out.split()), out


def test_a_recipe_with_more_pieces_than_storage_holds_is_told(tmp_path):
    f = tmp_path / "eight.yaml"
    f.write_text("pieces:\n" + "".join(f"  - name: p{i}\n    layers:\n      - {{colours: [red], volume_ml: 50}}\n"
                                       for i in range(1, 9)))
    r = _invoke(["schedule", f, "--time-limit", "0.5"])
    assert r.exit_code == 0, r.stderr
    assert f"note: {f}:22:" in r.stderr and "storage holds 6" in r.stderr and "'p7'" in r.stderr, r.stderr


def test_a_reader_that_goes_away_ends_the_command_quietly():
    """`pipeless schedule ... | head -1`: no "Broken pipe" message, the shell's SIGPIPE status."""
    import os
    import subprocess
    import sys
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the first line is written
    try:
        p = subprocess.run([sys.executable, "-c", "from pipeless.cli import main; main()", "schedule",
                            str(RECIPE), "--time-limit", "1"], stdout=write_end, stderr=subprocess.PIPE,
                           timeout=300)
    finally:
        os.close(write_end)
    assert p.returncode == 141, (p.returncode, p.stderr)
    assert not p.stderr.strip(), p.stderr.decode()


HARDWARE_PLANT = REPO_ROOT / "examples" / "plants" / "lab-hardware.yaml"


@pytest.mark.parametrize("good, bad, names", [
    ('"serial:///dev/ttyUSB0', '"serail:///dev/ttyUSB0', ["'serail'", "serial://, udp://, sim://", "'agv1'"]),
    ('"udp://192.168.1.103:3202', '"udp://192.168.1.103:99999', ["99999", "'agv3'"]),
    ("source: /dev/video0", "source: rstp://cam/1", ["'rstp'", "rtsp://"]),
])
def test_a_mistyped_link_or_camera_uri_is_found_at_plant_load(tmp_path, good, bad, names):
    text = HARDWARE_PLANT.read_text()
    assert good in text
    f = tmp_path / "hw.yaml"
    f.write_text(text.replace(good, bad, 1))
    line = next(n for n, ln in enumerate(f.read_text().splitlines(), 1) if bad in ln)
    fails = Failures()
    for cmd in PLANT_COMMANDS[:3]:
        r = _invoke(cmd + [f])
        fails.check(r, cmd, where=f"{f}:{line}:")
        for name in names:
            if name not in r.stderr:
                fails.append(f"{cmd}: the message does not name {name!r}: {r.stderr}")
    fails.done()


@pytest.mark.parametrize("query", ["", "?local=0"])
def test_a_udp_agv_on_a_silent_port_is_unreachable_and_said_so(query):
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    uri = f"udp://127.0.0.1:{port}{query}"
    r = _invoke(["agv", "info", uri])
    fails = Failures()
    fails.check(r, uri, where=f"nothing answers on 127.0.0.1:{port}", code=3)
    fails.done()
    assert "came back" not in r.stderr, r.stderr


def test_bench_plan_says_which_instance_it_is_on():
    r = _invoke(["bench", "plan", "--instances", "2", "--pieces", "1", "--layers", "1", "--agvs", "1",
                 "--time-limit", "1"])
    assert r.exit_code == 0, r.stderr
    lines = r.stderr.splitlines()
    for i in (1, 2):
        assert any(ln.startswith(f"[{i}/2 ") and "1 piece (1 layer in all) on 1 AGV: planning" in ln for ln in lines), r.stderr
        assert any(ln.startswith(f"[{i}/2 ") and "makespan" in ln and "violations" in ln for ln in lines), r.stderr


@pytest.mark.parametrize("camera, names", [
    ("camera: calibration/no-such-camera.yaml", ["no-such-camera.yaml", "does not exist"]),
    (f"camera: {{source: 0, calibration: {REPO_ROOT / 'calibration' / 'gopro-hero3.yaml'}}}", ["no floor pose"]),
])
def test_a_camera_file_the_simulated_plant_names_is_read_or_rejected(tmp_path, camera, names):
    text = PLANT.read_text()
    line = next(n for n, ln in enumerate(text.splitlines(), 1) if ln.startswith("camera:"))
    f = tmp_path / "plant.yaml"
    f.write_text("\n".join(camera if n == line else ln for n, ln in enumerate(text.splitlines(), 1)) + "\n")
    report = tmp_path / "report"
    r = _invoke(["run", RECIPE, "--plant", f, "--quiet", "--report", report])
    fails = Failures()
    fails.check(r, camera, where=f"{f}:{line}")
    fails.done()
    assert all(n in r.stderr for n in names), r.stderr
    assert not report.exists() or not any(report.iterdir())


def test_a_plc_the_simulated_plant_names_is_reached_before_anything_moves(tmp_path):
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    text = PLANT.read_text()
    assert "\nstations_driver: sim" in text
    f = tmp_path / "plant.yaml"
    f.write_text(text.replace("\nstations_driver: sim",
                              f"\nstations_driver: {{type: plc-tcp, host: 127.0.0.1, port: {port}, io_timeout_s: 1.0}} #"))
    report = tmp_path / "report"
    r = _invoke(["run", RECIPE, "--plant", f, "--quiet", "--report", report])
    fails = Failures()
    fails.check(r, "plc", where=f"127.0.0.1:{port}", code=3)
    fails.done()
    assert "nothing was started" in r.stderr and f"{f}:" in r.stderr, r.stderr
    assert not report.exists() or not any(report.iterdir())


def _every_command():
    """(path, command) for the CLI and every group and command below it."""
    import click

    todo = [([], main)]
    while todo:
        path, cmd = todo.pop(0)
        yield path, cmd
        if isinstance(cmd, click.Group):
            todo += [(path + [name], cmd.get_command(None, name)) for name in cmd.list_commands(None)]


def test_every_option_of_every_command_says_what_it_does():
    import click

    missing = []
    for path, cmd in _every_command():
        if isinstance(cmd, click.Group):
            continue
        missing.extend(f"{' '.join(path)} {p.opts[0]}" for p in cmd.params
                       if isinstance(p, click.Option) and not p.hidden and not p.help)
        text = " ".join(_invoke(path + ["--help"]).stdout.split())
        if "examples/plants/default.yaml)" in text:
            missing.append(f"{' '.join(path)}: --help names a default plant path of the source tree")
    assert not missing, missing


def test_every_command_is_listed_with_a_whole_sentence():
    """The one line a group's --help gives each command is its docstring's first sentence, cut
    at the first word ending in '.' ('(e.g.' left a bracket open and the rest unsaid)."""
    cut = []
    for path, cmd in _every_command():
        line = cmd.get_short_help_str(limit=10_000)
        if path and (line.count("(") != line.count(")") or line.endswith(("e.g.", "...", "i.e."))):
            cut.append(f"{' '.join(path)}: {line}")
    assert not cut, cut


def test_no_float_option_takes_nan_or_inf():
    """click takes 'nan' and 'inf' for a float, and nan passes every range check."""
    import click

    takes = []
    for path, cmd in _every_command():
        for p in cmd.params:
            if isinstance(p.type, click.types.FloatParamType):
                for bad in ("nan", "inf", "-inf"):
                    try:
                        p.type.convert(bad, p, None)
                        takes.append(f"{' '.join(path)} {p.opts[0]} {bad}")
                    except click.BadParameter:
                        pass
    assert not takes, takes
    r = _invoke(["agv", "turn", "sim://agv1", "--angle", "inf"])
    assert r.exit_code == 2 and "'inf' is not a finite number" in r.stderr, r.stderr
    r = _invoke(["schedule", RECIPE, "--time-limit", "nan"])
    assert r.exit_code == 2 and "'nan' is not a finite number" in r.stderr, r.stderr


def test_long_benches_show_progress_off_a_terminal():
    r = _invoke(["bench", "vision", "--frames", "10"])
    assert r.exit_code == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("frames rendered and localized: ")]
    assert lines[0].endswith("0 of 10 …") and lines[-1].endswith("10 of 10") and len(lines) >= 5, r.stderr
