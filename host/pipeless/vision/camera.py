"""The camera model: intrinsics, lens distortion and the camera's pose over the plant floor.

One object serves both directions, each through OpenCV's own functions and never through a
shared shortcut:

* forward (renderer, calibration report): `project()` → cv2.projectPoints,
  cv2.fisheye.projectPoints or cv2.omnidir.projectPoints;
* inverse (localizer, floor mapping): `pixels_to_plane()` undistorts only the given points
  (cv2.undistortPointsIter / cv2.fisheye.undistortPoints / cv2.omnidir.undistortPoints) and
  intersects the viewing rays with
  a horizontal plane at the requested height, so each LED is mapped with the plane at its own
  height above the floor (a fixed floor homography is off by about d·h/H).

Frames: plant frame in mm (x right, y up, z up from the floor); the stored pose (rvec, tvec)
maps plant points into the camera frame (OpenCV convention: x right, y down, z forward).
Pixel centres follow OpenCV: pixel (0, 0) is centred on coordinate (0.0, 0.0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

MODELS = ("pinhole", "rational", "fisheye", "omnidir")
# Number of distortion coefficients each model stores (OpenCV order). The omnidirectional
# (Mei) model adds `xi`, the offset of the projection centre from the unit sphere's centre:
# xi > 1 images rays beyond 90° off the axis, i.e. lenses at and beyond 180°.
DIST_LEN = {"pinhole": 5, "rational": 8, "fisheye": 4, "omnidir": 4}

# Default LED plane: height of the marker PCB's LEDs above the floor (mm).
DEFAULT_LED_HEIGHT_MM = 110.0


class CameraModelError(ValueError):
    """A camera model file or value is invalid; the message names the file and field."""


@dataclass
class CameraModel:
    width: int
    height: int
    K: np.ndarray  # 3×3 intrinsics
    dist: np.ndarray  # DIST_LEN[model] coefficients, OpenCV order
    model: str = "pinhole"  # pinhole (plumb-bob k1 k2 p1 p2 k3) | rational | fisheye | omnidir
    rvec: np.ndarray | None = None  # plant → camera rotation (Rodrigues)
    tvec: np.ndarray | None = None  # plant → camera translation (mm)
    led_height_mm: float = DEFAULT_LED_HEIGHT_MM
    meta: dict = field(default_factory=dict)  # calibration figures, source notes
    xi: float = 0.0  # omnidir only (Mei's xi)

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise CameraModelError(f"unknown distortion model {self.model!r} (choose {', '.join(MODELS)})")
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        d = np.asarray(self.dist, dtype=np.float64).ravel()
        n = DIST_LEN[self.model]
        if d.size > n:
            d = d[:n]
        self.dist = np.concatenate([d, np.zeros(n - d.size)])
        self.xi = float(self.xi)
        if self.rvec is not None:
            self.rvec = np.asarray(self.rvec, dtype=np.float64).reshape(3, 1)
            self.tvec = np.asarray(self.tvec, dtype=np.float64).reshape(3, 1)

    # ---------------------------------------------------------------- construction
    @classmethod
    def default_sim(cls) -> "CameraModel":
        """The simulated plant camera: the real plant's 1600×1200 plumb-bob camera (as its 2018 ROS version gives it), 2.8 m above
        the plant centre, looking straight down with a small tilt, the plant's long axis (y)
        along the image's long side (u). The whole floor of examples/plants/default.yaml
        (x ±1600, y ±2000 mm) is in view."""
        K = np.array([[885.0, 0, 821.0], [0, 888.0, 577.0], [0, 0, 1]])
        dist = np.array([-0.251, 0.057, -0.0007, -0.0008, 0.0])
        # Camera axes expressed in the plant frame: image u → plant +y, image v → plant +x,
        # optical axis straight down.
        r_wc = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        tilt, _ = cv2.Rodrigues(np.array([math.radians(0.8), math.radians(-0.5), math.radians(0.6)]))
        r_wc = tilt @ r_wc
        centre = np.array([15.0, -25.0, 2800.0])
        return cls.from_world_pose(1600, 1200, K, dist, "pinhole", r_wc, centre,
                                   meta={"source": "default_sim: the plant camera of the 2018 ROS version"})

    @classmethod
    def from_world_pose(cls, width, height, K, dist, model, r_wc, centre, **kw) -> "CameraModel":
        """Build from the camera's axes in the plant frame (columns of r_wc) and its centre."""
        r_cw = np.asarray(r_wc, dtype=np.float64).T
        rvec, _ = cv2.Rodrigues(r_cw)
        tvec = -r_cw @ np.asarray(centre, dtype=np.float64).reshape(3, 1)
        return cls(width, height, K, dist, model, rvec, tvec, **kw)

    def with_pose(self, rvec, tvec) -> "CameraModel":
        return CameraModel(self.width, self.height, self.K.copy(), self.dist.copy(), self.model,
                           np.asarray(rvec, float), np.asarray(tvec, float), self.led_height_mm,
                           dict(self.meta), self.xi)

    def scaled(self, factor: float) -> "CameraModel":
        """The same lens and pose for an image scaled by `factor` (test and preview images)."""
        K = self.K.copy()
        K[0, 0] *= factor
        K[1, 1] *= factor
        # Keep OpenCV's pixel-centre convention exact under scaling.
        K[0, 2] = (K[0, 2] + 0.5) * factor - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * factor - 0.5
        return CameraModel(round(self.width * factor), round(self.height * factor), K,
                           self.dist.copy(), self.model, self.rvec, self.tvec, self.led_height_mm,
                           dict(self.meta), self.xi)

    # ---------------------------------------------------------------- geometry
    @property
    def has_pose(self) -> bool:
        return self.rvec is not None

    def _require_pose(self) -> None:
        if not self.has_pose:
            raise CameraModelError("camera model has no floor pose; run the floor-mapping step of "
                                   "`pipeless calibrate` first")

    @property
    def rotation(self) -> np.ndarray:
        """Plant → camera rotation matrix."""
        self._require_pose()
        return cv2.Rodrigues(self.rvec)[0]

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in the plant frame (mm)."""
        return (-self.rotation.T @ self.tvec).ravel()

    def project(self, points, rvec=None, tvec=None) -> np.ndarray:
        """Project N×3 points (plant frame, mm, or the frame of rvec/tvec) to N×2 pixels with
        OpenCV's forward model."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 3)
        if rvec is None:
            self._require_pose()
            rvec, tvec = self.rvec, self.tvec
        if self.model == "fisheye":
            uv, _ = cv2.fisheye.projectPoints(pts, rvec, tvec, self.K, self.dist)
        elif self.model == "omnidir":
            uv, _ = cv2.omnidir.projectPoints(pts, np.asarray(rvec, np.float64).reshape(1, 3),
                                              np.asarray(tvec, np.float64).reshape(1, 3), self.K, self.xi,
                                              self.dist.reshape(1, 4))
        else:
            uv, _ = cv2.projectPoints(pts, rvec, tvec, self.K, self.dist)
        return uv.reshape(-1, 2)

    def normalize(self, pixels) -> np.ndarray:
        """Undistort N×2 pixels to N×2 normalized image coordinates (x/z, y/z); NaN for a pixel
        whose ray points backwards (z ≤ 0) or lies outside the lens's image."""
        d = self.rays(pixels)
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = d[:, :2] / d[:, 2:3]
        xy[~(d[:, 2] > 0)] = np.nan
        return xy

    def rays(self, pixels) -> np.ndarray:
        """Unit viewing rays (camera frame, N×3) of N×2 pixels; NaN rows where the model has
        no ray (outside a circular fisheye's image)."""
        uv = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        if uv.shape[0] == 0:
            return np.zeros((0, 3))
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-10)
        if self.model == "omnidir":
            # Mei's distortion is the plumb-bob radial-tangential one applied on Mei's plane
            # m = Xs / (zs + xi); cv2.omnidir.undistortPoints returns x/z, which loses the rays
            # beyond 90°, so undistort on that plane and lift to the unit sphere here.
            m = cv2.undistortPointsIter(uv, self.K, np.append(self.dist, 0.0), None, None, crit).reshape(-1, 2)
            r2 = np.sum(m * m, axis=1)
            xi = self.xi
            with np.errstate(invalid="ignore"):
                s = (xi + np.sqrt(1.0 + (1.0 - xi * xi) * r2)) / (r2 + 1.0)
            d = np.column_stack([s * m[:, 0], s * m[:, 1], s - xi])
        else:
            if self.model == "fisheye":
                xy = cv2.fisheye.undistortPoints(uv, self.K, self.dist, criteria=crit)
            else:
                xy = cv2.undistortPointsIter(uv, self.K, self.dist, None, None, crit)
            xy = xy.reshape(-1, 2)
            d = np.column_stack([xy, np.ones(len(xy))])
            off = uv.reshape(-1, 2) - self.K[:2, 2]
            if self.model == "fisheye":
                # OpenCV clamps the distorted angle at 90°: past that radius (a circular
                # fisheye's dark border) the model has no ray.
                theta_d = np.hypot(off[:, 0] / self.K[0, 0], off[:, 1] / self.K[1, 1])
                d[theta_d >= math.pi / 2] = np.nan
            else:
                # Past its own reach a strong barrel model's inverse flips the ray over.
                d[np.sum(off * xy, axis=1) < 0] = np.nan
        with np.errstate(invalid="ignore"):
            return d / np.linalg.norm(d, axis=1, keepdims=True)

    def pixels_to_plane(self, pixels, z_mm: float | np.ndarray = 0.0) -> np.ndarray:
        """Map N×2 pixels to N×2 plant (x, y) mm on the horizontal plane at height z_mm
        (scalar or one height per point)."""
        R = self.rotation
        rays = self.rays(pixels) @ R  # = (R.T @ d).T, rays in plant frame
        c = self.centre
        s = (np.asarray(z_mm, dtype=np.float64) - c[2]) / rays[:, 2]
        return c[:2] + rays[:, :2] * s[:, None]

    def pixels_to_led_plane(self, pixels) -> np.ndarray:
        return self.pixels_to_plane(pixels, self.led_height_mm)

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict:
        d = {
            "image": {"width": int(self.width), "height": int(self.height)},
            "model": self.model,
            "K": [[float(v) for v in row] for row in self.K],
            "dist": [float(v) for v in self.dist],
            "led_height_mm": float(self.led_height_mm),
        }
        if self.model == "omnidir":
            d["xi"] = float(self.xi)
        if self.has_pose:
            d["floor_pose"] = {"rvec": [float(v) for v in self.rvec.ravel()],
                               "tvec_mm": [float(v) for v in self.tvec.ravel()]}
        if self.meta:
            d["meta"] = _plain(self.meta)
        return d

    def save(self, path: str | Path) -> None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        text = "# pipeless camera model (OpenCV conventions; plant frame in mm)\n"
        text += yaml.safe_dump(self.to_dict(), sort_keys=False)
        tmp = p.with_suffix(p.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(p)  # never leave a half-written model behind

    @classmethod
    def from_dict(cls, d: dict, where: str = "camera model") -> "CameraModel":
        try:
            model = d.get("model", "pinhole")
            if model not in MODELS:
                raise CameraModelError(f"{where}: model: {model!r} is not one of {', '.join(MODELS)}")
            K = np.asarray(d["K"], dtype=np.float64)
            if K.shape != (3, 3):
                raise CameraModelError(f"{where}: K must be 3×3, got shape {K.shape}")
            dist = np.asarray(d["dist"], dtype=np.float64).ravel()
            if dist.size != DIST_LEN[model]:
                raise CameraModelError(f"{where}: dist must have {DIST_LEN[model]} values for "
                                       f"model {model}, got {dist.size}")
            xi = float(d["xi"]) if model == "omnidir" else 0.0
            img = d["image"]
            pose = d.get("floor_pose")
            rvec = tvec = None
            if pose is not None:
                rvec = np.asarray(pose["rvec"], dtype=np.float64)
                tvec = np.asarray(pose["tvec_mm"], dtype=np.float64)
                if rvec.size != 3 or tvec.size != 3:
                    raise CameraModelError(f"{where}: floor_pose rvec and tvec_mm need 3 values each")
            return cls(int(img["width"]), int(img["height"]), K, dist, model, rvec, tvec,
                       float(d.get("led_height_mm", DEFAULT_LED_HEIGHT_MM)), dict(d.get("meta") or {}), xi)
        except CameraModelError:
            raise
        except KeyError as exc:
            raise CameraModelError(f"{where}: no {exc.args[0]!r}: not a camera model (one has model, K, dist "
                                   "and image; `pipeless calibrate --out FILE` writes one)") from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise CameraModelError(f"{where}: missing or invalid field ({exc})") from None

    @classmethod
    def load(cls, path: str | Path) -> "CameraModel":
        p = Path(path)
        try:
            doc = yaml.safe_load(p.read_text(encoding="utf-8"))
        except UnicodeDecodeError:
            raise CameraModelError(f"{p}: not a text file (not UTF-8); expected a camera model YAML") from None
        except OSError as exc:
            raise CameraModelError(f"{p}: cannot read camera model: {exc.strerror}") from None
        except yaml.YAMLError as exc:
            raise CameraModelError(f"{p}: not valid YAML: {exc}") from None
        if not isinstance(doc, dict):
            raise CameraModelError(f"{p}: expected a mapping at the top level")
        return cls.from_dict(doc, where=str(p))


def _plain(o):
    if isinstance(o, dict):
        return {str(k): _plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_plain(v) for v in o]
    if hasattr(o, "tolist"):
        return o.tolist()
    return o
