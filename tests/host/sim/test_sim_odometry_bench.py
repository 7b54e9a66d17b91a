"""The odometry bench: profiles, single runs, and the CLI's JSON shape."""

from __future__ import annotations

import json
from dataclasses import replace as _replace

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
    # uncalibrated, the slip at speed makes the ground fall short of the odometry
    # (backwards at 150 mm/s the ground scale and the slip nearly cancel)
    assert abs(linear_run(raw, 200, "firmware-stop", 0) - 500) > 5
    for speed in (-150, 200):   # backwards; and fast, with slip
        d_cal = linear_run(calibrated, speed, "firmware-stop", 0)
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


@pytest.fixture(scope="module")
def bench_defaults():
    """`pipeless bench odometry --json` with its defaults (10 runs a row, seed 0)."""
    from pipeless.sim.odometry_bench import run_odometry_bench

    return run_odometry_bench(BenchConfig())


def test_defaults_reproduce_every_row_of_tables_1_to_4_within_one_and_a_half_bars(bench_defaults):
    """The bar: the 2015 samples' standard deviation (Tables 1-2), 1 % of target for the
    single open-loop drives (Tables 3-4). The fitted physics meets it on most rows and
    misses the rest by less than half a bar more; this pins that, so a change that makes
    the simulator reproduce the 2015 robot worse fails here."""
    from pipeless.sim.odometry_bench import row_bar

    rows = [r for r in bench_defaults["linear"] + bench_defaults["angular"] if r["method"] == "host-stop"]
    rows += bench_defaults["profile"]
    assert len(rows) == 20
    misses = []
    for r in rows:
        table = ("T1" if "mean_mm" in r and "shape" not in r else "T2" if "mean_deg" in r
                 else "T3" if r["shape"] == "ramp" else "T4")
        key = "mean_deg" if table == "T2" else "mean_mm"
        bar = row_bar((table, r["speed"]))
        if abs(r[key] - r["seed_" + key]) > 1.5 * bar:
            misses.append((table, r["speed"], r[key], r["seed_" + key], round(bar, 1)))
        assert r["within_bar"] == (abs(r[key] - r["seed_" + key]) <= r["bar"])
    assert not misses, misses
    assert sum(r["within_bar"] for r in rows) >= 17


def test_defaults_keep_firmware_stop_within_half_a_percent_and_one_percent(bench_defaults):
    lin = [r for r in bench_defaults["linear"] if r["method"] == "firmware-stop"]
    ang = [r for r in bench_defaults["angular"] if r["method"] == "firmware-stop"]
    assert len(lin) == 8 and len(ang) == 4
    assert max(r["error_pct"] for r in lin) <= 0.5, lin
    assert max(r["error_pct"] for r in ang) <= 1.0, ang


def test_json_names_the_fitted_physics_and_the_2015_chain(bench_defaults):
    from pipeless.sim.params import create_params_for

    p = create_params_for("create1")
    assert bench_defaults["physics"]["ground_scale"] == p.ground_scale
    assert bench_defaults["physics"]["accel_up_mm_s2"] == p.accel_up_mm_s2
    chain = bench_defaults["chain_2015"]
    assert chain["poll_s"] == 0.2 and chain["radio_latency_s"] == 0.012
    # the 2015 PC's share of the stop path is one fixed delay: nothing in it knows the speed
    assert set(chain) == {"poll_s", "radio_latency_s", "radio_jitter_s", "stop_delay_s"}
    assert 0.0 <= chain["stop_delay_s"] <= 0.1


def test_the_speed_up_limit_costs_a_step_and_hardly_a_ramp_of_the_same_area():
    """The open-loop loss the 2015 rectangle shows and its ramp does not: the Create
    brings a step in the drive command up to speed at its own limited rate, which a
    ramp of 100 ms steps mostly stays under."""
    from pipeless.sim.odometry_bench import profile_run
    from pipeless.sim.params import create_params_for

    p = create_params_for("create1")
    assert p.accel_up_mm_s2 < p.accel_down_mm_s2
    cfg = BenchConfig(runs=1)
    stiff = BenchConfig(runs=1, params=_replace(p, accel_up_mm_s2=p.accel_down_mm_s2))
    rect_loss = profile_run(stiff, 190, "rectangular", 0) - profile_run(cfg, 190, "rectangular", 0)
    ramp_loss = profile_run(stiff, 150, "ramp", 0) - profile_run(cfg, 150, "ramp", 0)
    assert rect_loss > 20.0          # mm lost to the one 0 -> 190 mm/s step
    assert abs(ramp_loss) < 0.25 * rect_loss

