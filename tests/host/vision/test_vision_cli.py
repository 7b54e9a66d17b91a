import json

import cv2
import numpy as np
from click.testing import CliRunner

from pipeless.commands.bench import bench
from pipeless.cli import main
from pipeless.model.plant import Pose


def test_locate_frames_json(tmp_path, renderer):
    robots = {1: Pose(-300, 400, 0.3), 4: Pose(900, -1200, -1.0)}
    for k in range(2):
        img, _ = renderer.render(robots, np.random.default_rng(k), t=0.2 * k)
        cv2.imwrite(str(tmp_path / f"frame{k}.png"), img)
    r = CliRunner().invoke(main, ["locate", str(tmp_path / "frame*.png"), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert len(doc) == 2
    for fr in doc:
        got = {d["robot_id"]: d for d in fr["detections"]}
        assert set(got) == {1, 4}
        assert abs(got[4]["x_mm"] - 900) < 3 and abs(got[4]["heading_deg"] + 57.2958) < 0.5
    r = CliRunner().invoke(main, ["locate", str(tmp_path / "frame0.png")])
    assert r.exit_code == 0 and "robot 1:" in r.output


def test_locate_bad_input(tmp_path):
    bad = tmp_path / "x.png"
    bad.write_bytes(b"garbage")
    for args in ([str(bad)], [str(tmp_path / "none.png")], [str(bad), "--camera", str(tmp_path / "no.yaml")]):
        r = CliRunner().invoke(main, ["locate", *args])
        assert r.exit_code != 0 and "error:" in r.output and "Traceback" not in r.output
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((100, 120, 3), np.uint8))
    r = CliRunner().invoke(main, ["locate", str(small)])
    assert r.exit_code != 0 and "camera model is 1600" in r.output


def test_locate_on_a_file_that_is_not_a_video_says_so(tmp_path):
    notes = tmp_path / "notes.txt"   # an existing file: not "no such file"
    notes.write_text("not a video\n")
    r = CliRunner(mix_stderr=False).invoke(main, ["locate", str(notes)])
    assert r.exit_code == 2 and "not a video or image OpenCV can read" in r.stderr, r.stderr
    r = CliRunner(mix_stderr=False).invoke(main, ["locate", str(tmp_path / "gone.mp4")])
    assert r.exit_code == 2 and "not a video" not in r.stderr, r.stderr


def test_bench_vision_json_keys():
    r = CliRunner().invoke(bench, ["vision", "--frames", "15", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout[r.stdout.index("{"):])
    for key in ("full_ms_median", "track_ms_median", "p99_ms", "pos_rms_mm", "heading_rms_deg", "id_errors",
                "phantoms", "frames"):
        assert key in doc
    assert doc["frames"] == 15 and doc["id_errors"] == 0 and doc["phantoms"] == 0
    assert doc["pos_rms_mm"] < 3.0


def test_locate_with_a_plant_file_as_camera_says_it_is_not_a_camera_model(tmp_path):
    from pathlib import Path

    plant = Path(__file__).resolve().parents[3] / "examples/plants/default.yaml"
    frame = tmp_path / "f.png"
    cv2.imwrite(str(frame), np.zeros((1200, 1600, 3), np.uint8))
    r = CliRunner(mix_stderr=False).invoke(main, ["locate", str(frame), "--camera", str(plant)])
    assert r.exit_code == 2 and f"{plant}: no 'K': not a camera model" in r.stderr, r.stderr


def test_calibrate_with_intrinsics_and_nothing_to_add_writes_nothing(tmp_path):
    """--intrinsics keeps a model's intrinsics for the floor step: without a floor mapping it
    has nothing to do, and IMAGES beside it would be ignored; both are said, nothing written."""
    from pathlib import Path

    model = Path(__file__).resolve().parents[3] / "calibration/sim-camera.yaml"
    out = tmp_path / "cam.yaml"
    shot = tmp_path / "shot.png"
    cv2.imwrite(str(shot), np.zeros((1200, 1600, 3), np.uint8))
    for extra, words in (([], "nothing to add"), ([str(shot)], "not both")):
        r = CliRunner(mix_stderr=False).invoke(main, ["calibrate", *extra, "--intrinsics", str(model), "--out", str(out)])
        assert r.exit_code == 2 and words in r.stderr, r.stderr
        assert not out.exists()
