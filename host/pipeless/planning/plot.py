"""Plan report images: a Gantt chart of stations and AGVs, and a plot of the paths."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from ..model.plant import Plant  # noqa: E402
from .schedule import Schedule  # noqa: E402
from .route import Routes  # noqa: E402

KIND_COLOURS = {"pickup": "#4c72b0", "fill": "#dd8452", "mix": "#55a868", "store": "#8172b3",
                "harden": "#9e9e9e", "exchange": "#c44e52", "travel": "#e6cf8b"}


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def gantt(sched: Schedule, plant: Plant, path: Path) -> Path:
    """Rows: every station, every AGV, and hardening; bars coloured by task kind."""
    rows = [s.name for s in plant.stations.values() if any(t.station == s.name for t in sched.tasks)]
    rows += sched.agvs + ["hardening"]
    fig, ax = plt.subplots(figsize=(14, 0.45 * len(rows) + 1.8))
    pieces = sorted({t.piece for t in sched.tasks if t.piece})
    for t in sched.tasks:
        targets = []
        if t.kind == "harden":
            targets = ["hardening"]
        else:
            if t.station:
                targets.append(t.station)
            if t.agv:
                targets.append(t.agv)
        for r in targets:
            y = len(rows) - 1 - rows.index(r)
            # Travel is a thin bar between the station work; hardening is hatched (no AGV works).
            ax.barh(y, t.end - t.start, left=t.start, height=0.7 if t.kind != "travel" else 0.3,
                    color=KIND_COLOURS.get(t.kind, "#999999"), edgecolor="black" if t.kind != "travel" else "none",
                    linewidth=0.4, hatch="//" if t.kind == "harden" else None)
            if t.kind != "travel" and t.piece and t.end - t.start > 0.02 * sched.makespan:
                ax.text((t.start + t.end) / 2, y, f"{t.piece}·{t.layer + 1}", ha="center", va="center", fontsize=6)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels(rows[::-1])
    ax.set_xlabel("plan time [s]")
    ax.axvline(sched.makespan, color="red", linestyle="--", linewidth=1)
    ax.set_title(f"schedule: makespan {sched.makespan:.0f} s, bound {sched.lower_bound:.0f} s, gap {100 * sched.gap:.1f} %"
                 f"{' (optimal)' if sched.proven_optimal else ''} — {_count(len(pieces), 'piece')}, "
                 f"{_count(len(sched.agvs), 'AGV')}; bars name piece·layer")
    # The legend names only the kinds this schedule has (a battery exchange is rare).
    kinds = [k for k in KIND_COLOURS if any(t.kind == k for t in sched.tasks)]
    handles = [Rectangle((0, 0), 1, 1, facecolor=KIND_COLOURS[k], edgecolor="black", linewidth=0.4,
                         hatch="//" if k == "harden" else None) for k in kinds]
    handles.append(plt.Line2D([], [], color="red", ls="--", lw=1))
    labels = kinds + ["makespan"]
    # Below the x label at a fixed distance in points (a fraction of the axes would put it
    # over the label on a chart with few rows).
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=4.5,
              ncol=len(labels), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def paths(routes: Routes, plant: Plant, path: Path) -> Path:
    """Floor, stations with their lanes, obstacles, and every AGV's routed path."""
    x0, x1, y0, y1 = plant.floor
    fig, ax = plt.subplots(figsize=(7, 7 * (y1 - y0) / (x1 - x0)))
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, linewidth=1.5))
    for (ox0, ox1, oy0, oy1) in plant.obstacles:
        ax.add_patch(Rectangle((ox0, oy0), ox1 - ox0, oy1 - oy0, color="#444444"))
    for st in plant.stations.values():
        for (a, b) in st.tape_lines():
            ax.plot([a[0], b[0]], [a[1], b[1]], color="black", linewidth=1)
        ax.text(st.approach.x, st.approach.y, st.name, fontsize=8, ha="center", va="bottom")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    handles = []
    docked = set()
    for n, (name, r) in enumerate(routes.agvs.items()):
        c = colours[n % len(colours)]
        ax.add_patch(Circle((r.start[0], r.start[1]), plant.limits.footprint_mm / 2, fill=False, color=c, linestyle=":"))
        for leg in r.legs:
            xs = [w[0] for w in leg.waypoints]
            ys = [w[1] for w in leg.waypoints]
            if leg.kind == "move":
                ax.plot(xs, ys, color=c, linewidth=1.0, alpha=0.75, zorder=3)
            elif len(xs) > 1:
                # Every AGV docks along the same lane centre line: one neutral colour under the
                # coloured paths, instead of whichever AGV was drawn last covering the others.
                key = tuple(sorted([(round(xs[0]), round(ys[0])), (round(xs[-1]), round(ys[-1]))]))
                if key not in docked:
                    docked.add(key)
                    ax.plot(xs, ys, color="#777777", linewidth=3.0, alpha=0.5, zorder=2, solid_capstyle="butt")
        moves = any(leg.kind == "move" and len(leg.waypoints) > 1 for leg in r.legs)
        handles.append(plt.Line2D([], [], color=c, lw=1.2, label=name if moves else f"{name} (does not move)"))
    handles += [plt.Line2D([], [], color="#777777", lw=3.0, alpha=0.5, label="docking in a lane (firmware)"),
                plt.Line2D([], [], color="black", lw=1, label="dock tape"),
                plt.Line2D([], [], color="grey", ls="", marker="o", mfc="none", ms=11, label="AGV at its start (footprint, its colour)")]
    if plant.obstacles:
        handles.append(Rectangle((0, 0), 1, 1, color="#444444", label="obstacle"))
    ax.set_aspect("equal")
    ax.set_xlim(x0 - 50, x1 + 50)
    ax.set_ylim(y0 - 50, y1 + 50)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_title("Routed paths of every AGV (coloured: driven by the host, grey: docking by the firmware)", fontsize=9)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def write_report(plan, plant: Plant, out_dir: Path, check_result=None) -> dict[str, str]:
    """Write gantt.png, paths.png and plan.json into out_dir; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {"gantt": str(gantt(plan.schedule, plant, out_dir / "gantt.png")),
             "paths": str(paths(plan.routes, plant, out_dir / "paths.png"))}
    (out_dir / "plan.json").write_text(plan.to_json())
    files["plan"] = str(out_dir / "plan.json")
    return files
