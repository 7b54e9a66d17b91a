"""`pipeless locate FRAME...`: robot ids, positions and headings in camera frames."""

from __future__ import annotations

import click

from .common import emit_json, fail


@click.command("locate")
@click.argument("frames", nargs=-1, required=True)
@click.option("--camera", "camera_spec", default="sim", show_default=True,
              help="Camera model YAML, or 'sim' for the simulated plant camera.")
@click.option("--ids", default="1,2,3,4", show_default=True, help="Robot ids to look for.")
@click.option("--json", "as_json", is_flag=True, help="Print detections as JSON.")
def locate_cmd(frames, camera_spec, ids, as_json):
    """Find the robots' LED markers in FRAME images (files, globs, directories or a video) and
    print each robot's id, position (mm) and heading (deg) in the plant frame.

    Frames are processed in order with tracking, as in the control loop."""
    from ..vision.camera import CameraModel, CameraModelError
    from ..vision.localize import Localizer
    from ..vision.sources import SourceError, open_source

    try:
        cam = CameraModel.default_sim() if camera_spec == "sim" else CameraModel.load(camera_spec)
        known = {int(v) for v in ids.split(",") if v.strip()}
        loc = Localizer(cam, known)
    except (CameraModelError, ValueError) as exc:
        fail(f"--camera/--ids: {exc}")
    results = []
    for spec in frames:
        try:
            src = open_source(spec)
            while (fr := src.read()) is not None:
                try:
                    dets = loc.locate(fr.image, fr.t)
                except ValueError as exc:
                    fail(f"{fr.name}: {exc}")
                results.append({"frame": fr.name, "t": fr.t, "detections": [d.to_dict() for d in dets]})
            src.close()
        except SourceError as exc:
            fail(str(exc))
    if as_json:
        emit_json(results)
        return
    for r in results:
        click.echo(f"{r['frame']}  t={r['t']:.3f} s  {len(r['detections'])} robot(s)")
        for d in r["detections"]:
            click.echo(f"  robot {d['robot_id']}: x {d['x_mm']:8.1f} mm  y {d['y_mm']:8.1f} mm  "
                       f"heading {d['heading_deg']:7.2f}°  confidence {d['confidence']:.2f}")


COMMANDS = [locate_cmd]
