"""A blocking camera source (V4L2, RTSP, a video file) read by a worker thread.

cv2.VideoCapture.read() waits for the next frame (up to a frame period, longer when an RTSP
stream stalls or reconnects), so the control loop must never call it. `LatestFrame` calls it
in its own thread, at most once per camera period, keeps only the newest frame, and drops a
frame whose size is not the calibrated one; `read(now)` takes that frame (or None) at once.
Frames are stamped with their capture instant: arrival − `latency_s`, carried onto the
caller's clock.
"""

from __future__ import annotations

import threading

from ..model.clock import plant_monotonic, time_scale
from .sources import Frame


class LatestFrame:
    def __init__(self, source, *, latency_s: float, period_s: float,
                 expect_size: tuple[int, int] | None = None) -> None:
        self.source, self.latency_s, self.period_s = source, float(latency_s), float(period_s)
        self.expect_size = expect_size
        self.frames = 0        # handed to the loop
        self.skipped = 0       # superseded before the loop took them
        self.rejected = 0      # not the calibrated size
        self.error = ""
        self._lock = threading.Lock()
        self._newest: tuple[Frame, float] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._work, name="camera reader", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while not self._stop.is_set():
            began = plant_monotonic()
            try:
                frame = self.source.read(None)
            except Exception as exc:  # noqa: BLE001 - a broken source is reported, not raised in a thread
                self.error = str(exc)
                frame = None
            if frame is not None:
                size = (frame.image.shape[1], frame.image.shape[0])
                if self.expect_size is not None and size != tuple(self.expect_size):
                    self.rejected += 1
                    self.error = (f"a {size[0]}×{size[1]} frame, but the calibration is for "
                                  f"{self.expect_size[0]}×{self.expect_size[1]}")
                else:
                    with self._lock:
                        self.skipped += self._newest is not None
                        self._newest = (frame, plant_monotonic())
            self._stop.wait(max(0.0, self.period_s - (plant_monotonic() - began)) / time_scale())

    def read(self, now: float | None = None) -> Frame | None:
        with self._lock:
            newest, self._newest = self._newest, None
        if newest is None:
            return None
        frame, arrival = newest
        mono = plant_monotonic()
        frame.t = (mono if now is None else now) - (mono - arrival) - self.latency_s
        self.frames += 1
        return frame

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.source.close()
