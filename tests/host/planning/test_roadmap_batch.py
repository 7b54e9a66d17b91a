"""The roadmap's batched segment test is the one-at-a-time test, point for point: a faster
shortcut and attach must not change which paths the router finds."""

import math
import random

import numpy as np

from pipeless.planning.reach import load_plant
from pipeless.planning.roadmap import Roadmap, pack_blockers
from pipeless.planning.route import _Move
from pipeless.planning.motion import line, turn
from pipeless.planning.travel import DT
from pipeless.planning.view import planning_view


def _shrunk(p, g, blockers):
    return [(bx, by, br, math.hypot(p[0] - bx, p[1] - by) - 1.0, math.hypot(g[0] - bx, g[1] - by) - 1.0, p, g)
            for bx, by, br in blockers]


def test_each_segment_ok_matches_segment_ok():
    rm = Roadmap(planning_view(load_plant(None)), 100.0)
    x0, x1, y0, y1 = rm.plant.floor
    rng = random.Random(3)
    seen = set()
    for _ in range(200):
        p = (rng.uniform(x0, x1), rng.uniform(y0, y1))
        qs = [(rng.uniform(x0, x1), rng.uniform(y0, y1)) for _ in range(rng.randint(1, 12))]
        blk = _shrunk(p, qs[0], [(rng.uniform(x0, x1), rng.uniform(y0, y1), 505.0) for _ in range(rng.randint(0, 4))])
        batched = rm.each_segment_ok(p, qs, pack_blockers(blk))
        single = np.array([rm.segment_ok(p, q, blk) for q in qs])
        assert (batched == single).all()
        seen.update(single.tolist())
    assert seen == {True, False}  # both outcomes were exercised


def test_far_blockers_change_nothing():
    """Blockers beyond their radius of every tested point are skipped; the answer stays."""
    rm = Roadmap(planning_view(load_plant(None)), 100.0)
    p, q = (-800.0, -1200.0), (800.0, -1200.0)
    near = _shrunk(p, q, [(0.0, -1300.0, 300.0)])
    far = _shrunk(p, q, [(0.0, 1500.0, 300.0), (1400.0, 1800.0, 300.0)])
    assert not rm.segment_ok(p, q, near)
    assert not rm.segment_ok(p, q, near + far)
    assert rm.segment_ok(p, q, far) == rm.segment_ok(p, q, ())


def test_lazy_move_counts_the_steps_it_samples():
    rng = random.Random(1)
    for k in range(2000):
        if k % 2:
            pc = line(0, 0, rng.uniform(1, 4000), rng.uniform(-10, 10), rng.choice([100, 200, 300]), rng.choice([50, 100, 400]))
        else:
            pc = turn(0, 0, rng.uniform(-3, 3), rng.uniform(-3, 3), rng.choice([0.5, 1.0, 2.0]), rng.choice([1.0, 4.0]))
        mv = _Move(0, 1, pc)
        assert mv.n == len(mv.rel) - 1 == len(pc.sample(DT)) - 1
