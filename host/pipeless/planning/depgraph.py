"""The action dependency graph of a set of routes (type-2 edges between AGVs).

Every AGV's whole timeline is a *chain* of distinct positions (equal consecutive waypoints
merged). An AGV *holds* chain point i from leaving point i-1 until reaching point i+1. Two
held points closer than separation + both adjacent step lengths conflict; the router keeps
such holds apart in plan time, so each conflicting pair has an order: the later AGV may not
leave the point before its hold until the earlier AGV has reached the point after its own.
Edges implied by an earlier gate of the same pair are dropped.

Speed (a 4-AGV plan has ~10⁶ conflicting point pairs, mostly at the station mouths every
AGV passes again and again): the chains are cut into blocks of BLOCK consecutive points,
each one long hold. Block pairs whose bounding boxes stay out of reach are skipped; block
pairs in reach whose holds are ordered in plan time get one edge for the whole block (the
later AGV waits before its block until the earlier has passed all of its block: stricter
than the point rule, and still satisfied by the plan's own timing, so no deadlock); only
block pairs whose holds overlap in time are compared point by point. The block size trades
CPU against how early a gate holds: a block is BLOCK route steps of path (at 200 mm/s up to
~20 mm each), and the later AGV waits before its whole block until the earlier one has left
its whole block. Measured on an 8-piece × 4-layer plan of 4 AGVs (~10⁴ points per chain):
110 ms of CPU with blocks of 16 points, 60 ms with 32 (526 instead of 449 gates). Executed
(`pipeless run`, seed 0): with blocks of 32 the demo took 707.8 s and bench-trio 362.25 s,
with 16 671.25 s and 339.65 s (8: 671.3 s, 336.2 s, at twice the CPU of 16).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BLOCK = 16
CHUNK = 1500  # block pairs per numpy pass (bounds memory: CHUNK × BLOCK² elements)


@dataclass
class Chain:
    xy: np.ndarray      # (n, 2) distinct consecutive positions
    t: np.ndarray       # (n,) when each is reached (0 for the start)
    first: np.ndarray   # (n, 2) (leg, waypoint) of the first waypoint at the point; -1 = none
    last: np.ndarray    # (n, 2) (leg, waypoint) of the last waypoint at the point; -1 = none
    step: np.ndarray    # (n,) larger of the distances to the previous and next point


def chain(route, arrays=None) -> Chain:
    """The AGV's whole timeline as merged positions (the same merging as the checker:
    waypoints are compared exactly as written, rounded). `arrays`: the legs' waypoints as
    arrays already (the router has them), else they are read from the legs."""
    rows = [np.array([[route.start[0], route.start[1], 0.0, -1.0, -1.0]])]
    for n, leg in enumerate(route.legs):
        w = arrays[n] if arrays is not None else np.asarray(leg.waypoints, dtype=float)
        if len(w) == 0:
            continue
        ref = np.column_stack([w[:, 0], w[:, 1], w[:, 3], np.full(len(w), leg.index, float), np.arange(len(w), dtype=float)])
        rows.append(ref)
    r = np.concatenate(rows)
    new = np.ones(len(r), bool)
    new[1:] = (np.abs(np.diff(r[:, 0])) > 1e-6) | (np.abs(np.diff(r[:, 1])) > 1e-6)
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], len(r)) - 1
    xy = r[starts, :2]
    t = r[starts, 2]
    last = r[ends, 3:5].astype(np.int64)
    first = r[starts, 3:5].astype(np.int64)
    # The start row has no leg: the point's first waypoint is the next row, if it is merged.
    if len(r) > 1 and ends[0] >= 1:
        first[0] = r[1, 3:5].astype(np.int64)
    seg = np.hypot(*(xy[1:] - xy[:-1]).T) if len(xy) > 1 else np.zeros(0)
    step = np.zeros(len(xy))
    step[1:] = seg
    step[:-1] = np.maximum(step[:-1], seg)
    return Chain(xy, t, first, last, step)


def _blocks(c: Chain):
    n = len(c.xy)
    nb = (n + BLOCK - 1) // BLOCK
    pad = nb * BLOCK - n
    x = np.concatenate([c.xy[:, 0], np.full(pad, np.nan)]).reshape(nb, BLOCK)
    y = np.concatenate([c.xy[:, 1], np.full(pad, np.nan)]).reshape(nb, BLOCK)
    s = np.concatenate([c.step, np.zeros(pad)]).reshape(nb, BLOCK)
    return (np.nanmin(x, 1), np.nanmax(x, 1), np.nanmin(y, 1), np.nanmax(y, 1), s.max(1))


def _best(ca: Chain, cb: Chain, sep: float, dt: float):
    """For both directions of the pair: best_b[j] = the largest i such that a's point i and
    b's point j conflict (|a_i - b_j| < sep + step_a[i] + step_b[j]) and a lets go of i
    before b takes j (so b may not leave j-1 until a has reached i+1); -1 = none. Likewise
    best_a[i] over b's points j."""
    na, nb = len(ca.xy), len(cb.xy)
    best_a, best_b = np.full(na, -1, np.int64), np.full(nb, -1, np.int64)
    ax0, ax1, ay0, ay1, asx = _blocks(ca)
    bx0, bx1, by0, by1, bsx = _blocks(cb)
    gx = np.maximum(0, np.maximum(ax0[:, None] - bx1[None, :], bx0[None, :] - ax1[:, None]))
    gy = np.maximum(0, np.maximum(ay0[:, None] - by1[None, :], by0[None, :] - ay1[:, None]))
    cand = np.hypot(gx, gy) < sep + asx[:, None] + bsx[None, :]
    # hold of point i: from leaving i-1 (t[i] - dt) until reaching i+1 (t[i+1])
    rel_a, rel_b = np.append(ca.t[1:], np.inf), np.append(cb.t[1:], np.inf)
    take_a, take_b = ca.t - dt, cb.t - dt
    # A block is one long hold: from leaving the point before its first point until
    # reaching the point after its last. Block pairs in reach whose holds are ordered in
    # plan time get one edge for the whole block (b waits before its block until a has
    # passed its block: every point pair inside is then ordered too); only block pairs
    # whose holds overlap in time are compared point by point.
    a0 = np.arange(len(ax0)) * BLOCK
    b0 = np.arange(len(bx0)) * BLOCK
    a1, b1 = np.minimum(a0 + BLOCK, na) - 1, np.minimum(b0 + BLOCK, nb) - 1
    ab = cand & (rel_a[a1][:, None] <= take_b[b0][None, :] + 1e-6) & (b0 >= 1)[None, :]
    ba = cand & (rel_b[b1][None, :] <= take_a[a0][:, None] + 1e-6) & (a0 >= 1)[:, None]
    P, Q = np.nonzero(ab)
    np.maximum.at(best_b, b0[Q], a1[P])
    P, Q = np.nonzero(ba)
    np.maximum.at(best_a, a0[P], b1[Q])
    BA, BB = np.nonzero(cand & ~ab & ~ba)
    off = np.arange(BLOCK)
    for c0 in range(0, len(BA), CHUNK):
        I = BA[c0:c0 + CHUNK, None] * BLOCK + off[None, :]  # (P, B)
        J = BB[c0:c0 + CHUNK, None] * BLOCK + off[None, :]
        vi, vj = I < na, J < nb
        I, J = np.minimum(I, na - 1), np.minimum(J, nb - 1)
        dx = ca.xy[I, 0][:, :, None] - cb.xy[J, 0][:, None, :]
        dy = ca.xy[I, 1][:, :, None] - cb.xy[J, 1][:, None, :]
        lim = sep + ca.step[I][:, :, None] + cb.step[J][:, None, :]
        near = (dx * dx + dy * dy < lim * lim) & vi[:, :, None] & vj[:, None, :]
        if not near.any():
            continue
        # a first: b gated at j (j >= 1) on a reaching i+1
        ab = near & (rel_a[I][:, :, None] <= take_b[J][:, None, :] + 1e-6) & (J >= 1)[:, None, :]
        cand = np.where(ab, I[:, :, None], -1).max(axis=1)  # (P, B) over b's points
        np.maximum.at(best_b, J.ravel(), cand.ravel())
        ba = near & (rel_b[J][:, None, :] <= take_a[I][:, :, None] + 1e-6) & (I >= 1)[:, :, None]
        cand = np.where(ba, J[:, None, :], -1).max(axis=2)  # (P, B) over a's points
        np.maximum.at(best_a, I.ravel(), cand.ravel())
    return best_a, best_b


def add_dependencies(routes, names, sep: float, dependency_cls, arrays=None) -> int:
    """Fill leg.deps of every route; returns the number of dependencies added. `arrays`:
    per AGV its legs' waypoints as arrays (see chain)."""
    chains = {a: chain(routes.agvs[a], arrays[a] if arrays else None) for a in names}
    added = 0
    for ia, a in enumerate(names):
        for b in names[ia + 1:]:
            ca, cb = chains[a], chains[b]
            if len(ca.xy) < 2 or len(cb.xy) < 2:
                continue
            best_a, best_b = _best(ca, cb, sep, routes.dt)
            added += _emit(routes, a, b, ca, cb, best_b, dependency_cls)
            added += _emit(routes, b, a, cb, ca, best_a, dependency_cls)
    return added


def _emit(routes, a, b, ca: Chain, cb: Chain, best_b: np.ndarray, dependency_cls) -> int:
    """Dependencies for b on a from best_b (see _best), in the order of b's points."""
    legs_b = routes.agvs[b].legs
    run, n = -1, 0
    js = np.flatnonzero(best_b >= 0)
    for j, i in zip(js.tolist(), best_b[js].tolist()):
        if i <= run:
            continue  # implied by an earlier gate of b on a
        run = i
        reached, gate = ca.first[i + 1], cb.last[j - 1]
        if reached[0] < 0 or gate[0] < 0:
            continue
        leg_b, wp_b = int(gate[0]), int(gate[1])
        if wp_b == len(legs_b[leg_b].waypoints) - 1:
            if leg_b + 1 >= len(legs_b):
                continue
            leg_b, wp_b = leg_b + 1, 0
        legs_b[leg_b].deps.append(dependency_cls(wp_b, a, int(reached[0]), int(reached[1])))
        n += 1
    return n
