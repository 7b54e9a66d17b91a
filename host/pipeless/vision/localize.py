"""The LED localizer: frame → robot id, position (mm) and heading (rad) in the plant frame.

Pipeline (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group project report, TU
Dortmund, April 2015, §5.2, made faster and stricter):

1. Segment: the marker LEDs are red, so a pixel is a candidate where R − G exceeds a
   threshold. That rejects white glare (bolts, tape, saturated acrylic) whatever the
   exposure, where a brightness threshold would not. Full-frame search does this on a
   4× subsampled grid only to find candidate windows; every measurement is made at full
   resolution inside small windows.
2. Blobs: connected components in the window, filtered by area and elongation (acrylic
   streaks), each reduced to a weighted sub-pixel centroid.
3. Map: only those centroids are undistorted (the CameraModel's inverse) and intersected
   with the LED plane, so the geometry below is metric (mm) and distortion-free.
4. Decode: cluster the points, find the main triangle by its side lengths (apex = vertex
   opposite the short base), read the extra LEDs on either side with the sign of the cross
   product, and fit the robot pose to every matched LED (least squares). A cluster without a
   triangle, with extras at no known place, or an id not in `known_ids` is no robot.
5. Track: with every known robot tracked, the next call looks only at windows around the
   predicted positions; a robot lost (or never seen) triggers a full-frame search. A tracked
   robot keeps its identity when identity LEDs go dark (seen as a pattern with fewer extras,
   reported at half confidence); a contradicting pattern at its place is dropped.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import markers
from .camera import CameraModel

COARSE_STRIDE = 4
LOST_SEARCH_S = 10.0  # search the full frame on every call this long after losing a robot


@dataclass(frozen=True)
class Detection:
    robot_id: int
    x_mm: float
    y_mm: float
    heading_rad: float
    confidence: float  # 0..1: pattern fit quality and how clean the cluster was
    leds_px: tuple = ()  # matched LED centroids (pixels), for overlays and debugging

    def to_dict(self) -> dict:
        return {"robot_id": self.robot_id, "x_mm": round(self.x_mm, 2), "y_mm": round(self.y_mm, 2),
                "heading_deg": round(math.degrees(self.heading_rad), 3),
                "heading_rad": round(self.heading_rad, 5), "confidence": round(self.confidence, 3)}


@dataclass
class _Track:
    det: Detection
    t: float
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0

    def predict(self, t: float) -> tuple[float, float, float]:
        dt = max(0.0, min(t - self.t, 2.0))
        return self.det.x_mm + self.vx * dt, self.det.y_mm + self.vy * dt, self.det.heading_rad + self.omega * dt


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def fit_rigid(model, meas) -> tuple[float, float, float, float]:
    """Least-squares 2-D rigid transform model→meas (sequences of N (x, y) pairs, N ≥ 2);
    returns (x, y, theta, rms residual in mm). Plain Python floats: N is 3–5 and this runs
    per candidate, where numpy's call overhead would dominate."""
    n = len(model)
    mx = sum(p[0] for p in model) / n
    my = sum(p[1] for p in model) / n
    px = sum(p[0] for p in meas) / n
    py = sum(p[1] for p in meas) / n
    s = c = 0.0
    for (ax, ay), (bx, by) in zip(model, meas):
        ax, ay, bx, by = ax - mx, ay - my, bx - px, by - py
        s += ax * by - ay * bx
        c += ax * bx + ay * by
    th = math.atan2(s, c)
    co, si = math.cos(th), math.sin(th)
    tx, ty = px - (co * mx - si * my), py - (si * mx + co * my)
    err = 0.0
    for (ax, ay), (bx, by) in zip(model, meas):
        ex, ey = bx - (co * ax - si * ay + tx), by - (si * ax + co * ay + ty)
        err += ex * ex + ey * ey
    return tx, ty, th, math.sqrt(err / n)


class Localizer:
    """Finds the robots of `known_ids` in frames of one calibrated camera, tracking between calls."""

    def __init__(self, camera: CameraModel, known_ids=frozenset({1, 2, 3, 4}), *,
                 redness_threshold: int = 45, tri_tol_mm: float = 9.0, slot_tol_mm: float = 12.0,
                 max_fit_rms_mm: float = 6.0, search_every: int = 5, window_margin_mm: float = 70.0):
        if not camera.has_pose:
            raise ValueError("the localizer needs a camera model with a floor pose")
        self.camera = camera
        self.known_ids = frozenset(int(i) for i in known_ids)
        unknown = self.known_ids - set(markers.EXTRAS)
        if unknown:
            raise ValueError(f"no LED pattern for robot ids {sorted(unknown)}")
        self.thr = int(redness_threshold)
        self.tri_tol = tri_tol_mm
        self.slot_tol = slot_tol_mm
        self.max_rms = max_fit_rms_mm
        self.search_every = search_every
        self.margin = window_margin_mm
        self.tracks: dict[int, _Track] = {}
        self._calls_since_search = 0
        self._lost: dict[int, float] = {}  # robot id → when its track was lost
        self.last_mode = "none"

    def reset(self) -> None:
        self.tracks.clear()
        self._lost.clear()

    # ---------------------------------------------------------------- public
    def locate(self, image: np.ndarray, t: float) -> list[Detection]:
        """Detections in `image` captured at time t (s); uses and updates the tracks.

        Windows around the tracked robots first; a full-frame search when there are no
        tracks, while a robot lost in the last LOST_SEARCH_S seconds is not found again
        (every call), and every `search_every` calls while another known id is missing."""
        self._check(image)
        dets: dict[int, Detection] = {}
        if self.tracks:
            dets = self._keep_identities(self._track(image, t), t)
            for rid in set(self.tracks) - set(dets):
                self._lost[rid] = t
        self._lost = {rid: tl for rid, tl in self._lost.items()
                      if rid not in dets and t - tl <= LOST_SEARCH_S}
        missing = self.known_ids - set(dets)
        self._calls_since_search += 1
        if not self.tracks or self._lost or (missing and self._calls_since_search >= self.search_every):
            self.last_mode = "full"
            self._calls_since_search = 0
            for d in self._keep_identities(self._search(image), t).values():
                if d.robot_id not in dets or d.confidence > dets[d.robot_id].confidence:
                    dets[d.robot_id] = d
                self._lost.pop(d.robot_id, None)
        else:
            self.last_mode = "track"
        self._update_tracks(dets, t)
        return sorted(dets.values(), key=lambda d: d.robot_id)

    def _keep_identities(self, dets: list[Detection], t: float) -> dict[int, Detection]:
        """No identity switch on a tracked robot: a detection where robot k is tracked that
        decodes as another id is robot k with identity LEDs missing (occluded or failed) if
        its lit extras are a subset of k's, and is dropped for this frame otherwise."""
        out: dict[int, Detection] = {}
        for d in sorted(dets, key=lambda d: -d.confidence):
            rid = d.robot_id
            near = None
            for tid, tr in self.tracks.items():
                x, y, _ = tr.predict(t)
                if math.hypot(d.x_mm - x, d.y_mm - y) < 100.0:
                    near = tid
                    break
            if near is not None and near != rid:
                if set(markers.EXTRAS[rid]) < set(markers.EXTRAS[near]):
                    d = Detection(near, d.x_mm, d.y_mm, d.heading_rad, 0.5 * d.confidence, d.leds_px)
                    rid = near
                else:
                    continue
            if rid not in out:
                out[rid] = d
        return out

    def locate_full(self, image: np.ndarray) -> list[Detection]:
        """A full-frame search that neither uses nor changes the tracks (one-off frames)."""
        self._check(image)
        best: dict[int, Detection] = {}
        for d in self._search(image):
            if d.robot_id not in best or d.confidence > best[d.robot_id].confidence:
                best[d.robot_id] = d
        return sorted(best.values(), key=lambda d: d.robot_id)

    # ---------------------------------------------------------------- stages
    def _check(self, image) -> None:
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError("expected a BGR uint8 image (H×W×3)")
        if image.shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(f"image is {image.shape[1]}×{image.shape[0]} but the camera model is "
                             f"{self.camera.width}×{self.camera.height}")

    def _search(self, image: np.ndarray) -> list[Detection]:
        """Full-frame search: a coarse redness pass finds candidate windows, measured at full resolution."""
        s = COARSE_STRIDE
        r = np.ascontiguousarray(image[::s, ::s, 2])
        g = np.ascontiguousarray(image[::s, ::s, 1])
        mask = cv2.compare(cv2.subtract(r, g), self.thr, cv2.CMP_GT)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return []
        pts = np.array([c.reshape(-1, 2).mean(axis=0) for c in contours]) * s
        # Group coarse blobs into robot-sized windows (union of blobs closer than ~a marker).
        grp = self._group(pts, 90.0)
        blobs = []
        h, w = image.shape[:2]
        for members in grp:
            p = pts[members]
            x0 = max(int(p[:, 0].min()) - 16, 0)
            x1 = min(int(p[:, 0].max()) + 17, w)
            y0 = max(int(p[:, 1].min()) - 16, 0)
            y1 = min(int(p[:, 1].max()) + 17, h)
            blobs.extend(self._blobs(image, x0, y0, x1, y1))
        return self._decode(np.array(blobs) if blobs else np.zeros((0, 2)), None)

    @staticmethod
    def _group(pts: np.ndarray, dist: float) -> list[list[int]]:
        """Single-linkage groups of points closer than `dist` (union–find)."""
        n = len(pts)
        parent = list(range(n))

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i
        close = np.sum((pts[:, None, :] - pts[None, :, :]) ** 2, axis=2) < dist * dist
        ii, jj = np.nonzero(np.triu(close, 1))
        for i, j in zip(ii.tolist(), jj.tolist()):
            a, b = find(i), find(j)
            if a != b:
                parent[a] = b
        groups: dict[int, list[int]] = {}
        for i in range(n):
            groups.setdefault(find(i), []).append(i)
        return list(groups.values())

    def _blobs(self, image: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> list[tuple[float, float]]:
        """Sub-pixel centroids of LED-coloured blobs inside one full-resolution window."""
        roi = image[y0:y1, x0:x1]
        red = cv2.subtract(cv2.extractChannel(roi, 2), cv2.extractChannel(roi, 1))
        mask = cv2.compare(red, self.thr, cv2.CMP_GT)
        # Outer contours are several times cheaper than labelling the window.
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return []
        # Weight = redness above threshold; LED blobs are far apart, so a blob's bounding box
        # holds no other blob and its moments give the weighted centroid directly.
        weight = cv2.subtract(red, self.thr)
        rh, rw = red.shape
        at_edge = x0 == 0 or y0 == 0 or x1 == image.shape[1] or y1 == image.shape[0]
        out = []
        for c in contours:
            bx, by, bw, bh = cv2.boundingRect(c)
            if bw < 3 or bh < 3 or bw > 40 or bh > 40:
                continue  # noise speck or a large glare patch
            if max(bw, bh) > 2.2 * min(bw, bh) + 2:  # elongated: a streak, not an LED
                continue
            if (bx == 0 or by == 0 or bx + bw == rw or by + bh == rh) and not at_edge:
                continue  # cut by the window: it belongs to a neighbouring window/robot
            m = cv2.moments(weight[by:by + bh, bx:bx + bw])
            if m["m00"] <= 0:
                continue
            out.append((x0 + bx + m["m10"] / m["m00"], y0 + by + m["m01"] / m["m00"]))
        return out

    def _decode(self, blobs_px: np.ndarray, expect: int | None) -> list[Detection]:
        if len(blobs_px) < 3:
            return []
        # Dedupe blobs found twice by overlapping windows.
        d2 = np.sum((blobs_px[:, None, :] - blobs_px[None, :, :]) ** 2, axis=2)
        dup = np.triu(d2 < 4.0, 1).any(axis=0)
        px = blobs_px[~dup]
        mm = self.camera.pixels_to_led_plane(px)
        dets = []
        for members in self._group(mm, 175.0):
            if len(members) >= 3:
                dets.extend(self._decode_cluster(mm[members], px[members], expect))
        return dets

    def _decode_cluster(self, mm: np.ndarray, px: np.ndarray, expect: int | None) -> list[Detection]:
        found = []
        pts = [tuple(p) for p in mm.tolist()]  # plain floats: this is the per-frame hot loop
        free = set(range(len(pts)))
        D = np.sqrt(np.sum((mm[:, None, :] - mm[None, :, :]) ** 2, axis=2)).tolist()
        while len(free) >= 3:
            best = None
            for tri in itertools.combinations(sorted(free), 3):
                cand = self._try_triangle(pts, D, tri, free)
                if cand is not None and (best is None or (cand[0], -cand[1]) > (best[0], -best[1])):
                    best = cand
            if best is None:
                break
            n_matched, rms, rid, pose, used, unexplained = best
            free -= set(used)
            if rid not in self.known_ids or rms > self.max_rms:
                continue  # a real pattern shape but no robot we know of: not a detection
            if expect is not None and rid != expect:
                continue
            conf = math.exp(-0.5 * (rms / 2.5) ** 2) * (0.9 ** unexplained)
            found.append(Detection(rid, pose[0], pose[1], _wrap(pose[2]), float(conf),
                                   tuple((float(a), float(b)) for a, b in px[list(used)])))
        return found

    def _try_triangle(self, pts: list, D: list, tri: tuple[int, int, int], free: set[int]):
        i, j, k = tri
        # Side opposite each vertex.
        (s0, apex), (s1, _), (s2, _) = sorted(((D[j][k], i), (D[i][k], j), (D[i][j], k)))
        tb, tl1, tl2 = markers.TRIANGLE_SIDES
        tol = self.tri_tol
        if abs(s0 - tb) > tol or abs(s1 - tl1) > tol or abs(s2 - tl2) > tol:
            return None
        b1, b2 = [v for v in tri if v != apex]
        ax, ay = pts[apex]
        mx, my = (pts[b1][0] + pts[b2][0]) / 2, (pts[b1][1] + pts[b2][1]) / 2
        hx, hy = ax - mx, ay - my  # heading vector p12 → apex
        # Left base LED: positive cross product with the heading.
        if hx * (pts[b1][1] - my) - hy * (pts[b1][0] - mx) < 0:
            b1, b2 = b2, b1
        used = [apex, b1, b2]
        model = [markers.APEX, markers.BASE_LEFT, markers.BASE_RIGHT]
        x, y, th, _ = fit_rigid(model, [pts[q] for q in used])
        c, s = math.cos(th), math.sin(th)
        extras = set()
        unexplained = 0
        for q_i in free - set(used):
            px_, py_ = pts[q_i]
            qx, qy = px_ - x, py_ - y
            lx, ly = c * qx + s * qy, -s * qx + c * qy
            if math.hypot(lx, ly) > 230:
                continue  # belongs to something else in the cluster
            # Which side of the heading (Garza et al. 2015, §5.2.4: sign of the cross product p3 × p12).
            side = "left" if hx * (py_ - my) - hy * (px_ - mx) > 0 else "right"
            slot = markers.EXTRA_POS[side]
            if math.hypot(lx - slot[0], ly - slot[1]) < self.slot_tol and side not in extras:
                extras.add(side)
                used.append(q_i)
                model.append(slot)
            else:
                unexplained += 1
        rid = markers.id_from_extras(extras)
        if rid is None:
            return None
        x, y, th, rms = fit_rigid(model, [pts[q] for q in used])
        return len(used), rms, rid, (x, y, th), used, unexplained

    def _track(self, image: np.ndarray, t: float) -> list[Detection]:
        """Look only at windows around each track's predicted position."""
        cam = self.camera
        h, w = image.shape[:2]
        m = self.margin + 120.0
        boxes = []
        for tr in self.tracks.values():
            x, y, _ = tr.predict(t)
            boxes += [(x - m, y - m), (x + m, y - m), (x + m, y + m), (x - m, y + m)]
        uv = cam.project(np.column_stack([boxes, np.full(len(boxes), cam.led_height_mm)]))
        blobs = []
        for k in range(len(self.tracks)):
            c = uv[4 * k:4 * k + 4]
            x0, x1 = max(int(c[:, 0].min()), 0), min(int(c[:, 0].max()) + 1, w)
            y0, y1 = max(int(c[:, 1].min()), 0), min(int(c[:, 1].max()) + 1, h)
            if x0 < x1 and y0 < y1:
                blobs.extend(self._blobs(image, x0, y0, x1, y1))
        return self._decode(np.array(blobs) if blobs else np.zeros((0, 2)), None)

    def _update_tracks(self, dets: dict[int, Detection], t: float) -> None:
        new = {}
        for rid, d in dets.items():
            old = self.tracks.get(rid)
            tr = _Track(d, t)
            if old is not None and 0 < t - old.t < 2.0:
                dt = t - old.t
                a = 0.6  # smooth the velocity estimate a little
                tr.vx = a * (d.x_mm - old.det.x_mm) / dt + (1 - a) * old.vx
                tr.vy = a * (d.y_mm - old.det.y_mm) / dt + (1 - a) * old.vy
                tr.omega = a * _wrap(d.heading_rad - old.det.heading_rad) / dt + (1 - a) * old.omega
            new[rid] = tr
        self.tracks = new
