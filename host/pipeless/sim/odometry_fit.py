"""Fitting the simulated Create and the 2015 measurement chain to Tables 1-4 of the 2015
report (Garza et al., Advanced AGV Drive Control in a Pipeless Plant, group project report,
TU Dortmund, April 2015), with cross-validation.

`python -m pipeless.sim.odometry_fit [--runs 5] [--seed 0] [--rounds 3] [--cv]` fits from
the defaults (params.py, odometry_bench.CHAIN_2015) and prints the parameters and, per
row, sim vs the 2015 figure; --cv also fits on every three tables and predicts the fourth.
It takes minutes (each evaluation is 20 rows x runs simulated drives), so it is not part of
the tests; the tests check what the shipped defaults reproduce (odometry_bench says how
close).

Every row's residual is normalised by its bar (odometry_bench.row_bar: the 2015 samples'
standard deviation for Tables 1-2, 1 % of target for Tables 3-4). The search is a
damped Gauss-Newton on the sum of the normalised residuals' fourth powers (near the
largest miss, which the bar judges), with one-sided finite
differences on common random numbers (the same seeds for every candidate), each
parameter kept inside physical bounds, and a weak pull toward its nominal value so that a
parameter no training row constrains (the wheelbase without Table 2, the reverse factor
without Table 1) stays where a Create's data sheet puts it instead of drifting.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from .odometry_bench import (CHAIN_2015, LINEAR_MM, PROFILE_S, SEED_ANGULAR, SEED_LINEAR,
                             SEED_PROFILE, TURN_DEG, BenchConfig, linear_run, profile_run,
                             row_bar, turn_run)
from .params import create_params_for

CHAIN_FIELDS = ("stop_delay_s",)
# name: (nominal, low, high, finite-difference step). Nominal = a Create as specified
# (no ground error, no slip, the 258 mm wheelbase), the speed-up limit the firmware's wheel
# model had before any fit (350 mm/s^2), and no extra delay in the 2015 PC. The bounds are
# what is physically plausible: the PC's own share of the stop path at most 0.1 s (a GUI
# loop and a serial write), a speed-up limit between a sluggish 120 mm/s^2 and 900 mm/s^2,
# a braking limit from 400 to 3000 mm/s^2 (0.3 g, less than the tyres hold on a lab
# floor; nominal 900, the firmware's wheel model before any fit).
PARAMS = {
    "ground_scale": (1.0, 0.95, 1.05, 0.004),
    "ground_scale_reverse": (1.0, 0.97, 1.05, 0.005),
    "slip_k": (0.0, 0.0, 2e-5, 1e-6),
    "wheelbase_ratio": (1.0, 0.85, 1.1, 0.01),
    "accel_up_mm_s2": (350.0, 120.0, 900.0, 25.0),
    "accel_down_mm_s2": (900.0, 400.0, 3000.0, 150.0),
    "stop_delay_s": (0.0, 0.0, 0.1, 0.02),
}
# Weight of the pull toward nominal, per (parameter range), against residuals in bars.
PRIOR_WEIGHT = 0.05
TABLES = ("T1", "T2", "T3", "T4")


def rows(tables=TABLES) -> list[tuple]:
    out: list[tuple] = []
    if "T1" in tables:
        out += [("T1", s) for s in SEED_LINEAR]
    if "T2" in tables:
        out += [("T2", s) for s in SEED_ANGULAR]
    if "T3" in tables:
        out += [("T3", s) for s in (50, 100, 150, 190)]
    if "T4" in tables:
        out += [("T4", s) for s in (50, 100, 150, 190)]
    return out


def seed_value(row: tuple) -> float:
    table, speed = row
    if table == "T1":
        return SEED_LINEAR[speed][0]
    if table == "T2":
        return SEED_ANGULAR[speed][0]
    return SEED_PROFILE[("ramp" if table == "T3" else "rectangular", speed)][0]


def target_of(row: tuple) -> float:
    table, speed = row
    return {"T1": LINEAR_MM, "T2": TURN_DEG}.get(table, speed * PROFILE_S)


def neutral_values() -> dict[str, float]:
    """Every fitted parameter at its nominal value: where each cross-validation fold
    starts, so that no fold starts from a fit that has seen its held-out table."""
    return {n: spec[0] for n, spec in PARAMS.items()}


def current_values() -> dict[str, float]:
    """The shipped defaults (params.py and CHAIN_2015)."""
    p = create_params_for("create1")
    vals = {k: getattr(p, k) for k in PARAMS if k not in CHAIN_FIELDS}
    vals.update({k: getattr(CHAIN_2015, k) for k in CHAIN_FIELDS})
    return vals


def config_for(values: dict[str, float], runs: int, seed: int, firmware: str = "sil") -> BenchConfig:
    p = replace(create_params_for("create1"), **{k: v for k, v in values.items() if k not in CHAIN_FIELDS})
    chain = replace(CHAIN_2015, **{k: v for k, v in values.items() if k in CHAIN_FIELDS})
    return BenchConfig(runs=runs, seed=seed, firmware=firmware, params=p, chain=chain)


def simulate(values: dict[str, float], which: list[tuple], runs: int, seed: int,
             firmware: str = "sil") -> dict[tuple, float]:
    """The simulated mean (mm or deg) of each row, with the 2015 method of its table."""
    cfg = config_for(values, runs, seed, firmware)
    out = {}
    for row in which:
        table, speed = row
        if table == "T1":
            s = [linear_run(cfg, speed, "host-stop", i) for i in range(runs)]
        elif table == "T2":
            s = [turn_run(cfg, speed, "host-stop", i) for i in range(runs)]
        else:
            shape = "ramp" if table == "T3" else "rectangular"
            s = [profile_run(cfg, speed, shape, i) for i in range(runs)]
        out[row] = sum(s) / runs
    return out


def residuals(sim: dict[tuple, float], which: list[tuple]) -> np.ndarray:
    """Each row's miss in units of its bar."""
    return np.array([(sim[r] - seed_value(r)) / row_bar(r) for r in which])


def _q(r: np.ndarray) -> np.ndarray:
    # The search minimises sum(r^4): close to the largest miss, which is what the bar
    # judges, yet smooth enough for Gauss-Newton (on q = r^2 / 2).
    return 0.5 * r * r


def _prior(values: dict[str, float], names: list[str]) -> np.ndarray:
    return np.array([PRIOR_WEIGHT * (values[n] - PARAMS[n][0]) / (PARAMS[n][2] - PARAMS[n][1]) * 10
                     for n in names])


def _cost(r: np.ndarray, values: dict[str, float], names: list[str]) -> float:
    q, p = _q(r), _prior(values, names)
    return float(q @ q + p @ p)


def fit(start: dict[str, float], tables, runs: int, seed: int, rounds: int = 3,
        firmware: str = "sil", log=print) -> dict[str, float]:
    """Damped Gauss-Newton on the rows of `tables`; returns the fitted values."""
    which = rows(tables)
    names = list(PARAMS)
    x = dict(start)
    sim = simulate(x, which, runs, seed, firmware)
    r = residuals(sim, which)
    cost = _cost(r, x, names)
    log(f"[{'+'.join(tables)}] start: cost {cost:.2f}, max |residual| {np.abs(r).max():.2f} bars")
    lam = 1.0
    for rnd in range(rounds):
        jac = np.zeros((len(which), len(names)))
        for j, n in enumerate(names):
            _, lo, hi, h = PARAMS[n]
            xs = dict(x)
            xs[n] = x[n] + h if x[n] + h <= hi else x[n] - h
            step = xs[n] - x[n]
            jac[:, j] = (residuals(simulate(xs, which, runs, seed, firmware), which) - r) / step
        scale = np.array([(PARAMS[n][2] - PARAMS[n][1]) for n in names])
        jp = np.diag([PRIOR_WEIGHT * 10 / s for s in scale])
        a = np.vstack([r[:, None] * jac, jp])
        b = -np.concatenate([_q(r), _prior(x, names)])
        improved = False
        for _ in range(4):
            # Levenberg damping in units of each parameter's range.
            reg = np.diag(lam / scale)
            dx = np.linalg.lstsq(np.vstack([a, reg]), np.concatenate([b, np.zeros(len(names))]),
                                 rcond=None)[0]
            cand = {n: float(min(PARAMS[n][2], max(PARAMS[n][1], x[n] + dx[j])))
                    for j, n in enumerate(names)}
            csim = simulate(cand, which, runs, seed, firmware)
            cr = residuals(csim, which)
            ccost = _cost(cr, cand, names)
            if ccost < cost:
                x, r, cost, sim, improved = cand, cr, ccost, csim, True
                lam = max(lam / 3, 1e-3)
                break
            lam *= 4
        log(f"[{'+'.join(tables)}] round {rnd}: cost {cost:.2f}, max |residual| "
            f"{np.abs(r).max():.2f} bars" + ("" if improved else " (no step improved)"))
        if not improved:
            break
    return x


def report(values: dict[str, float], runs: int, seed: int, firmware: str = "sil",
           which: list[tuple] | None = None) -> dict[tuple, float]:
    which = which or rows()
    return simulate(values, which, runs, seed, firmware)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per row while searching")
    ap.add_argument("--check-runs", type=int, default=10, help="runs per row of the printed figures")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--firmware", default="sil")
    ap.add_argument("--cv", action="store_true", help="also fit on three tables, predict the fourth")
    ap.add_argument("--hold-out", action="append", choices=TABLES, default=[],
                    help="with --cv: only these folds (default all four)")
    ap.add_argument("--no-fit", action="store_true", help="only evaluate the defaults")
    a = ap.parse_args(argv)
    start = current_values()
    best = start if a.no_fit else fit(start, TABLES, a.runs, a.seed, a.rounds, a.firmware)
    for n in PARAMS:
        print(f"{n} = {best[n]!r}")
    sim = report(best, a.check_runs, a.seed, a.firmware)
    held: dict[tuple, float] = {}
    if a.cv:
        for out in a.hold_out or TABLES:
            train = tuple(t for t in TABLES if t != out)
            vals = fit(neutral_values(), train, a.runs, a.seed, a.rounds, a.firmware)
            print(f"fit on {'+'.join(train)}: " + ", ".join(f"{n}={vals[n]:.6g}" for n in PARAMS))
            held.update(report(vals, a.check_runs, a.seed, a.firmware, rows((out,))))
    print(f"{'row':>8s} {'2015':>8s} {'sim':>8s} {'bar':>6s} {'in bar':>6s} {'held-out':>9s} {'% tgt':>6s}")
    for row in rows():
        s, bar, tgt = sim[row], row_bar(row), target_of(row)
        line = (f"{row[0]:>3s} {row[1]:+4d} {seed_value(row):8.1f} {sim[row]:8.1f} {bar:6.1f} "
                f"{'yes' if abs(s - seed_value(row)) <= bar else 'NO':>6s}")
        if row in held:
            line += f" {held[row]:9.1f} {100 * (held[row] - seed_value(row)) / tgt:+6.2f}"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
