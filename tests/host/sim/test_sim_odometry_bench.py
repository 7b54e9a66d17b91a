"""The odometry bench: profiles, single runs, and the CLI's JSON shape."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pipeless.cli import main
from pipeless.sim.odometry_bench import BenchConfig, linear_run, profile_speeds, turn_run


@pytest.mark.parametrize("speed", [50, 100, 150, 190])
def test_ramp_keeps_the_rectangle_area_and_the_200_cap(speed):
    ramp = profile_speeds("ramp", speed)
    rect = profile_speeds("rectangular", speed)
    assert len(ramp) == len(rect) == 100
    assert abs(sum(ramp) * 0.1 - speed * 10) <= 0.1 * 100 * 0.5 + 1  # rounding only
    assert max(ramp) <= 200 and ramp[0] < speed and ramp[-1] < speed
    assert ramp == sorted(ramp[:50]) + sorted(ramp[50:], reverse=True)


def test_single_runs_complete_and_move_about_the_target():
    cfg = BenchConfig(runs=2)
    for method in ("host-stop", "firmware-stop"):
        d = linear_run(cfg, -150, method, 0)
        assert 450 < d < 600
        a = turn_run(cfg, 100, method, 1)
        assert 330 < a < 420


def test_cli_json_keys():
    r = CliRunner(mix_stderr=False).invoke(main, ["bench", "odometry", "--runs", "1", "--method", "firmware-stop",
                                  "--no-profiles", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert {row["speed"] for row in doc["linear"]} == {50, -50, 100, -100, 150, -150, 200, -200}
    for row in doc["linear"] + doc["angular"]:
        assert row["method"] == "firmware-stop"
        assert set(row) >= {"speed", "method", "error_pct"}
    assert all("mean_mm" in row for row in doc["linear"])
    assert doc["profile"] == []


def test_cli_bad_firmware_is_a_clear_error():
    r = CliRunner(mix_stderr=False).invoke(main, ["bench", "odometry", "--runs", "1", "--firmware", "/nonexistent.so"])
    assert r.exit_code != 0
    assert "does not exist" in r.stderr and "build it with" not in r.stderr
    assert isinstance(r.exception, SystemExit)  # a clean exit, not a traceback


def test_wheelbase_calibration_reaches_the_firmware_and_corrects_turns():
    from dataclasses import replace as _replace

    from pipeless.sim.odometry_bench import calibrate_wheelbase

    cfg = BenchConfig(runs=2)
    wb = calibrate_wheelbase(cfg)
    assert 230000 < wb < 258000  # the fitted Create under-reports its rotation
    raw = turn_run(cfg, 150, "firmware-stop", 0)
    cal = turn_run(_replace(cfg, wheelbase_um=wb), 150, "firmware-stop", 0)
    assert abs(cal - 360) < abs(raw - 360)
    assert abs(cal - 360) < 3.6
