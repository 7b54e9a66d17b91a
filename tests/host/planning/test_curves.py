"""Curved moves (planning/curves.py): the samples keep the plant's limits, the router plans
them through corners, and the independent checker sweeps the curve, not the polyline."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pipeless.model.create import WHEELBASE_MM
from pipeless.model.plant import Limits, load_plant
from pipeless.planning.check import check
from pipeless.planning.curves import blend_samples
from pipeless.planning.motion import polyline_pieces
from pipeless.planning.route import DT, AgvRoute, Leg, Routes

LIM = Limits(speed_mm_s=200.0, accel_mm_s2=200.0, turn_rate_rad_s=math.radians(90))
WB = max(WHEELBASE_MM.values())


def test_a_corner_is_driven_on_an_arc_within_the_limits():
    rel = blend_samples([(0, 0), (1000, 0), (1000, 1000)], LIM, DT, WB)
    x, y, th, v, w = rel.T
    assert (x[0], y[0], v[0]) == (0, 0, 0)
    assert x[-1] == pytest.approx(1000) and y[-1] == pytest.approx(1000) and v[-1] == 0
    assert th[-1] == pytest.approx(math.pi / 2)
    turning = np.abs(w) > 1e-6
    assert np.all(v[turning] > 100), "the corner is turned while moving, not in place"
    # the arc passes at most MAX_CUT_MM (200) inside the corner: R(√2 − 1) ≤ 200
    assert np.min(np.hypot(x - 1000, y)) == pytest.approx(200, abs=2)
    assert np.max(v * np.abs(w)) <= LIM.accel_mm_s2 + 1e-6  # sideways: the spill limit
    assert np.max(v + np.abs(w) * WB / 2) <= LIM.speed_mm_s + 1e-6  # the outer wheel
    chord = np.hypot(np.diff(x), np.diff(y)) / DT
    assert np.max(chord) <= LIM.speed_mm_s + 1e-6
    # feed-forward: ω is v times the arc's curvature; the heading follows it
    dth = np.diff(th)
    assert np.allclose(dth[turning[1:]], (w[1:] * DT)[turning[1:]], atol=0.02)
    # faster than drive, stop, turn in place, drive
    straight = sum(p.duration for p in polyline_pieces([(0, 0), (1000, 0), (1000, 1000)], 0.0, math.pi / 2,
                                                       200.0, 200.0, LIM.turn_rate_rad_s, 2 * LIM.turn_rate_rad_s))
    assert (len(rel) - 1) * DT < straight - 2.0


def _open_plant():
    plant = load_plant()
    return dataclasses.replace(plant, stations={}, obstacles=[], floor=(-1000.0, 4000.0, -1000.0, 4000.0),
                               limits=dataclasses.replace(plant.limits, speed_mm_s=200.0, accel_mm_s2=200.0,
                                                          turn_rate_rad_s=math.radians(90)))


def _leg(rows: np.ndarray, t0: float) -> Leg:
    wps = [[float(r[0]), float(r[1]), float(r[2]), round(t0 + k * DT, 3), float(r[3]), float(r[4])]
           for k, r in enumerate(rows)]
    return Leg(0, "move", "corner", None, wps)


def _routes(plant, mover_rows, stander_xy) -> Routes:
    duration = (len(mover_rows) - 1) * DT
    stand = np.array([[stander_xy[0], stander_xy[1], 0.0, 0.0, 0.0]] * (int(round(duration / DT)) + 1))
    agvs = {"a": AgvRoute("a", [0.0, 0.0, 0.0], [_leg(mover_rows, 0.0)]),
            "b": AgvRoute("b", [stander_xy[0], stander_xy[1], 0.0], [_leg(stand, 0.0)])}
    lim = plant.limits
    return Routes(agvs, DT, lim.footprint_mm + lim.safety_margin_mm, lim.footprint_mm, duration, 0.0, [])


def _polyline_rows(points, th_end, lim):
    pieces = polyline_pieces(points, 0.0, th_end, lim.speed_mm_s, lim.accel_mm_s2, lim.turn_rate_rad_s,
                             2 * lim.turn_rate_rad_s)
    return np.concatenate([p.sample(DT)[(1 if i else 0):] for i, p in enumerate(pieces)])


def test_the_checker_rejects_a_curved_plan_whose_sweep_collides():
    plant = _open_plant()
    required = plant.limits.footprint_mm + plant.limits.safety_margin_mm  # 460 mm
    corner = [(0, 0), (2000, 0), (2000, 2000)]
    # An AGV stands inside the corner, 750 mm from it on the bisector: 530 mm from the
    # polyline (clear), but an arc cutting the corner by 400 mm passes 350 mm from it.
    b = (2000 - 750 / math.sqrt(2), 750 / math.sqrt(2))
    turning_in_place = check(_routes(plant, _polyline_rows(corner, math.pi / 2, plant.limits), b), plant, trials=0)
    assert turning_in_place.ok, turning_in_place.violations
    assert turning_in_place.min_separation_mm == pytest.approx(530, abs=2)
    arc = blend_samples(corner, plant.limits, DT, WB, max_cut_mm=400.0)
    res = check(_routes(plant, arc, b), plant, trials=0)
    assert not res.ok
    assert res.min_separation_mm == pytest.approx(350, abs=3)
    assert any("a and b are" in v and f"need {required:.0f}" in v for v in res.violations)


def test_the_checker_rejects_a_curve_beyond_the_spill_limit_or_into_a_lane():
    plant = _open_plant()
    corner = [(0, 0), (2000, 0), (2000, 2000)]
    arc = blend_samples(corner, plant.limits, DT, WB)
    assert check(_routes(plant, arc, (-900, 3900)), plant, trials=0).ok
    # a tight arc (R = 72 mm, 72 mm/s: 71 mm/s² sideways) timed twice as fast: 4× that
    tight = blend_samples(corner, plant.limits, DT, WB, max_cut_mm=30.0)
    fast = _routes(plant, tight, (-900, 3900))
    for k, w in enumerate(fast.agvs["a"].legs[0].waypoints):
        w[3] = round(k * DT / 2, 3)
    res = check(fast, plant, trials=0)
    assert any("sideways" in v for v in res.violations), res.violations
    # a station whose lane the arc crosses (its mouth pose 300 mm before the corner's arc)
    st = next(iter(load_plant().stations.values()))
    lane = dataclasses.replace(st, approach=type(st.approach)(1500.0, 300.0, -math.pi / 2))
    res = check(_routes(plant, arc, (-900, 3900)), dataclasses.replace(plant, stations={"s": lane}), trials=0)
    assert any("lane of station s" in v for v in res.violations), res.violations


def test_a_plan_for_the_classic_strategy_turns_every_corner_in_place():
    from pathlib import Path

    from pipeless.planning.plan import make_plan
    from pipeless.planning.recipe import load_recipe

    plant = load_plant()
    rec = load_recipe(Path(__file__).resolve().parents[3] / "examples/recipes/small.yaml", plant)
    plan = make_plan(rec, plant, time_limit_s=2, view=True, curves=False)
    rows = [w for r in plan.routes.agvs.values() for l in r.legs for w in l.waypoints]
    assert rows and not any(abs(w[4]) > 1.0 and abs(w[5]) > 1e-3 for w in rows)
