"""Curved moves: a stretch of a roadmap path driven through its corners on arcs, without
stopping to turn in place.

The arcs are fastest.blended_path's (the widest tangent arc at each corner, each segment
lending at most half its length to a corner at each of its ends), with two bounds a path
that is to be driven needs and the limit does not:
* an arc passes inside its corner by at most MAX_CUT_MM, so the curve stays near the
  polyline the roadmap found clear (the caller checks every sample against the static
  plant anyway, and the router times the samples against every other AGV, so the corner
  cut never has to fit inside a safety margin);
* the outer wheel stays within the plant's speed limit (the executor's wheel limiter caps
  each wheel there: an arc planned faster would be driven slower than planned, and off
  the curve while the limiter scales the turn down).
The speed profile is fastest.speed_profile's, from rest to rest; the samples carry v and
ω = v·κ, so the follower gets the curvature as feed-forward.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.plant import Limits
from .fastest import blended_path, speed_profile, step_times

MAX_CUT_MM = 200.0


def blend_samples(points, lim: Limits, dt: float, wheelbase_mm: float,
                  max_cut_mm: float = MAX_CUT_MM) -> np.ndarray | None:
    """Rows x, y, heading, v, w at 0, dt, 2·dt, ... (the last one at the end, at rest) of a
    rest-to-rest drive along `points` with arcs at the inner corners; None where the path
    reverses (that needs a stop and a turn in place) or has no length."""
    elements = blended_path(points, lim, max_cut_mm, wheel_mm_s=lim.speed_mm_s, wheelbase_mm=wheelbase_mm)
    if not elements or any(length <= 1e-9 for length, _, _ in elements):
        return None
    ds, v, _ = speed_profile(elements, lim)
    node_t = np.concatenate(([0.0], np.cumsum(step_times(ds, v))))
    node_s = np.concatenate(([0.0], np.cumsum(ds)))
    total = float(node_t[-1])
    n = max(1, int(math.ceil(total / dt - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt, total)
    # Along each step the acceleration is constant (the profile's own model).
    i = np.clip(np.searchsorted(node_t, t, side="right") - 1, 0, len(ds) - 1)
    tau = t - node_t[i]
    a = (v[i + 1] ** 2 - v[i] ** 2) / (2.0 * ds[i])
    s = np.clip(node_s[i] + v[i] * tau + 0.5 * a * tau * tau, node_s[i], node_s[i + 1])
    speed = np.clip(v[i] + a * tau, 0.0, None)
    speed[-1] = 0.0
    x, y, th, kappa = _poses_at(points, elements, s)
    return np.column_stack([x, y, th, speed, speed * kappa])


def _poses_at(points, elements, s: np.ndarray):
    """Pose (x, y, heading) and curvature at arc lengths s along the elements, which start
    at points[0] heading along the first segment."""
    x0, y0 = points[0]
    first = next(p for p in points[1:] if math.hypot(p[0] - x0, p[1] - y0) > 1e-6)
    th0 = math.atan2(first[1] - y0, first[0] - x0)
    starts, sx, sy, sth, kap = [], [], [], [], []
    acc_s, cx, cy, cth = 0.0, float(x0), float(y0), th0
    for length, _, bend in elements:
        k = bend / length
        starts.append(acc_s)
        sx.append(cx)
        sy.append(cy)
        sth.append(cth)
        kap.append(k)
        cx, cy, cth = _advance(cx, cy, cth, k, length)
        acc_s += length
    e = np.clip(np.searchsorted(np.array(starts), s, side="right") - 1, 0, len(elements) - 1)
    u = s - np.array(starts)[e]
    bx, by, bth, bk = np.array(sx)[e], np.array(sy)[e], np.array(sth)[e], np.array(kap)[e]
    x, y, th = _advance(bx, by, bth, bk, u)
    return x, y, np.arctan2(np.sin(th), np.cos(th)), bk


def _advance(x, y, th, k, u):
    """Pose after arc length u on a curve of constant curvature k (0: a straight)."""
    straight = np.abs(k) < 1e-12
    ks = np.where(straight, 1.0, k)
    th1 = th + k * u
    ax = np.where(straight, u * np.cos(th), (np.sin(th1) - np.sin(th)) / ks)
    ay = np.where(straight, u * np.sin(th), (np.cos(th) - np.cos(th1)) / ks)
    if np.ndim(ax) == 0:
        return float(x + ax), float(y + ay), float(th1)
    return x + ax, y + ay, th1


def corner_moves(chains, lim: Limits, dt: float, wheelbase_mm: float, clear) -> list[tuple[int, int, np.ndarray]]:
    """Moves through the corners of a path's chains, as (from stop, to stop, samples).

    A chain is a run of straights joined by corners that may be driven on arcs: a list of
    lines, each the list of its stops (index, (x, y)) from its start (the previous line's
    end) to its end. A move starts at a line's start or at its last stop before the corner
    and ends, past one or more corners, at a later line's first stop, its last stop
    before its end, or its end. `clear(x, y)`: every sample clear of the static plant."""
    out = []
    for chain in chains:
        for a in range(len(chain) - 1):
            starts = {chain[a][0], chain[a][-2]}
            for b in range(a + 1, len(chain)):
                line = chain[b]
                ends = {line[1], line[-1]} | ({line[-2]} if len(line) > 2 else set())
                corners = [chain[c][0][1] for c in range(a + 1, b + 1)]
                for i, p in sorted(starts):
                    for j, q in sorted(ends):
                        rel = blend_samples([p, *corners, q], lim, dt, wheelbase_mm)
                        if rel is not None and clear(rel[:, 0], rel[:, 1]):
                            out.append((i, j, rel))
    return out
