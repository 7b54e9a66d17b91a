"""`pipeless locate FRAME...`: robot ids, positions and headings in camera frames."""

from __future__ import annotations

import sys

import click

from .common import (EXIT_BAD_INPUT, EXIT_UNREACHABLE, apply_clock, bad_input, clock_option,
                     emit_json, fail)


@click.command("locate")
@click.argument("frames", nargs=-1, required=True)
@click.option("--camera", "camera_spec", default="sim", show_default=True,
              help="Camera model YAML, or 'sim' for the simulated plant camera.")
@click.option("--ids", default="1,2,3,4", show_default=True, help="Robot ids to look for.")
@click.option("--publish", default=None, metavar="mqtt://HOST:PORT",
              help="Publish every robot's pose to this broker as it is found (retained last "
                   "pose, last will OFFLINE), paced to the frames' times.")
@click.option("--camera-name", default="ceiling", show_default=True,
              help="With --publish: the camera's name in the topics.")
@click.option("--json", "as_json", is_flag=True, help="Print detections as JSON.")
@clock_option
def locate_cmd(frames, camera_spec, ids, publish, camera_name, as_json, clock_file):
    """Find the robots' LED markers in FRAME images (files, globs, directories or a video) and
    print each robot's id, position (mm) and heading (deg) in the plant frame.

    Frames are processed in order with tracking, as in the control loop. With --publish this
    is the plant's vision process: pipeless vda5050 vehicle --poses takes its fixes."""
    from ..vision.camera import CameraModel
    from ..vision.localize import Localizer

    known = _robot_ids(ids)
    apply_clock(clock_file, [("FRAMES", f) for f in frames]
                     + ([("--publish", publish)] if publish else []))
    cam = CameraModel.default_sim() if camera_spec == "sim" else CameraModel.load(camera_spec)
    try:
        loc = Localizer(cam, known)
    except ValueError as exc:
        bad_input(f"--camera {camera_spec} / --ids {ids}: {exc}")
    publisher = _publisher(publish, camera_name) if publish else None
    try:
        results = _locate_all(frames, loc, publisher, as_json, cam)
    finally:
        if publisher is not None:
            publisher.close()
    if as_json:
        emit_json(results)


def _robot_ids(text: str) -> set[int]:
    parts = [v.strip() for v in text.split(",") if v.strip()]
    if not parts or not all(p.isdigit() for p in parts):
        bad_input(f"--ids {text!r}: expected robot ids as numbers, e.g. --ids 1,2,3")
    return {int(p) for p in parts}


def _publisher(uri: str, camera_name: str):
    from ..vda5050 import BrokerUnreachable, VdaError, parse_broker_uri
    from ..vda5050.poses import PosePublisher

    try:
        pub = PosePublisher(parse_broker_uri(uri), camera_name)
        pub.start()
    except BrokerUnreachable as exc:
        fail(f"--publish: {exc}", EXIT_UNREACHABLE)
    except VdaError as exc:
        fail(f"--publish: {exc}", EXIT_BAD_INPUT)
    return pub


def _open_frames(spec: str, cam):
    """(source, live): an MJPEG camera (http://) read by the project's own stream reader —
    the newest frame each time, stamped with the camera's capture instant, so a reader that
    falls behind skips frames instead of publishing old poses as new — or any other source."""
    from ..vision.mjpeg import MjpegStreamSource
    from ..vision.sources import SourceError, open_source

    if spec.startswith("http://"):
        try:
            return MjpegStreamSource(spec, expect_size=(cam.width, cam.height)).open(), True
        except SourceError as exc:
            fail(str(exc), EXIT_UNREACHABLE)
    return open_source(spec), False


def _frames_of(src, live: bool, now):
    """The source's frames in order; a live MJPEG stream is polled until the command is
    stopped (Ctrl-C, SIGTERM)."""
    import time

    while True:
        fr = src.read(now())
        if fr is not None:
            yield fr
        elif not live:
            return
        else:
            time.sleep(0.002)   # the stream's worker thread delivers the next frame


def _locate_all(frames, loc, publisher, as_json: bool, cam) -> list[dict]:
    """Every frame's detections; without --json each frame is printed as it arrives, so a
    live stream shows its robots live (with --json a terminal sees a count per frame)."""
    from ..model.clock import plant_epoch, plant_monotonic, plant_sleep

    results = []
    t0, m0 = plant_epoch(), plant_monotonic()
    for spec in frames:
        src, live = _open_frames(spec, cam)
        try:
            # live sources stamp frames with this time, files with their own
            for fr in _frames_of(src, live, lambda: plant_monotonic() - m0):
                try:
                    dets = loc.locate(fr.image, fr.t)
                except ValueError as exc:
                    bad_input(f"{fr.name}: {exc}")
                r = {"frame": fr.name, "t": fr.t, "detections": [d.to_dict() for d in dets]}
                results.append(r)
                if not as_json:
                    _print_frame(r)
                elif sys.stderr.isatty():
                    click.echo(f"frame {len(results)}: {fr.name}, {len(dets)} robot(s)", err=True)
                if publisher is not None:
                    # frames stamped from the start of the source: publish at that pace
                    captured = t0 + fr.t
                    plant_sleep(captured - plant_epoch())
                    for d in dets:
                        publisher.publish(d.robot_id, d.x_mm, d.y_mm, d.heading_rad,
                                          d.confidence, captured, fr.name)
        finally:
            src.close()
    return results


def _print_frame(r: dict) -> None:
    click.echo(f"{r['frame']}  t={r['t']:.3f} s  {len(r['detections'])} robot(s)")
    for d in r["detections"]:
        click.echo(f"  robot {d['robot_id']}: x {d['x_mm']:8.1f} mm  y {d['y_mm']:8.1f} mm  "
                   f"heading {d['heading_deg']:7.2f}°  confidence {d['confidence']:.2f}")


COMMANDS = [locate_cmd]
