"""The dependency graph (planning/depgraph.py): the block sweep must order every pair of
conflicting holds that the point-by-point rule orders, and agree with the checker's
numbering of route points, and hold an AGV only about as long as the conflict needs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeless.planning import check as checker
from pipeless.planning.check import check
from pipeless.planning.depgraph import Chain, _best, chain
from pipeless.planning.plan import make_plan
from pipeless.model.plant import load_plant
from pipeless.planning.recipe import load_recipe

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def plant():
    return load_plant()


@pytest.fixture(scope="module")
def plan(plant):
    rec = load_recipe(ROOT / "examples/recipes/bench-trio.yaml", plant)
    return make_plan(rec, plant, time_limit_s=3, view=True)


def test_chain_points_match_the_checker(plan):
    for r in plan.routes.agvs.values():
        pts, where = checker._points(r)
        c = chain(r)
        assert np.allclose(c.xy, np.array(pts))
        for leg in r.legs:
            for wi in (0, len(leg.waypoints) - 1):
                k = where[(leg.index, wi)]
                assert tuple(c.first[k]) <= (leg.index, wi) <= tuple(c.last[k])


def test_every_conflicting_pair_of_holds_is_gated(plan, plant):
    """Brute force over all point pairs: whenever a's hold of point i conflicts with b's hold
    of point j and a lets go first, b has a dependency on a that keeps it before j until a
    has reached at least i + 1."""
    routes = plan.routes
    sep = plant.limits.footprint_mm + plant.limits.safety_margin_mm
    pts_where = {a: checker._points(r) for a, r in routes.agvs.items()}
    chains = {a: chain(r) for a, r in routes.agvs.items()}
    # gates[b][a]: list of (point b may not leave, point of a it waits for)
    gates = {b: {} for b in routes.agvs}
    for b, r in routes.agvs.items():
        for leg in r.legs:
            for d in leg.deps:
                here = pts_where[b][1][(leg.index, d.waypoint)]
                target = pts_where[d.agv][1][(d.leg, d.reached)]
                gates[b].setdefault(d.agv, []).append((here, target))
    checked = 0
    for a, ca in chains.items():
        for b, cb in chains.items():
            if a == b or len(ca.xy) < 2 or len(cb.xy) < 2:
                continue
            d = np.hypot(ca.xy[:, None, 0] - cb.xy[None, :, 0], ca.xy[:, None, 1] - cb.xy[None, :, 1])
            near = d < sep + ca.step[:, None] + cb.step[None, :]
            rel_a = np.append(ca.t[1:], np.inf)
            first = near & (rel_a[:, None] <= cb.t[None, :] - routes.dt + 1e-6)
            first[:, 0] = False
            I, J = np.nonzero(first)
            g = np.array(sorted(gates[b].get(a, [])), dtype=np.int64).reshape(-1, 2)
            # for each j: the furthest point of a that some gate of b before j waits for
            if len(g):
                reach = np.maximum.accumulate(g[:, 1])
                k = np.searchsorted(g[:, 0], J - 1, side="right") - 1
                waited = np.where(k >= 0, reach[np.maximum(k, 0)], -1)
            else:
                waited = np.full(len(J), -1)
            bad = np.flatnonzero(waited < I + 1)
            assert bad.size == 0, (a, b, I[bad[:3]], J[bad[:3]])
            checked += len(I)
    assert checked > 0


def test_graph_is_acyclic_and_delay_robust(plan, plant):
    assert not plan.routes.failures
    res = check(plan.routes, plant, trials=6, seed=11)
    assert res.ok, res.violations[:3]
    assert res.acyclic and res.robust_trials == 6
    assert res.robust_min_separation_mm >= res.required_mm
    assert plan.routes.depgraph_ms > 0 and plan.routes.router_ms_max_group >= plan.routes.overhead_ms


def _straight(x0, y0, x1, y1, t0, step_mm=20.0, dt=0.1):
    """A chain driven at step_mm per route step from (x0, y0) to (x1, y1), starting at t0."""
    n = int(round(np.hypot(x1 - x0, y1 - y0) / step_mm))
    f = np.linspace(0.0, 1.0, n + 1)
    xy = np.column_stack([x0 + (x1 - x0) * f, y0 + (y1 - y0) * f])
    idx = np.column_stack([np.zeros(n + 1, np.int64), np.arange(n + 1)])
    return Chain(xy, t0 + dt * np.arange(n + 1), idx, idx, np.full(n + 1, step_mm))


@pytest.mark.parametrize("offset_mm", [0.0, 90.0, 170.0, 250.0, 330.0, 410.0, 490.0, 570.0])
def test_a_gate_holds_close_to_the_crossing(offset_mm):
    """Two AGVs cross at right angles, one well after the other: the later one is held no
    more than 400 mm before its first point in reach of the earlier one's path, and let go
    once the earlier one is no more than 400 mm past its own last such point (a coarse gate
    makes AGVs stand while the crossing is long free). The offsets move the crossing
    against the block boundaries."""
    sep = 460.0
    a = _straight(-3000.0 - offset_mm, 0.0, 3000.0, 0.0, 0.0)
    b = _straight(offset_mm, -3000.0, offset_mm, 3000.0, 100.0)
    _, best_b = _best(a, b, sep, 0.1)
    reach = sep + 2 * 20.0
    near_b = np.flatnonzero(np.abs(b.xy[:, 1]) < reach)
    near_a = np.flatnonzero(np.abs(a.xy[:, 0] - offset_mm) < reach)
    gated = np.flatnonzero(best_b >= 0)
    assert len(gated), "the later AGV is never gated on the earlier one"
    first_gate = gated[0]
    assert first_gate <= near_b[0], "gated only after it is already in reach"
    assert (near_b[0] - first_gate) * 20.0 <= 400.0
    released = best_b[gated].max()
    assert released >= near_a[-1], "let go before the earlier AGV has left the crossing"
    assert (released - near_a[-1]) * 20.0 <= 400.0
