"""`pipeless calibrate IMAGES...`: camera intrinsics from checkerboard views, and the floor
mapping (camera pose over the plant) from a board at a known plant position or marked points."""

from __future__ import annotations

import glob
from pathlib import Path

import click

from .common import bad_input, emit_json, output_file

DEFAULT_OUT = "calibration/camera.yaml"


def _expand(images: tuple[str, ...]) -> list[str]:
    """Accept files, directories and (quoted) globs; keep the user's order otherwise."""
    out: list[str] = []
    for a in images:
        p = Path(a)
        if p.is_dir():
            found = sorted(str(f) for f in p.iterdir() if f.is_file() and not f.name.startswith("."))
            if not found:
                bad_input(f"{a}: a directory with no files directly in it; give the board images (e.g. {a.rstrip('/')}/*.JPG)")
            out += found
        elif any(ch in a for ch in "*?[") and not p.exists():
            hits = sorted(glob.glob(a))
            if not hits:
                bad_input(f"{a}: no files match")
            out += hits
        else:
            out.append(a)
    return out


def _floor_points(path: str):
    from ..model.yamlcheck import YamlSyntaxError, parse_yaml

    try:
        doc, _locs, _dups = parse_yaml(path)
    except OSError as exc:
        bad_input(f"{path}: cannot read floor points: {exc.strerror}")
    except YamlSyntaxError as exc:
        bad_input(str(exc))
    pts = doc.get("points") if isinstance(doc, dict) else doc
    if not isinstance(pts, list):
        bad_input(f"{path}: expected a list of {{px: [u, v], plant: [x, y]}} (optionally under 'points:')")
    px, xyz = [], []
    for i, p in enumerate(pts):
        try:
            u, v = (float(t) for t in p["px"])
            q = [float(t) for t in p["plant"]]
            if len(q) not in (2, 3):
                raise ValueError
        except (KeyError, TypeError, ValueError):
            bad_input(f"{path}: point {i + 1}: need px: [u, v] and plant: [x, y] or [x, y, z] (mm)")
        px.append((u, v))
        xyz.append(q + [0.0] * (3 - len(q)))
    return px, xyz


@click.command("calibrate")
@click.argument("images", nargs=-1)
@click.option("--board", default="15x9", show_default=True, help="Board size in INNER corners, COLSxROWS.")
@click.option("--square", default=26.0, show_default=True, type=click.FloatRange(min=0, min_open=True),
              help="Square size in mm.")
@click.option("--model", type=click.Choice(["auto", "fisheye", "omnidir", "rational", "pinhole"]), default="auto",
              show_default=True, help="Lens model; auto keeps the lowest held-out error. omnidir (Mei) suits "
                                      "lenses at and beyond 180°.")
@click.option("--max-heldout", default=1.0, show_default=True, type=float, metavar="PX",
              help="Write no model whose held-out RMS reprojection error is above this.")
@click.option("--out", default=DEFAULT_OUT, show_default=True, help="Camera model YAML to write.")
@click.option("--report", "report_png", default=None,
              help="Report PNG (corners, per-view error, coverage). Default: next to --out.")
@click.option("--intrinsics", default=None,
              help="Use this camera model's intrinsics instead of calibrating (floor step only).")
@click.option("--floor-board", "floor_boards", multiple=True, metavar="IMAGE@X,Y,DEG",
              help="Floor mapping: a board image and the plant position (mm) and heading (deg) of "
                   "its first inner corner / column direction. Repeatable.")
@click.option("--floor-board-size", default=None, help="Floor board inner corners (default: --board).")
@click.option("--floor-square", default=None, type=click.FloatRange(min=0, min_open=True), help="Floor board square mm (default: --square).")
@click.option("--floor-points", default=None, help="Floor mapping from marked points: YAML list of "
                                                   "{px: [u, v], plant: [x, y]} (mm).")
@click.option("--led-height", default=None, type=float, help="LED plane height above the floor (mm).")
@click.option("--skip-unreadable", is_flag=True,
              help="Reject unreadable/corrupt image files as views instead of failing.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def calibrate_cmd(images, board, square, model, max_heldout, out, report_png, intrinsics, floor_boards,
                  floor_board_size, floor_square, floor_points, led_height, skip_unreadable, as_json):
    """Calibrate the camera from checkerboard IMAGES and (optionally) map it to the plant floor.

    Detects the board in every image (views it cannot use are listed with a reason), fits the
    model on most views and scores it on held-out ones, rejects views that do not fit, then
    writes the camera model to --out and a report PNG. Nothing is written, and the exit code
    is 2 with the per-view diagnosis, when no model passes: held-out RMS above --max-heldout,
    a diverged view or an ill-conditioned fit.

    Example: pipeless calibrate shots/*.JPG --board 15x9 --square 26 --out calibration/camera.yaml
    """
    from ..vision.calib_report import write_report_png
    from ..vision.calibrate import CalibrationError, calibrate_images, parse_board
    from ..vision.camera import CameraModel, CameraModelError
    from ..vision.floor import floor_pose_from_board, floor_pose_from_points, parse_board_pose

    if out != DEFAULT_OUT:  # the default's directory is created, as pipeless chose it
        output_file(out, "--out")
    output_file(report_png, "--report")
    try:
        bsize = parse_board(board)
        files = _expand(images)
        result = None
        if intrinsics:
            if files:
                bad_input(f"--intrinsics {intrinsics}: give IMAGES to calibrate, or --intrinsics to keep "
                          "its intrinsics, not both")
            if not (floor_boards or floor_points or led_height is not None):
                bad_input(f"--intrinsics {intrinsics}: nothing to add to it; give the floor mapping "
                          "(--floor-board IMAGE@X,Y,DEG or --floor-points FILE)")
            cam = CameraModel.load(intrinsics)
        else:
            if not files:
                bad_input("no IMAGES given (or pass --intrinsics FILE to only map the floor)")
            if max_heldout <= 0:
                bad_input(f"--max-heldout {max_heldout}: must be a positive number of pixels")
            result = calibrate_images(files, bsize, square, model, progress=lambda m: click.echo(m, err=True),
                                      skip_unreadable=skip_unreadable, max_heldout_px=max_heldout)
            cam = result.camera
        summary = result.summary() if result else {"model": cam.model}
        if floor_boards or floor_points:
            fb = parse_board(floor_board_size) if floor_board_size else bsize
            fsq = floor_square or square
            if floor_boards:
                views = []
                for spec in floor_boards:
                    img, sep, pose = spec.rpartition("@")
                    if not sep:
                        bad_input(f"--floor-board {spec!r}: expected IMAGE@X,Y,DEG")
                    if not Path(img).is_file():
                        bad_input(f"--floor-board {img}: no such file")
                    views.append((img, parse_board_pose(pose)))
                fit = floor_pose_from_board(cam, views, fb, fsq)
            else:
                px, xyz = _floor_points(floor_points)
                fit = floor_pose_from_points(cam, px, xyz)
            cam = fit.camera
            summary["floor"] = {"reproj_rms_px": round(fit.reproj_rms_px, 4),
                                "floor_rms_mm": round(fit.floor_rms_mm, 3), "points": fit.points,
                                "camera_centre_mm": [round(float(v), 1) for v in cam.centre]}
            cam.meta["floor"] = summary["floor"]
        if led_height is not None:
            cam.led_height_mm = float(led_height)
        cam.save(out)
        png = report_png or str(Path(out).with_suffix("")) + "-report.png"
        if result is not None:
            write_report_png(result, png)
            summary["report_png"] = png
        summary["out"] = out
    except (CalibrationError, CameraModelError) as exc:
        bad_input(str(exc))
    if as_json:
        emit_json(summary)
        return
    if result is not None:
        click.echo(f"model {result.model}: RMS {result.rms_px:.3f} px on {result.views_used} views, "
                   f"held-out {result.heldout_rms_px:.3f} px, coverage {100 * result.coverage:.0f} %, "
                   f"field of view {result.fov_deg:.0f}°")
        for p in result.per_view:
            click.echo(f"  {p['error_px']:6.3f} px  {'held out ' if p['heldout'] else 'training '} {p['file']}")
        for name, c in result.candidates.items():
            txt = (f"RMS {c['rms_px']:.3f} px, held-out {c['heldout_rms_px']:.3f} px" if "rms_px" in c else "")
            txt += (" — not usable: " if txt and "error" in c else "") + c.get("error", "")
            click.echo(f"  {name:9s} {txt}")
        for r in result.views_rejected:
            click.echo(f"  rejected {r.file}: {r.reason}")
        for w in result.warnings:
            click.echo(f"  warning: {w}")
    if "floor" in summary:
        f = summary["floor"]
        click.echo(f"floor: {f['points']} points, {f['reproj_rms_px']:.3f} px, {f['floor_rms_mm']:.2f} mm RMS; "
                   f"camera at {f['camera_centre_mm']} mm")
    click.echo(f"wrote {out}" + (f" and {summary['report_png']}" if "report_png" in summary else ""))


COMMANDS = [calibrate_cmd]
