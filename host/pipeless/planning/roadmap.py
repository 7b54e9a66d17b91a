"""Geometric paths over the plant floor: an 8-connected grid, A*, and line-of-sight
shortcutting.  Keeps the AGV centre off the floor edge, out of obstacles, out of every dock
lane (a lane is entered only by the firmware, straight from its approach pose) and away
from AGVs that stand still (parked) while the path is used.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ..model.plant import CREATE_RADIUS_MM, Plant, PlanningView, Pose

PRE_APPROACH_MM = 200.0  # the last straight before a station's real approach pose, along the lane axis
GROW = 0.7  # how fast a path must move away from an AGV it starts next to


class NoPath(RuntimeError):
    pass


def pre_approach(st, straight_mm: float = PRE_APPROACH_MM) -> tuple[float, float]:
    p = st.approach.offset(-straight_mm)
    return p.x, p.y


def entry_straight_mm(plant: Plant) -> float:
    """How far before a (planned) approach pose a move must already run along the lane axis:
    PRE_APPROACH_MM before the real approach pose, less what the planning view's lane mouth
    (view.MOUTH_MM, driven straight by the executor) already provides."""
    return max(0.0, PRE_APPROACH_MM - (plant.mouth_mm if isinstance(plant, PlanningView) else 0.0))


class Roadmap:
    def __init__(self, plant: Plant, grid_mm: float | None = None):
        self.plant = plant
        self.g = float(grid_mm or plant.planning.get("grid_mm", 100.0))
        x0, x1, y0, y1 = plant.floor
        edge = CREATE_RADIUS_MM + 15.0
        self.xs = np.arange(x0 + edge, x1 - edge + 1e-6, self.g)
        self.ys = np.arange(y0 + edge, y1 - edge + 1e-6, self.g)
        self.edge = edge
        X, Y = np.meshgrid(self.xs, self.ys, indexing="ij")
        self.X, self.Y = X, Y
        self.free = self._static_free(X, Y)
        # A 10 mm raster of where an AGV centre may be, ignoring other AGVs.
        self.res = 10.0
        rx = np.arange(x0, x1 + self.res, self.res)
        ry = np.arange(y0, y1 + self.res, self.res)
        RX, RY = np.meshgrid(rx, ry, indexing="ij")
        self.raster = self._raster_ok(RX, RY, plant)
        # Lane capsules: segment from just inside the approach pose to the docked pose.
        self.lanes = []
        for st in plant.stations.values():
            a = st.approach.offset(CREATE_RADIUS_MM + 40.0)
            d = st.docked_pose
            self.lanes.append((a.x, a.y, d.x, d.y))

    def _static_free(self, X, Y):
        free = np.ones(X.shape, bool)
        r = CREATE_RADIUS_MM + 15.0
        for (ox0, ox1, oy0, oy1) in self.plant.obstacles:
            free &= ~((X > ox0 - r) & (X < ox1 + r) & (Y > oy0 - r) & (Y < oy1 + r))
        for st in self.plant.stations.values():
            a, d = st.approach.offset(CREATE_RADIUS_MM + 40.0), st.docked_pose
            free &= _seg_dist(X, Y, a.x, a.y, d.x, d.y) > CREATE_RADIUS_MM + 40.0
        return free

    # --- point and segment tests -----------------------------------------------------
    @staticmethod
    def _raster_ok(x, y, plant) -> np.ndarray:
        x0, x1, y0, y1 = plant.floor
        R = CREATE_RADIUS_MM
        ok = (x >= x0 + R) & (x <= x1 - R) & (y >= y0 + R) & (y <= y1 - R)
        r = R + 10.0
        for (ox0, ox1, oy0, oy1) in plant.obstacles:
            ok &= ~((x > ox0 - r) & (x < ox1 + r) & (y > oy0 - r) & (y < oy1 + r))
        for st in plant.stations.values():
            a, d = st.approach.offset(CREATE_RADIUS_MM + 40.0), st.docked_pose
            ok &= _seg_dist(x, y, a.x, a.y, d.x, d.y) > R + 20.0
        return ok

    def points_ok(self, x: np.ndarray, y: np.ndarray, blockers) -> bool:
        """All points clear of floor edge, obstacles, lanes and blockers (vectorized)."""
        return bool(np.all(self._points_ok(np.asarray(x, float), np.asarray(y, float), blockers)))

    def _points_ok(self, x: np.ndarray, y: np.ndarray, blockers) -> np.ndarray:
        """Per point (any array shape): clear of floor edge, obstacles, lanes, blockers
        (shrunk blockers as tuples, or the same already packed by pack_blockers)."""
        x0, x1, y0, y1 = self.plant.floor
        i = np.rint((x - x0) / self.res).astype(int)
        j = np.rint((y - y0) / self.res).astype(int)
        inside = (i >= 0) & (j >= 0) & (i < self.raster.shape[0]) & (j < self.raster.shape[1])
        ok = inside & self.raster[np.clip(i, 0, self.raster.shape[0] - 1), np.clip(j, 0, self.raster.shape[1] - 1)]
        b = blockers if isinstance(blockers, np.ndarray) else pack_blockers(blockers)
        if b.size and x.size:
            # A blocker reaches at most its radius: those farther from every point are out.
            dx = np.maximum(0.0, np.maximum(x.min() - b[:, 0], b[:, 0] - x.max()))
            dy = np.maximum(0.0, np.maximum(y.min() - b[:, 1], b[:, 1] - y.max()))
            b = b[np.hypot(dx, dy) < b[:, 2]]
        if b.size:
            sh = (-1,) + (1,) * x.ndim
            bx, by, br, ds, dg, sx, sy, gx, gy = (b[:, k].reshape(sh) for k in range(9))
            rr = np.minimum(br, np.minimum(ds + GROW * np.hypot(x - sx, y - sy), dg + GROW * np.hypot(x - gx, y - gy)))
            ok &= ~np.any(np.hypot(x - bx, y - by) < rr, axis=0)
        return ok

    def segments_ok(self, p, qs: np.ndarray, blockers) -> np.ndarray:
        """segment_ok from p to each of the points qs (m, 2), as a bool array (m,)."""
        qs = np.asarray(qs, float).reshape(-1, 2)
        if len(qs) == 0:
            return np.zeros(0, bool)
        L = np.hypot(qs[:, 0] - p[0], qs[:, 1] - p[1])
        n = max(2, int(L.max() / 20.0) + 1)
        f = np.linspace(0.0, 1.0, n + 1)[None, :]
        x = p[0] + (qs[:, 0:1] - p[0]) * f
        y = p[1] + (qs[:, 1:2] - p[1]) * f
        return np.all(self._points_ok(x, y, blockers), axis=1)

    def point_ok(self, x: float, y: float, blockers) -> bool:
        return self.points_ok(np.array([x]), np.array([y]), blockers)

    def segment_ok(self, p, q, blockers) -> bool:
        n = max(2, int(math.hypot(q[0] - p[0], q[1] - p[1]) / 20.0) + 1)
        f = np.linspace(0.0, 1.0, n + 1)
        return self.points_ok(p[0] + (q[0] - p[0]) * f, p[1] + (q[1] - p[1]) * f, blockers)

    def each_segment_ok(self, p, qs, blockers) -> np.ndarray:
        """segment_ok(p, q) for each q of qs at once: every segment sampled exactly as
        segment_ok samples it (its own count of points), padded with its end point."""
        qs = np.asarray(qs, float).reshape(-1, 2)
        if len(qs) == 0:
            return np.zeros(0, bool)
        n = np.array([max(2, int(math.hypot(q[0] - p[0], q[1] - p[1]) / 20.0) + 1) for q in qs.tolist()])
        # np.linspace(0, 1, n + 1) is k * (1 / n) with the last value exactly 1.
        k = np.arange(n.max() + 1)[None, :]
        f = np.where(k < n[:, None], k * (1.0 / n)[:, None], 1.0)
        x = p[0] + (qs[:, 0:1] - p[0]) * f
        y = p[1] + (qs[:, 1:2] - p[1]) * f
        return np.all(self._points_ok(x, y, blockers), axis=1)

    # --- search ----------------------------------------------------------------------
    def path(self, start: tuple[float, float], goal: tuple[float, float],
             blockers: list[tuple[float, float, float]] = ()) -> list[tuple[float, float]]:
        """Shortest collision-free polyline start → goal.  A blocker (x, y, radius) shrinks
        to leave the start and goal outside it (the AGV is already that close)."""
        # A blocker the AGV starts (or ends) close to must be moved away from (towards)
        # steadily: its radius grows with the distance from the start (goal).
        # (A blocker named twice blocks the same points: it is tested once.)
        blockers = [(bx, by, br, math.hypot(start[0] - bx, start[1] - by) - 1.0, math.hypot(goal[0] - bx, goal[1] - by) - 1.0,
                     start, goal) for bx, by, br in dict.fromkeys((float(bx), float(by), float(br)) for bx, by, br in blockers)]
        packed = pack_blockers(blockers)
        if self.segment_ok(start, goal, packed):
            return [start, goal]
        free = self.free.copy()
        if blockers:
            X, Y = self.X[None], self.Y[None]
            bx, by, br, ds, dg, sx, sy, gx, gy = (packed[:, k, None, None] for k in range(9))
            r = np.minimum(br, np.minimum(ds + GROW * np.hypot(X - sx, Y - sy), dg + GROW * np.hypot(X - gx, Y - gy)))
            free &= np.all(np.hypot(X - bx, Y - by) >= r + 1.0, axis=0)
        # An AGV that stands where no planned path may go (beside a tape, against an
        # obstacle's margin) first makes a short straight move to the nearest free node.
        s_nodes = self._attach(start, free, packed) or self._escape(start, free)
        g_nodes = set(self._attach(goal, free, packed))
        if not s_nodes or not g_nodes:
            raise NoPath(f"no free grid point next to {start if not s_nodes else goal}")
        nx, ny = free.shape
        gx, gy = goal
        dist = {}
        prev = {}
        heap = []
        for n in s_nodes:
            d0 = math.hypot(self.xs[n[0]] - start[0], self.ys[n[1]] - start[1])
            dist[n] = d0
            prev[n] = None
            heapq.heappush(heap, (d0 + math.hypot(self.xs[n[0]] - gx, self.ys[n[1]] - gy), d0, n))
        nbrs = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
        found = None
        while heap:
            _, d, n = heapq.heappop(heap)
            if d > dist.get(n, math.inf) + 1e-9:
                continue
            if n in g_nodes:
                found = n
                break
            i, j = n
            for di, dj in nbrs:
                a, b = i + di, j + dj
                if 0 <= a < nx and 0 <= b < ny and free[a, b]:
                    nd = d + self.g * (1.4142135 if di and dj else 1.0)
                    if nd < dist.get((a, b), math.inf):
                        dist[(a, b)] = nd
                        prev[(a, b)] = n
                        h = math.hypot(self.xs[a] - gx, self.ys[b] - gy)
                        heapq.heappush(heap, (nd + h, nd, (a, b)))
        if found is None:
            raise NoPath(f"no path from ({start[0]:.0f}, {start[1]:.0f}) to ({goal[0]:.0f}, {goal[1]:.0f})")
        cells = []
        n = found
        while n is not None:
            cells.append((float(self.xs[n[0]]), float(self.ys[n[1]])))
            n = prev[n]
        pts = [start] + cells[::-1] + [goal]
        return self._shortcut(pts, packed)

    def _attach(self, p, free, blockers):
        """Grid nodes near p reachable from p in a straight free line."""
        i = int(round((p[0] - self.xs[0]) / self.g))
        j = int(round((p[1] - self.ys[0]) / self.g))
        for r in (2, 4, 7):
            a = np.arange(max(0, i - r), min(len(self.xs), i + r + 1))
            b = np.arange(max(0, j - r), min(len(self.ys), j + r + 1))
            A, B = np.meshgrid(a, b, indexing="ij")
            A, B = A.ravel(), B.ravel()
            keep = free[A, B]
            A, B = A[keep], B[keep]
            if A.size == 0:
                continue
            ok = self.segments_ok(p, np.column_stack([self.xs[A], self.ys[B]]), blockers)
            if ok.any():
                return [(int(x), int(y)) for x, y in zip(A[ok], B[ok])]
        return []

    def _escape(self, p, free, max_mm: float = 600.0):
        """The nearest free grid node within max_mm of a point no free node can be reached
        from in a straight free line (the point itself is not free), if there is one."""
        if self.point_ok(p[0], p[1], ()):
            return []
        d = np.hypot(self.X - p[0], self.Y - p[1])
        d = np.where(free, d, np.inf)
        k = int(np.argmin(d))
        if not np.isfinite(d.flat[k]) or d.flat[k] > max_mm:
            return []
        return [tuple(int(v) for v in np.unravel_index(k, d.shape))]

    def _shortcut(self, pts, blockers):
        """From each kept point, straight to the farthest later point it sees."""
        out = [pts[0]]
        i = 0
        while i < len(pts) - 1:
            j = i + 1
            if len(pts) - 1 > i + 1:
                ok = np.flatnonzero(self.each_segment_ok(pts[i], pts[i + 2:], blockers))
                if ok.size:
                    j = i + 2 + int(ok[-1])
            out.append(pts[j])
            i = j
        return out


def pack_blockers(blockers) -> np.ndarray:
    """Shrunk blockers (x, y, r, start shrink, goal shrink, start, goal) as one (m, 9)
    array: packed once per search instead of once per point test."""
    if isinstance(blockers, np.ndarray):
        return blockers
    if not blockers:
        return np.zeros((0, 9))
    return np.array([(bx, by, br, ds, dg, s[0], s[1], g[0], g[1]) for (bx, by, br, ds, dg, s, g) in blockers], float)


def _seg_dist(X, Y, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = np.clip(((X - ax) * dx + (Y - ay) * dy) / L2, 0.0, 1.0) if L2 > 0 else 0.0
    return np.hypot(X - (ax + t * dx), Y - (ay + t * dy))


def park_place(plant: Plant, agv) -> str:
    """The place an idle AGV goes to: its `park` pose, else its start (a station if it
    starts docked, e.g. a spare at a charger)."""
    if agv.park is None:
        return agv.start_docked or f"start:{agv.name}"
    return f"park:{agv.name}"


def place_pose(plant: Plant, place: str) -> Pose:
    """Where a transit starts/ends: a station's approach pose or an AGV's park/start pose."""
    if place.startswith("park:"):
        a = plant.agv(place[5:])
        return a.park if a.park is not None else a.start
    if place.startswith("start:"):
        return plant.agv(place[6:]).start
    return plant.stations[place].approach
