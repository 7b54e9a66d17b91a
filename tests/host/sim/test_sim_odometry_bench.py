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


@pytest.fixture(scope="module")
def calibrated():
    """The bench's lab calibration (ground, then wheelbase), done once for these tests."""
    from dataclasses import replace as _replace

    from pipeless.sim.odometry_bench import calibrate_ground, calibrate_wheelbase

    cfg = BenchConfig(runs=2)
    scale, reverse, slip = calibrate_ground(cfg)
    cfg = _replace(cfg, odom_scale_ppm=scale, odom_reverse_ppm=reverse, odom_slip_ppm=slip)
    return _replace(cfg, wheelbase_um=calibrate_wheelbase(cfg))


def test_ground_calibration_measures_what_the_encoders_cannot_see(calibrated):
    from pipeless.sim.params import create_params_for

    p = create_params_for("create1")
    # Each value within a few tenths of a per cent of the simulated robot's truth
    # (per-robot wheel scales and slip noise make every measured robot a little different).
    assert abs(calibrated.odom_scale_ppm / 1e6 - p.ground_scale) < 0.004
    assert abs(calibrated.odom_reverse_ppm / 1e6 - p.ground_scale_reverse) < 0.005
    slip_200 = p.slip_k * (200 - p.slip_onset_mm_s) ** 2
    assert 0.8 * slip_200 < calibrated.odom_slip_ppm / 1e6 < 1.1 * slip_200
    assert 230000 < calibrated.wheelbase_um < 258000  # the fitted Create under-reports rotation


def test_calibration_reaches_the_firmware_and_corrects_moves_and_turns(calibrated):
    raw = BenchConfig(runs=2)
    for speed in (-150, 200):   # backwards; and fast, with slip
        d_raw = linear_run(raw, speed, "firmware-stop", 0)
        d_cal = linear_run(calibrated, speed, "firmware-stop", 0)
        assert abs(d_raw - 500) > 10          # uncalibrated: the ground is not the odometry
        assert abs(d_cal - 500) < 2.5, (speed, d_cal)
    a_raw = turn_run(raw, 100, "firmware-stop", 1)
    a_cal = turn_run(calibrated, 100, "firmware-stop", 1)
    assert abs(a_raw - 360) > 3.6
    assert abs(a_cal - 360) < 2.0
    assert abs(turn_run(calibrated, 200, "firmware-stop", 1) - 360) < 3.6


@pytest.mark.parametrize("kind,speed,tolerance", [("linear", 200, 1.5), ("linear", -50, 1.0),
                                                  ("angular", 150, 12.0), ("angular", 50, 12.0)])
def test_host_stop_telemetry_odometry_does_not_drift_from_the_encoders(kind, speed, tolerance):
    """The TELEMETRY odometry the 2015 method stops on lags the wheels by a constant
    (sensor age, radio), but must not drift from what the encoders counted: no bias
    from the firmware's wheel model (the 200 ms vs 13/14-tick readings)."""
    from pipeless.sim.odometry_bench import _start

    sim, h = _start(BenchConfig(runs=1), 0, "drift-test", kind, speed)
    try:
        b = h.robot.body
        left, right = (speed, -speed) if kind == "angular" else (speed, speed)
        key = "angle_mrad" if kind == "angular" else "distance_mm"
        l0, r0, t0 = b.enc_l, b.enc_r, h.telemetry[key]
        h.send("DRIVE", left_mm_s=left, right_mm_s=right)
        gaps = []
        while len(gaps) < 30:
            if h.step():
                h.send("DRIVE", left_mm_s=left, right_mm_s=right)
                dl, dr = b.enc_l - l0, b.enc_r - r0
                enc = (dr - dl) / 258.0 * 1000 if kind == "angular" else 0.5 * (dl + dr)
                gaps.append(h.telemetry[key] - t0 - enc)
        early, late = sum(gaps[5:10]) / 5, sum(gaps[25:30]) / 5
        assert abs(late - early) < tolerance, gaps
    finally:
        sim.close()
