"""What a run produced: the figures the report, `pipeless run --json` and the bench use."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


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
    rest_latency_s: dict[str, float] = field(default_factory=dict)  # link killed -> wheels below 5 mm/s
    pose_error_mm: dict[str, float] = field(default_factory=dict)  # mean |estimate - truth|
    faults: dict = field(default_factory=dict)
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
            f"  makespan {self.makespan_s:.1f} s (planned {self.planned_makespan_s:.1f} s)",
            f"  min separation {self.min_sep_mm:.0f} mm, collisions {self.collisions}",
            f"  dock hand-overs {len(self.handovers)}: worst {self.worst_pos_mm:.1f} mm / "
            f"{self.worst_heading_deg:.2f}°, {self.handovers_within} within 10 mm / 1°",
            f"  wall {self.wall_s:.1f} s, {self.realtime_factor:.1f}× real time",
        ]
        if self.exchanges:
            lines.append(f"  battery exchanges: " + ", ".join(
                f"{e['low']}→{e['spare']} ({e['role']})" for e in self.exchanges))
        if self.stop_latency_s:
            lines.append("  link killed → firmware stopped the wheels after: " + ", ".join(
                f"{k} {v:.2f} s (at rest after {self.rest_latency_s.get(k, float('nan')):.2f} s)"
                for k, v in self.stop_latency_s.items()))
        if self.journal:
            lines.append(f"  journal {self.journal}")
        if self.report:
            lines.append(f"  report {self.report}")
        return "\n".join(lines)
