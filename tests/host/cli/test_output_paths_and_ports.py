"""One rule for every path a command writes to (common.output_file / output_dir) and for a
port someone else holds (cli.py): each is bad input, exit 2, named by its flag, found before
any work, and nothing is created."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from pipeless.cli import main

REPO = Path(__file__).resolve().parents[3]
PIPELESS = str(Path(sys.executable).parent / "pipeless")
RECIPE = str(REPO / "examples/recipes/small.yaml")
HW_PLANT = str(REPO / "examples/plants/lab-hardware.yaml")


def _journal(tmp_path: Path) -> str:
    j = tmp_path / "journal.jsonl"
    j.write_text(json.dumps({"type": "run", "t": 0.0, "recipe": "r.yaml", "recipe_sha256": "0",
                             "plant": str(REPO / "examples/plants/default.yaml"), "plant_sha256": "0"}) + "\n")
    return str(j)


# (flag, arguments with {missing} for a path in a directory that does not exist)
WRITERS = [
    ("--out", ["plan", RECIPE, "--out", "{missing}/plan.json"]),
    ("--report", ["plan", RECIPE, "--report", "{missing}/report"]),
    ("--report", ["run", RECIPE, "--report", "{missing}/report"]),
    ("--journal", ["run", RECIPE, "--journal", "{missing}/j.jsonl"]),
    ("--html", ["dashboard", "{journal}", "--html", "{missing}/replay.html"]),
    ("--out", ["calibrate", "--intrinsics", str(REPO / "calibration/sim-camera.yaml"), "--led-height", "50",
               "--out", "{missing}/camera.yaml"]),
    ("--out", ["agv", "key", "--key-file", "{tmp}/k.key", "--new", "--robot-id", "1", "--out", "{missing}/e.hex"]),
    ("--key-file", ["agv", "key", "--key-file", "{missing}/k.key", "--new", "--robot-id", "1"]),
    ("--truth", ["sim", "serve", "--plant", HW_PLANT, "--truth", "{missing}/truth.jsonl", "--duration", "0.1"]),
    ("--clock", ["sim", "serve", "--plant", HW_PLANT, "--clock", "{missing}/clock", "--duration", "0.1"]),
    ("--workdir", ["bench", "resume", RECIPE, "--times", "10", "--workdir", "{missing}/wd"]),
]


@pytest.mark.parametrize("flag,args", WRITERS, ids=[f"{a[0]} {a[1] if a[0] in ('agv', 'bench', 'sim') else ''}{f}"
                                                    for f, a in WRITERS])
def test_a_path_into_a_missing_directory_is_refused_and_nothing_is_created(tmp_path, flag, args):
    missing = tmp_path / "no" / "such"
    subs = {"missing": str(missing), "journal": _journal(tmp_path), "tmp": str(tmp_path)}
    argv = [a.format(**subs) for a in args]
    r = CliRunner(mix_stderr=False).invoke(main, argv)
    assert r.exit_code == 2, (r.exit_code, r.stderr, r.stdout)
    assert f"{flag} " in r.stderr and f"the directory {missing}" in r.stderr and "does not exist" in r.stderr, r.stderr
    assert not (tmp_path / "no").exists()
    assert not (tmp_path / "k.key").exists()  # nothing written before the check


def test_a_file_where_a_directory_is_wanted_and_the_other_way_round(tmp_path):
    out = tmp_path / "new-report"
    r = CliRunner(mix_stderr=False).invoke(main, ["dashboard", _journal(tmp_path), "--html", str(tmp_path / "r.html")])
    assert r.exit_code == 0, r.stderr
    assert (tmp_path / "r.html").is_file()
    # A file where a directory is wanted, and a directory where a file is wanted.
    (tmp_path / "plain").write_text("x")
    r = CliRunner(mix_stderr=False).invoke(main, ["plan", RECIPE, "--report", str(tmp_path / "plain")])
    assert r.exit_code == 2 and "--report" in r.stderr and "is a file" in r.stderr, r.stderr
    out.mkdir()
    r = CliRunner(mix_stderr=False).invoke(main, ["dashboard", _journal(tmp_path), "--html", str(out)])
    assert r.exit_code == 2 and "--html" in r.stderr and "is a directory" in r.stderr, r.stderr


@pytest.fixture
def held_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    yield s.getsockname()[1]
    s.close()


def test_a_port_someone_else_holds_is_exit_2_for_every_command_that_listens(tmp_path, held_port):
    dash = CliRunner(mix_stderr=False).invoke(main, ["dashboard", _journal(tmp_path), "--bind", f"127.0.0.1:{held_port}"])
    assert dash.exit_code == 2 and f"--bind 127.0.0.1:{held_port}" in dash.stderr, dash.stderr
    live = subprocess.run([PIPELESS, "run", RECIPE, "--dashboard", f"127.0.0.1:{held_port}", "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert live.returncode == 2 and f"--dashboard 127.0.0.1:{held_port}" in live.stderr, live.stderr
    assert "planning" not in live.stderr  # refused before any work
    # sim serve --plant on a held port: tests/host/sim/test_hw_serve_plant.py, the same rule.
