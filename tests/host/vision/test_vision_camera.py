from pathlib import Path
import math

import numpy as np
import pytest

from pipeless.vision.camera import CameraModel, CameraModelError

REPO_ROOT = Path(__file__).resolve().parents[3]


def _cameras():
    base = CameraModel.default_sim()
    rat = CameraModel(base.width, base.height, base.K, [-0.2, 0.03, 0.001, -0.001, 0.0, 0.05, 0.01, 0.0],
                      "rational", base.rvec, base.tvec)
    fish = CameraModel(base.width, base.height, [[600, 0, 800], [0, 600, 600], [0, 0, 1]],
                       [0.04, 0.01, -0.01, 0.002], "fisheye", base.rvec, base.tvec)
    return [base, rat, fish]


@pytest.mark.parametrize("cam", _cameras(), ids=lambda c: c.model)
@pytest.mark.parametrize("z", [0.0, 110.0])
def test_pixels_to_plane_inverts_projection(cam, z):
    g = np.array([(x, y) for x in np.linspace(-1600, 1600, 9) for y in np.linspace(-2000, 2000, 11)])
    uv = cam.project(np.column_stack([g, np.full(len(g), z)]))
    back = cam.pixels_to_plane(uv, z)
    assert np.max(np.hypot(*(back - g).T)) < 0.05


def test_led_height_matters():
    cam = CameraModel.default_sim()
    uv = cam.project([(1500.0, 1900.0, 110.0)])
    on_floor = cam.pixels_to_plane(uv, 0.0)[0]
    # Parallax about d·h/H: ~2.4 m from the nadir, 110 mm up, 2.8 m high → ~95 mm.
    assert 60 < math.hypot(on_floor[0] - 1500, on_floor[1] - 1900) < 130


def test_default_sim_sees_whole_floor_long_axis_along_u(plant):
    cam = CameraModel.default_sim()
    x0, x1, y0, y1 = plant.floor
    corners = cam.project([(x, y, 0.0) for x in (x0, x1) for y in (y0, y1)])
    assert (corners[:, 0] > 0).all() and (corners[:, 0] < cam.width).all()
    assert (corners[:, 1] > 0).all() and (corners[:, 1] < cam.height).all()
    # Plant y (the long axis) runs along image u.
    a, b = cam.project([(0, -1000, 0), (0, 1000, 0)])
    assert abs(b[0] - a[0]) > 5 * abs(b[1] - a[1])
    assert 2500 < cam.centre[2] < 3100


def test_yaml_round_trip(tmp_path):
    for cam in _cameras():
        p = tmp_path / f"{cam.model}.yaml"
        cam.save(p)
        back = CameraModel.load(p)
        assert back.model == cam.model
        np.testing.assert_allclose(back.K, cam.K)
        np.testing.assert_allclose(back.dist, cam.dist)
        np.testing.assert_allclose(back.project([(100, 200, 0)]), cam.project([(100, 200, 0)]))


def test_shipped_sim_camera_file_matches_default():
    cam = CameraModel.load(REPO_ROOT / "calibration" / "sim-camera.yaml")
    ref = CameraModel.default_sim()
    np.testing.assert_allclose(cam.project([(500, -700, 110)]), ref.project([(500, -700, 110)]), atol=1e-6)


@pytest.mark.parametrize("text,msg", [
    ("model: pinhole\n", "no 'K': not a camera model"),
    ("image: {width: 10, height: 10}\nmodel: weird\nK: [[1,0,0],[0,1,0],[0,0,1]]\ndist: [0,0,0,0,0]\n", "weird"),
    ("image: {width: 10, height: 10}\nmodel: fisheye\nK: [[1,0,0],[0,1,0],[0,0,1]]\ndist: [0,0,0,0,0]\n", "4 values"),
    ("[1, 2", "not valid YAML"),
])
def test_bad_model_files_are_rejected(tmp_path, text, msg):
    p = tmp_path / "cam.yaml"
    p.write_text(text)
    with pytest.raises(CameraModelError, match=msg):
        CameraModel.load(p)
    with pytest.raises(CameraModelError, match="cannot read"):
        CameraModel.load(tmp_path / "missing.yaml")
