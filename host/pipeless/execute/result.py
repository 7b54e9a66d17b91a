"""What a run produced: the figures the report, `pipeless run --json` and the bench use."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from ..model.create import handover_tolerance_text


@dataclass
class RunResult:
    recipe: str
    plant: str
    strategy: str
    seed: int
    status: str                      # completed | stopped | failed | interrupted
    message: str
    completed: bool
    makespan_s: float                # plant time from start to the end of the last task
    planned_makespan_s: float
    pieces_done: int
    pieces_total: int
    layers_done: int
    layers_total: int
    min_sep_mm: float
    min_sep_pair: list[str] | None
    collisions: int
    handovers: list[dict]
    worst_pos_mm: float
    worst_heading_deg: float
    handovers_within: int
    wall_s: float
    realtime_factor: float
    journal: str | None
    report: str | None = None
    resumed: bool = False
    exchanges: list[dict] = field(default_factory=list)
    link: dict[str, dict] = field(default_factory=dict)
    vision: dict = field(default_factory=dict)
    stop_latency_s: dict[str, float] = field(default_factory=dict)  # link killed -> firmware stops the wheels
    rest_latency_s: dict[str, float] = field(default_factory=dict)  # link killed -> true wheel speeds 0
    # link killed -> "stopped" (STOPPED_BELOW_MM_S, see LinkDeathMeter) and its figures;
    # filled once the executor feeds a LinkDeathMeter (see LinkDeathMeter's doc)
    stopped_latency_s: dict[str, float] = field(default_factory=dict)
    link_death: dict[str, dict] = field(default_factory=dict)
    pose_error_mm: dict[str, float] = field(default_factory=dict)  # mean |estimate - truth|
    faults: dict = field(default_factory=dict)
    # hardware runs: per device, calls and the slowest call of the loop (execute/loop_guard.py)
    devices: dict[str, dict] = field(default_factory=dict)
    worst_tick_ms: float | None = None
    # The physical limit (planning/limit.py) of the run's recipe, and makespan / limit for a
    # completed one; `limit` says whether it is a proven optimum, a bound, or (kind
    # "from_state") the limit of what a resumed run had left from where its AGVs stood, to
    # which the resumed part's time (makespan less the time it resumed at) is compared.
    limit_s: float | None = None
    limit_ratio: float | None = None
    limit: dict = field(default_factory=dict)
    # Where the time went, per AGV and along the critical path (execute/time_budget.py)
    time_budget: dict = field(default_factory=dict)
    # bulky series for the report (not in --json unless asked)
    series: dict[str, Any] = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("series", None)
        for k in ("min_sep_mm", "worst_pos_mm", "worst_heading_deg"):
            if isinstance(d[k], float) and math.isinf(d[k]):
                d[k] = None
        return d

    def text(self) -> str:
        lines = [
            f"run {self.status}: {self.message}",
            f"  strategy {self.strategy}, seed {self.seed}, recipe {self.recipe}",
            f"  pieces {self.pieces_done}/{self.pieces_total}, layers {self.layers_done}/{self.layers_total}",
            # A makespan exists only for a finished recipe; an unfinished run has run so long.
            (f"  makespan {self.makespan_s:.1f} s (planned {self.planned_makespan_s:.1f} s)" if self.completed else
             f"  ran {self.makespan_s:.1f} s of plant time before it ended (planned makespan "
             f"{self.planned_makespan_s:.1f} s)"),
        ]
        if self.limit_s is not None:
            what = {"optimum": "proven optimum", "from_state": "from where the AGVs stood: get-out, then the recipe"}.get(
                self.limit.get("kind"), "CP-SAT bound")
            lines.append(f"  physical limit {self.limit_s:.1f} s ({what} at the fastest physical drive)"
                         + ("" if self.limit_ratio is None else
                            f": the resumed part took {self.limit_ratio:.2f}× the limit" if self.resumed else
                            f": makespan {self.limit_ratio:.2f}× the limit"))
        lines += [
            f"  min separation {_figure(self.min_sep_mm, '.0f', ' mm')}"
            + (" (one AGV moved: no pair to measure)" if _undefined(self.min_sep_mm) else "")
            + f", collisions {self.collisions}",
            (f"  dock hand-overs {len(self.handovers)}: worst {_figure(self.worst_pos_mm, '.1f', ' mm')} / "
             f"{_figure(self.worst_heading_deg, '.2f', '°')}, {self.handovers_within} within {handover_tolerance_text()}")
            if self.handovers else "  dock hand-overs: none",
            f"  wall {self.wall_s:.1f} s, {self.realtime_factor:.1f}× real time",
        ]
        applied = self.faults_applied()
        if applied:
            lines.append(f"  faults applied: {applied}")
        if self.exchanges:
            lines.append(f"  battery exchanges: " + ", ".join(
                f"{e['low']}→{e['spare']} ({e['role']})" for e in self.exchanges))
        if self.stop_latency_s:
            def after(k: str) -> str:
                stopped = self.stopped_latency_s.get(k)
                rest = self.rest_latency_s.get(k)
                parts = ([] if stopped is None else
                         [f"stopped (≤ {STOPPED_BELOW_MM_S:g} mm/s) after {stopped:.2f} s"])
                parts += [] if rest is None else [f"exactly 0 after {rest:.2f} s"]
                return f" ({', '.join(parts)})" if parts else ""
            lines.append("  link killed → firmware stopped the wheels after: " + ", ".join(
                f"{k} {v:.2f} s{after(k)}" for k, v in self.stop_latency_s.items()))
        if self.devices:
            name, f = max(self.devices.items(), key=lambda kv: kv[1]["worst_ms"])
            lines.append(f"  control loop: worst tick {self.worst_tick_ms:.1f} ms; slowest device call "
                         f"{f['worst_ms']:.1f} ms ({name})")
        cp = self.time_budget.get("critical_path") if self.time_budget else None
        if cp:
            lines.append("  critical path: " + ", ".join(f"{k.replace('_', ' ')} {v:.0f} s"
                                                         for k, v in cp.items() if v >= 0.5))
        if self.journal:
            lines.append(f"  journal {self.journal}")
        if self.report:
            lines.append(f"  report {self.report}")
        return "\n".join(lines)

    def faults_applied(self) -> str:
        """The faults this run was given, in words ("" for none)."""
        return fault_words(self.faults)


def _undefined(v) -> bool:
    return v is None or (isinstance(v, float) and not math.isfinite(v))


def _figure(v, fmt: str, unit: str) -> str:
    """A figure with its unit, or "—" where the run gives it no value."""
    return "—" if _undefined(v) else f"{format(v, fmt)}{unit}"


def fault_words(faults: dict) -> str:
    """The faults a run was given, in the words of --faults ("" for none)."""
    if not faults:
        return ""
    parts = []
    if faults.get("radio_loss"):
        parts.append(f"radio loss {100 * faults['radio_loss']:g} %")
    if faults.get("latency_s"):
        parts.append(f"radio latency +{1000 * faults['latency_s']:g} ms")
    if faults.get("jitter_s"):
        parts.append(f"radio jitter ±{1000 * faults['jitter_s']:g} ms")
    if faults.get("camera_drop"):
        parts.append(f"camera frames dropped {100 * faults['camera_drop']:g} %")
    for agv, t in faults.get("kill_link") or []:
        parts.append(f"link of {agv} killed at {float(t):g} s")
    for dev, how in (faults.get("station_faults") or {}).items():
        parts.append(f"PLC device {dev} {'fails' if how == 'fail' else 'never finishes'}")
    return ", ".join(parts)


# What "the AGV stopped" means for a link death (the bar: it stops within 0.6 s).
#
# Both true wheel speeds at or below 10 mm/s. The wheel servo brakes first-order (tau
# 0.09 s, sim/params.py and firmware pl_wheel.h) and below ~150 mm/s its braking is not rate
# limited, so from v it travels tau * v more: at most 0.9 mm from 10 mm/s. Less than 1 mm
# is a tenth of the dock hand-over tolerance, below what the camera resolves, and nothing
# against the separation the planner keeps; "exactly 0" takes a further ~0.2 s of that
# exponential tail only because the servo snaps to 0 below 1 mm/s. LinkDeathMeter checks
# the claim on every measurement: it reports the ground-truth travel after "stopped".
STOPPED_BELOW_MM_S = 10.0


@dataclass
class _Death:
    t_kill: float
    v_kill: float | None = None
    path_mm: float = 0.0                     # ground-truth path length since the kill
    last_xy: tuple[float, float] | None = None
    stop_cmd_s: float | None = None          # the Create was commanded to 0 (firmware stop)
    stopped_s: float | None = None           # from here on both true wheel speeds <= STOPPED_BELOW_MM_S
    stopped_path_mm: float | None = None
    stopped_speed_mm_s: float | None = None
    rest_s: float | None = None              # both true wheel speeds exactly 0

    def as_dict(self) -> dict:
        def r(x, nd=3):
            return None if x is None else round(x, nd)
        after = (None if self.stopped_path_mm is None or self.rest_s is None
                 else self.path_mm - self.stopped_path_mm)
        return {"t_kill": r(self.t_kill, 2), "speed_at_kill_mm_s": r(self.v_kill, 1),
                "stop_cmd_s": r(self.stop_cmd_s), "stopped_s": r(self.stopped_s),
                "stopped_speed_mm_s": r(self.stopped_speed_mm_s, 2), "rest_s": r(self.rest_s),
                "travelled_mm": r(self.path_mm, 1),
                "travelled_to_stopped_mm": r(self.stopped_path_mm, 1),
                "travelled_after_stopped_mm": r(after, 2)}


class LinkDeathMeter:
    """Ground-truth figures of AGVs whose link was killed (simulator only).

    The executor calls `observe` every tick for each killed AGV, with the simulator's
    commanded and true wheel speeds and the true pose, until `at_rest(agv)`; `figures()`
    gives per AGV: stop_cmd_s (death -> the firmware commanded the Create to 0),
    stopped_s (death -> both wheels <= STOPPED_BELOW_MM_S: the issue's "stops"),
    rest_s (death -> wheels exactly 0), and the path travelled after the death, up to
    "stopped" and after it (which must stay below 1 mm for the definition to hold)."""

    def __init__(self, stopped_below_mm_s: float = STOPPED_BELOW_MM_S) -> None:
        self.stopped_below_mm_s = stopped_below_mm_s
        self._d: dict[str, _Death] = {}

    def killed(self, agv: str, now: float) -> None:
        self._d.setdefault(agv, _Death(now))

    def at_rest(self, agv: str) -> bool:
        d = self._d.get(agv)
        return d is not None and d.rest_s is not None

    def observe(self, agv: str, now: float, cmd: tuple[float, float] | None,
                wheels: tuple[float, float] | None, pose: tuple | None) -> None:
        d = self._d.get(agv)
        if d is None or d.rest_s is not None:
            return
        dt = now - d.t_kill
        if pose is not None:
            xy = (float(pose[0]), float(pose[1]))
            if d.last_xy is not None:
                d.path_mm += math.hypot(xy[0] - d.last_xy[0], xy[1] - d.last_xy[1])
            d.last_xy = xy
        if cmd is not None and d.stop_cmd_s is None and cmd[0] == 0.0 and cmd[1] == 0.0:
            d.stop_cmd_s = dt
        if wheels is None:
            return
        v = max(abs(wheels[0]), abs(wheels[1]))
        if d.v_kill is None:
            d.v_kill = v
        # "stopped" is where the final stretch at or below the threshold begins: a robot
        # that was slow at the kill and sped up again (a move just starting) is not stopped.
        if v > self.stopped_below_mm_s:
            d.stopped_s = d.stopped_path_mm = d.stopped_speed_mm_s = None
        elif d.stopped_s is None:
            d.stopped_s, d.stopped_path_mm, d.stopped_speed_mm_s = dt, d.path_mm, v
        if v == 0.0:
            d.rest_s = dt

    def figures(self) -> dict[str, dict]:
        return {n: d.as_dict() for n, d in self._d.items()}

    def stopped_latency(self) -> dict[str, float]:
        return self._latency("stopped_s")

    def stop_cmd_latency(self) -> dict[str, float]:
        return self._latency("stop_cmd_s")

    def rest_latency(self) -> dict[str, float]:
        return self._latency("rest_s")

    def _latency(self, key: str) -> dict[str, float]:
        return {n: round(getattr(d, key), 3) for n, d in self._d.items() if getattr(d, key) is not None}
