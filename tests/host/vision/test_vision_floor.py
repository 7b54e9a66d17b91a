import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from pipeless.commands.calibrate import calibrate_cmd
from pipeless.vision.calibrate import CalibrationError
from pipeless.vision.camera import CameraModel
from pipeless.vision.floor import board_plant_points, floor_pose_from_board, floor_pose_from_points
from pipeless.vision.synth_board import render_board

BOARD, SQ = (15, 9), 100.0
PLACEMENTS = [(-1500.0, -1900.0, 0.0), (200.0, 600.0, 90.0), (300.0, -1000.0, 30.0)]


def _board_on_floor(truth, pose, rng):
    th = np.radians(pose[2])
    # Board frame in the plant: columns along heading, rows to the right, board z down.
    r_pb = np.column_stack([[np.cos(th), np.sin(th), 0], [np.sin(th), -np.cos(th), 0], [0, 0, -1]])
    r_cb = truth.rotation @ r_pb
    t_cb = truth.rotation @ np.array([pose[0], pose[1], 0.0]) + truth.tvec.ravel()
    return render_board(truth, cv2.Rodrigues(r_cb)[0], t_cb, BOARD, SQ, rng=rng)


def _grid_error(truth, est, z):
    g = np.array([(x, y) for x in np.linspace(-1600, 1600, 17) for y in np.linspace(-2000, 2000, 21)])
    uv = truth.project(np.column_stack([g, np.full(len(g), z)]))
    return float(np.sqrt(np.mean(np.sum((est.pixels_to_plane(uv, z) - g) ** 2, axis=1))))


@pytest.fixture(scope="module")
def truth():
    return CameraModel.default_sim().scaled(0.5)


def test_floor_from_boards_maps_pixels_to_floor_within_2mm(truth, tmp_path):
    rng = np.random.default_rng(0)
    views = [(_board_on_floor(truth, p, rng), p) for p in PLACEMENTS]
    bare = CameraModel(truth.width, truth.height, truth.K, truth.dist, truth.model)
    fit = floor_pose_from_board(bare, views, BOARD, SQ)
    assert fit.reproj_rms_px < 0.5
    assert np.linalg.norm(fit.camera.centre - truth.centre) < 10
    for z in (0.0, 110.0):  # the floor and the LED plane
        assert _grid_error(truth, fit.camera, z) <= 2.0
    # The same through the CLI, floor step only, with the intrinsics from a file.
    intr = tmp_path / "intr.yaml"
    bare.save(intr)
    args = ["--intrinsics", str(intr), "--board", "15x9", "--square", "100", "--out", str(tmp_path / "cam.yaml")]
    for k, p in enumerate(PLACEMENTS):
        f = tmp_path / f"floor{k}.png"
        cv2.imwrite(str(f), views[k][0])
        args += ["--floor-board", f"{f}@{p[0]},{p[1]},{p[2]}"]
    r = CliRunner().invoke(calibrate_cmd, args)
    assert r.exit_code == 0, r.output
    assert _grid_error(truth, CameraModel.load(tmp_path / "cam.yaml"), 110.0) <= 2.0


def test_floor_from_marked_points(truth):
    marks = np.array([(-1500, -1900), (1500, -1900), (1500, 1900), (-1500, 1900), (0, 0), (700, -300)], float)
    px = truth.project(np.column_stack([marks, np.zeros(len(marks))]))
    px += np.random.default_rng(1).normal(0, 0.2, px.shape)  # clicking error
    fit = floor_pose_from_points(CameraModel(truth.width, truth.height, truth.K, truth.dist), px, marks)
    assert _grid_error(truth, fit.camera, 0.0) <= 2.0 * 2  # 6 clicked points at half resolution
    with pytest.raises(CalibrationError, match="one line"):
        floor_pose_from_points(truth, px[:4] * 0 + [[1, 1], [2, 2], [3, 3], [4, 4]], [(0, 0), (1, 1), (2, 2), (3, 3)])
    with pytest.raises(CalibrationError, match="at least 4"):
        floor_pose_from_points(truth, px[:3], marks[:3])


def test_board_plant_points_layout():
    p = board_plant_points((3, 2), 10.0, (100.0, 50.0, 90.0))
    np.testing.assert_allclose(p[0], (100, 50, 0))
    np.testing.assert_allclose(p[1], (100, 60, 0), atol=1e-9)  # along the column direction
    np.testing.assert_allclose(p[3], (110, 50, 0), atol=1e-9)  # rows run to the right of it


def test_cli_floor_points_and_bad_points_file(truth, tmp_path):
    import yaml

    marks = [(-1500, -1900), (1500, -1900), (1500, 1900), (-1500, 1900), (0, 0)]
    px = truth.project([(x, y, 0.0) for x, y in marks])
    pts = tmp_path / "marks.yaml"
    pts.write_text(yaml.safe_dump({"points": [{"px": [float(u), float(v)], "plant": [x, y]}
                                              for (u, v), (x, y) in zip(px, marks)]}))
    intr = tmp_path / "intr.yaml"
    CameraModel(truth.width, truth.height, truth.K, truth.dist).save(intr)
    out = tmp_path / "cam.yaml"
    run = CliRunner()
    r = run.invoke(calibrate_cmd, ["--intrinsics", str(intr), "--floor-points", str(pts), "--out", str(out),
                                   "--led-height", "105", "--json"])
    assert r.exit_code == 0, r.output
    cam = CameraModel.load(out)
    assert cam.led_height_mm == 105 and _grid_error(truth, cam, 0.0) < 0.5
    bad = tmp_path / "bad.yaml"
    bad.write_text("points: [{px: [1, 2]}]")
    r = run.invoke(calibrate_cmd, ["--intrinsics", str(intr), "--floor-points", str(bad), "--out",
                                   str(tmp_path / "never.yaml")])
    assert r.exit_code != 0 and "point 1" in r.output and not (tmp_path / "never.yaml").exists()
