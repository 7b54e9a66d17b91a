"""`pipeless bench vision`: localizer speed and accuracy on rendered frames."""

from __future__ import annotations


import click

from .bench import bench
from .common import EXIT_FAILED, Progress, emit_json, fail


@bench.command("vision")
@click.option("--frames", default=2000, show_default=True, type=click.IntRange(1, 1_000_000),
              help="Frames of 4 moving robots to render and localize.")
@click.option("--seed", default=1, show_default=True, help="Random seed (noise, exposure drift).")
@click.option("--json", "as_json", is_flag=True, help="Print the figures as JSON.")
def bench_vision(frames, seed, as_json):
    """Render FRAMES 1600×1200 frames with full realism (noise, blur, bloom, exposure drift,
    reflections, uncovered XBee LEDs), localize them on one core and report timing (full-frame
    and tracking; CPU time of the single benchmark thread, wall-clock beside it), position and
    heading RMS, identity errors and phantom detections."""
    from ..vision.bench import run_vision_bench

    try:
        with Progress(frames, "frames rendered and localized") as bar:
            res = run_vision_bench(frames, seed, progress=bar.update)
    except (ValueError, RuntimeError) as exc:
        fail(str(exc), EXIT_FAILED)
    if as_json:
        emit_json(res)
        return
    rows = [("full-frame median", f"{res['full_ms_median']} ms (wall {res['full_wall_ms_median']} ms)"),
            ("tracking median", f"{res['track_ms_median']} ms (wall {res['track_wall_ms_median']} ms)"),
            ("p99 (loop)", f"{res['p99_ms']} ms"), ("position RMS", f"{res['pos_rms_mm']} mm"),
            ("heading RMS", f"{res['heading_rms_deg']}°"), ("identity errors", res["id_errors"]),
            ("phantoms", res["phantoms"]), ("missed", res["missed"]), ("frames", res["frames"]),
            ("render median", f"{res['render_ms_median']} ms")]
    for k, v in rows:
        click.echo(f"{k:18s} {v}")
