"""Floor mapping: the camera's pose over the plant, from a checkerboard laid at a known plant
position or from marked floor points (e.g. station marks) with known plant coordinates.

The pose is solved on undistorted (normalized) points with the calibrated intrinsics fixed,
then refined in pixel space; the result is stored in the CameraModel, whose
`pixels_to_plane(uv, z)` then maps any pixel to the plant at any height — the localizer uses
the LED plane, so the d·h/H parallax of the LEDs above the floor is accounted for exactly.

Board placement: `board_pose = (x_mm, y_mm, heading_deg)` puts the board's first detected
inner corner at (x, y) with its column direction along heading. A checkerboard looks the same
rotated by 180°, so the detector may start from either end; of the poses consistent with the
camera above the floor, the one closest to the camera's previous pose (or, without one, with
the camera centre nearest the plant origin) is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .calibrate import BoardView, CalibrationError, board_object_points, detect_board
from .camera import CameraModel


@dataclass
class FloorFit:
    camera: CameraModel
    reproj_rms_px: float  # of the points used
    floor_rms_mm: float  # those points mapped back to their plane vs their known positions
    points: int


def _refine(camera: CameraModel, obj: np.ndarray, px: np.ndarray, rvec, tvec):
    for _ in range(15):
        uv = camera.project(obj, rvec, tvec)
        r = (uv - px).ravel()
        J = np.zeros((r.size, 6))
        for k in range(6):
            d = np.zeros(6)
            d[k] = 1e-6
            J[:, k] = (camera.project(obj, rvec + d[:3, None], tvec + d[3:, None]) - uv).ravel() / 1e-6
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        rvec, tvec = rvec + step[:3, None], tvec + step[3:, None]
        if np.linalg.norm(step) < 1e-10:
            break
    return rvec, tvec


def _solve(camera: CameraModel, obj: np.ndarray, px: np.ndarray):
    norm = camera.normalize(px)
    ok, rvec, tvec = cv2.solvePnP(obj.astype(np.float64), norm.astype(np.float64), np.eye(3), None,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    return _refine(camera, obj, px, rvec, tvec)


def _fit_report(cam: CameraModel, obj: np.ndarray, px: np.ndarray) -> FloorFit:
    uv = cam.project(obj)
    rep = float(np.sqrt(np.mean(np.sum((uv - px) ** 2, axis=1))))
    back = cam.pixels_to_plane(px, obj[:, 2])
    mm = float(np.sqrt(np.mean(np.sum((back - obj[:, :2]) ** 2, axis=1))))
    return FloorFit(cam, rep, mm, len(obj))


def floor_pose_from_points(camera: CameraModel, pixels, plant_xyz) -> FloorFit:
    """Camera pose from ≥ 4 marked points: pixels (N×2) and plant coordinates (N×2 on the floor
    or N×3 with heights)."""
    px = np.asarray(pixels, np.float64).reshape(-1, 2)
    obj = np.asarray(plant_xyz, np.float64)
    if obj.ndim != 2 or obj.shape[1] not in (2, 3) or len(obj) != len(px):
        raise CalibrationError("floor points: need as many plant (x, y[, z]) points as pixels")
    if obj.shape[1] == 2:
        obj = np.column_stack([obj, np.zeros(len(obj))])
    if len(obj) < 4:
        raise CalibrationError(f"floor points: need at least 4 marked points, got {len(obj)}")
    spread = np.linalg.svd(obj[:, :2] - obj[:, :2].mean(axis=0), compute_uv=False)
    if spread[-1] < 1.0:
        raise CalibrationError("floor points: the marked points are (nearly) on one line")
    sol = _solve(camera, obj, px)
    if sol is None:
        raise CalibrationError("floor points: no camera pose fits the marked points")
    cam = camera.with_pose(*sol)
    if cam.centre[2] <= 0:
        raise CalibrationError("floor points: the fitted camera is below the floor; check the point list")
    return _fit_report(cam, obj, px)


def board_plant_points(board: tuple[int, int], square_mm: float, board_pose, flip: bool = False,
                       mirror: bool = False, z_mm: float = 0.0) -> np.ndarray:
    """Plant coordinates of the inner corners (detector order) of a board lying on the floor."""
    x0, y0, deg = board_pose
    th = math.radians(deg)
    cols, rows = board
    obj = board_object_points(board, square_mm)[:, :2]
    if flip:  # the detector started from the opposite end
        obj = np.array([(cols - 1) * square_mm, (rows - 1) * square_mm]) - obj
    # Seen from above, a face-up board's rows run to the right of its columns (board z down).
    ax_c = np.array([math.cos(th), math.sin(th)])
    ax_r = np.array([math.sin(th), -math.cos(th)]) * (-1 if mirror else 1)
    p = np.array([x0, y0]) + obj[:, :1] * ax_c + obj[:, 1:2] * ax_r
    return np.column_stack([p, np.full(len(p), z_mm)])


def floor_pose_from_board(camera: CameraModel, views: list[tuple[BoardView | np.ndarray | str, tuple]],
                          board: tuple[int, int], square_mm: float, z_mm: float = 0.0) -> FloorFit:
    """Camera pose from one or more board placements: [(image|path|BoardView, (x, y, deg)), …]."""
    obs = []
    for src, pose in views:
        if isinstance(src, BoardView):
            v = src
        else:
            v = detect_board(src if isinstance(src, str) else "<image>", board,
                             image=None if isinstance(src, str) else src)
            if not isinstance(v, BoardView):
                raise CalibrationError(f"floor board {v.file}: {v.reason}")
        if v.size != (camera.width, camera.height):
            raise CalibrationError(f"floor board {v.file}: image is {v.size[0]}x{v.size[1]}, the camera "
                                   f"model is {camera.width}x{camera.height}")
        obs.append((v.corners.reshape(-1, 2).astype(np.float64), pose))
    if not obs:
        raise CalibrationError("floor mapping: no board views given")
    prior = camera if camera.has_pose else None
    best = None
    # Each placement's 180° ambiguity is resolved jointly: try every combination of flips for
    # up to 3 placements (mirror images would put the camera under the floor).
    n = len(obs)
    combos = [[(c >> k) & 1 for k in range(n)] for c in range(2 ** min(n, 3))]
    for mirror in (False, True):
        for flips in combos:
            flips = flips + [0] * (n - len(flips))
            obj = np.vstack([board_plant_points(board, square_mm, pose, bool(f), mirror, z_mm)
                             for (_, pose), f in zip(obs, flips)])
            px = np.vstack([c for c, _ in obs])
            sol = _solve(camera, obj, px)
            if sol is None:
                continue
            cam = camera.with_pose(*sol)
            if cam.centre[2] <= z_mm:
                continue
            fit = _fit_report(cam, obj, px)
            if fit.reproj_rms_px > 5.0:
                continue
            if prior is not None:
                dR = cv2.Rodrigues(cam.rotation @ prior.rotation.T)[0]
                key = float(np.linalg.norm(dR))
            else:
                key = float(np.hypot(*cam.centre[:2]))
            if best is None or key < best[0]:
                best = (key, fit)
    if best is None:
        raise CalibrationError("floor mapping: no camera pose above the floor fits the board corners; "
                               "check the board position and heading")
    return best[1]


def parse_board_pose(text: str) -> tuple[float, float, float]:
    """'X,Y,DEG' → (x_mm, y_mm, heading_deg)."""
    try:
        x, y, d = (float(v) for v in text.split(","))
    except ValueError:
        raise CalibrationError(f"board pose {text!r}: expected X_MM,Y_MM,HEADING_DEG") from None
    return x, y, d
