"""Camera sources behind one interface: the simulated plant camera, a V4L2 device or any
OpenCV VideoCapture URL, a video file, an image glob. Every frame carries its capture time.

    src = open_source("sim", plant=plant, poses=lambda t: {1: Pose(...), ...})
    frame = src.read(now)          # step-driven: the caller passes the current time
    frame.image, frame.t, frame.truth

`read(now)` returns a Frame or None (no new frame / end of stream). Timestamps: the sim source
stamps frames with the time it rendered them at; a file/glob source with its position in the
stream (index / fps, or the container's timestamp); a live device with the injected clock's
time when the frame was grabbed.
"""

from __future__ import annotations

import glob as _glob
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Protocol

import cv2
import numpy as np

from ..model.plant import Plant, Pose, load_plant
from .camera import CameraModel
from .render import FrameTruth, Realism, SceneRenderer

IMAGE_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm"}


class SourceError(RuntimeError):
    """A camera source cannot be opened or read; the message names it."""


@dataclass
class Frame:
    image: np.ndarray  # BGR uint8 H×W×3
    t: float  # capture time, seconds (source clock)
    index: int
    name: str = ""  # file name or source label
    truth: FrameTruth | None = None  # ground truth (sim source only)


class CameraSource(Protocol):
    def read(self, now: float | None = None) -> Frame | None: ...
    def close(self) -> None: ...


class SimSource:
    """Frames rendered from the simulated plant at a fixed rate (default 5 Hz).

    `poses(t)` returns the ground-truth {robot_id: Pose} at time t; an optional
    `motion(t)` returns {robot_id: (vx, vy, omega)} for motion blur. `read(now)` renders a
    frame only when a camera period has elapsed since the last one (None otherwise), stamped
    with the camera's capture time."""

    def __init__(self, poses: Callable[[float], dict[int, Pose]], plant: Plant | None = None,
                 camera: CameraModel | None = None, realism: Realism = Realism(), rate_hz: float = 5.0,
                 seed: int = 0, motion: Callable[[float], dict] | None = None):
        self.plant = plant or load_plant()
        self.camera = camera or CameraModel.default_sim()
        self.poses, self.motion = poses, motion
        self.period = 1.0 / rate_hz
        self.renderer = SceneRenderer(self.plant, self.camera, realism, seed=seed)
        self.rng = np.random.default_rng(seed)
        self._next_t: float | None = None
        self._index = 0

    def read(self, now: float | None = None) -> Frame | None:
        if now is None:
            now = self._next_t if self._next_t is not None else 0.0
        if self._next_t is not None and now + 1e-9 < self._next_t:
            return None
        # Capture on the camera's own grid of instants, so frame times do not depend on how
        # often the loop polls.
        t = now if self._next_t is None else self._next_t + self.period * int((now - self._next_t) / self.period + 1e-9)
        self._next_t = t + self.period
        img, truth = self.renderer.render(self.poses(t), self.rng, t, self.motion(t) if self.motion else None)
        self._index += 1
        return Frame(img, t, self._index - 1, "sim", truth)

    def close(self) -> None:
        pass


class CaptureSource:
    """A V4L2 device (int index or /dev/videoN), an OpenCV URL, or a video file."""

    def __init__(self, spec: str | int, clock=None, is_file: bool = False):
        self.spec, self.clock, self.is_file = spec, clock, is_file
        self.cap = cv2.VideoCapture(spec)
        if not self.cap.isOpened():
            if isinstance(spec, str) and os.path.isfile(spec):  # there, but not a video
                raise SourceError(f"camera source {spec!r}: not a video or image OpenCV can read")
            raise SourceError(f"camera source {spec!r}: cannot open (no such device, file or stream)")
        self._index = 0

    def read(self, now: float | None = None) -> Frame | None:
        ok, img = self.cap.read()
        if not ok or img is None:
            return None
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        if self.is_file:
            t = float(self.cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
        else:
            t = self.clock.now() if self.clock is not None else (now if now is not None else 0.0)
        self._index += 1
        return Frame(img, t, self._index - 1, str(self.spec))

    def close(self) -> None:
        self.cap.release()


class GlobSource:
    """Image files (a glob pattern, a directory or an explicit list), in name order, stamped
    index / fps."""

    def __init__(self, files: list[str], fps: float = 5.0, label: str = ""):
        if not files:
            raise SourceError(f"camera source {label!r}: no image files match")
        self.files, self.fps = files, fps
        self._index = 0

    def read(self, now: float | None = None) -> Frame | None:
        while self._index < len(self.files):
            f = self.files[self._index]
            self._index += 1
            img = cv2.imread(f, cv2.IMREAD_COLOR)
            if img is None:
                raise SourceError(f"{f}: cannot read image (missing, corrupt or not an image)")
            return Frame(img, (self._index - 1) / self.fps, self._index - 1, f)
        return None

    def close(self) -> None:
        pass


def open_source(spec: str | int, *, poses: Callable[[float], dict[int, Pose]] | None = None,
                plant: Plant | None = None, camera: CameraModel | None = None,
                realism: Realism = Realism(), rate_hz: float = 5.0, seed: int = 0, clock=None,
                fps: float = 5.0, motion=None) -> CameraSource:
    """Open a camera source by name: "sim", a device ("/dev/video0", "0"), a URL
    ("rtsp://…", "http://…"), a video file, an image file, a directory or a glob."""
    if spec == "sim":
        if poses is None:
            raise SourceError("camera source 'sim' needs poses=callable(t) -> {robot_id: Pose}")
        return SimSource(poses, plant, camera, realism, rate_hz, seed, motion)
    if isinstance(spec, int) or (isinstance(spec, str) and spec.isdigit()):
        return CaptureSource(int(spec), clock)
    s = str(spec)
    if s.startswith("/dev/video") or "://" in s:
        return CaptureSource(s, clock)
    if any(ch in s for ch in "*?["):
        return GlobSource(sorted(_glob.glob(s)), fps, s)
    p = Path(s)
    if p.is_dir():
        return GlobSource(sorted(str(f) for f in p.iterdir() if f.suffix.lower() in IMAGE_EXTS), fps, s)
    if not p.exists():
        raise SourceError(f"camera source {s!r}: no such file, device or directory")
    if p.suffix.lower() in IMAGE_EXTS:
        return GlobSource([s], fps, s)
    if not os.access(s, os.R_OK):
        raise SourceError(f"camera source {s!r}: not readable")
    return CaptureSource(s, is_file=True)
