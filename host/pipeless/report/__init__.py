"""Run reports: one HTML page with PNG figures (matplotlib, Agg backend).

    write_report(result, plant, out_dir) -> path of index.html

Figures: planned vs actual Gantt of the station tasks, ground-truth paths over the plant
floor, pose error at every dock hand-over, battery curves, and overview.png with all of
them, and budget.png, where the time went (report/budget.py); the page adds the summary, the hand-overs and the link statistics per AGV. Actual
figures come from the run's journal (report/history.py), so a resumed run's report shows
every part of it, with the interruption and any collision marked.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..model.create import HANDOVER_HEADING_TOL_DEG, HANDOVER_POS_TOL_MM  # noqa: E402
from .budget import budget_table, draw_budget  # noqa: E402

COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
LINESTYLES = ["-", "--", "-.", ":"]
MARKERS = ["o", "s", "^", "D", "v", "P"]
STATION_TASKS = ("pickup", "fill", "mix", "store", "exchange")
TOLERANCE_MM, TOLERANCE_DEG = HANDOVER_POS_TOL_MM, HANDOVER_HEADING_TOL_DEG
# The 2015 system's hand-over errors (Garza et al., Advanced AGV Drive Control in a Pipeless
# Plant, group project report, TU Dortmund, April 2015), quoted beside the plot, not drawn:
# a 70 mm line would squash the few-mm errors of this system to the floor of the axis.
ERROR_2015_MM, ERROR_2015_DEG = 70.0, 2.0


def _agv_style(names: list[str]) -> dict[str, dict]:
    """One colour, line style and marker per AGV, the same in every figure."""
    return {n: {"color": COLOURS[i % len(COLOURS)], "ls": LINESTYLES[i % len(LINESTYLES)],
                "marker": MARKERS[i % len(MARKERS)]} for i, n in enumerate(sorted(set(names)))}


def _actual_tasks(res, hist) -> list[dict]:
    if hist is not None and hist.tasks:
        return hist.tasks
    return [t for t in res.series.get("tasks", []) if t["end"] is not None]


def _draw_gantt(ax, res, hist) -> None:
    off = res.series.get("t_offset", 0.0)
    planned = [t for t in res.series.get("planned", []) if t["kind"] in STATION_TASKS and t["agv"]]
    actual = _actual_tasks(res, hist)
    # The first role on top, as a list reads (row 0 is the bottom of the axis).
    roles = sorted({t["agv"] for t in planned} | {t["role"] for t in actual}, reverse=True)
    kinds = {k: COLOURS[i % len(COLOURS)] for i, k in enumerate(STATION_TASKS)}
    for i, role in enumerate(roles):
        for t in planned:
            if t["agv"] == role:
                ax.barh(i + 0.2, t["end"] - t["start"], left=t["start"] + off, height=0.35,
                        color=kinds[t["kind"]], alpha=0.35, edgecolor="none")
        for t in actual:
            if t["role"] == role and t["op"] in kinds:
                failed = t.get("ok") is False
                ax.barh(i - 0.2, t["end"] - t["start"], left=t["start"], height=0.35, color=kinds[t["op"]],
                        edgecolor="red" if failed else "black", linewidth=1.5 if failed else 0.3,
                        hatch="xx" if failed else None)
    # One tick per bar, at the bar: a label pair on one tick crowds it when there are few roles.
    ticks = [(i + dy, f"{r}  {what}") for i, r in enumerate(roles) for dy, what in ((0.2, "plan"), (-0.2, "actual"))]
    ax.set_yticks([y for y, _ in ticks], [label for _, label in ticks], fontsize=8)
    ax.tick_params(axis="y", length=0)
    for i in range(1, len(roles)):  # rows of different roles apart
        ax.axhline(i - 0.5, color="0.85", lw=0.6)
    ax.set_xlabel("plant time [s]")
    ax.set_title("Station tasks per AGV role: planned (light, upper bar) vs actual (solid, lower bar)", fontsize=10)
    # The legend names what is drawn: a battery exchange or a failed task only when there is one.
    drawn = {t["kind"] for t in planned} | {t["op"] for t in actual if t["role"] in roles}
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, label=k) for k, c in kinds.items() if k in drawn]
    if any(t.get("ok") is False and t["op"] in kinds for t in actual):
        handles.append(plt.Rectangle((0, 0), 1, 1, facecolor="white", edgecolor="red", hatch="xx", label="failed"))
    handles += _interruption_marks(ax, hist)
    for c in (hist.collisions if hist else []):
        ax.axvline(c["t"], color="red", lw=1.5)
    if hist and hist.collisions:
        handles.append(plt.Line2D([], [], color="red", lw=1.5, label="collision"))
    ax.set_ylim(-0.7, len(roles) - 0.3)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)


def _interruption_marks(ax, hist) -> list:
    """Vertical lines where a part of the run ended and where a resume started."""
    if hist is None or not hist.resumes:
        return []
    for t in hist.resumes:
        ax.axvline(t, color="black", ls="--", lw=1)
    return [plt.Line2D([], [], color="black", ls="--", lw=1, label="interrupted, resumed here")]


def _draw_trajectories(ax, res, plant, hist, style) -> None:
    x0, x1, y0, y1 = plant.floor
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=True, color="#f4f1ea", zorder=0))
    for (ox0, ox1, oy0, oy1) in plant.obstacles:
        ax.add_patch(plt.Rectangle((ox0, oy0), ox1 - ox0, oy1 - oy0, color="#999999", zorder=1))
    for st in plant.stations.values():
        for (a, b) in st.tape_lines():
            ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=2, zorder=1)
        ap = st.approach
        ax.plot(ap.x, ap.y, marker="o", color="grey", ms=5, zorder=2)
        ax.annotate(st.name, (ap.x, ap.y), fontsize=8, xytext=(4, 4), textcoords="offset points")
    trajs = hist.trajectories if hist is not None and hist.trajectories else res.series.get("trajectories", {})
    for name, pts in sorted(trajs.items()):
        if not pts:
            continue
        st = style.get(name, {"color": "black", "ls": "-", "marker": "o"})
        xs, ys = [p[1] for p in pts], [p[2] for p in pts]
        ax.plot(xs, ys, lw=0.9, color=st["color"], label=name, zorder=3)
        ax.plot(xs[0], ys[0], marker="s", ms=7, color=st["color"], mec="black", zorder=4)
        ax.plot(xs[-1], ys[-1], marker="X", ms=8, color=st["color"], mec="black", zorder=4)
    for c in (hist.collisions if hist else []):
        if c["x"] is not None:
            ax.plot(c["x"], c["y"], marker="*", ms=18, color="red", mec="black", zorder=5)
    marks = [plt.Line2D([], [], color="black", lw=2, label="dock tape"),
             plt.Line2D([], [], color="grey", marker="o", ls="", label="station approach pose"),
             plt.Line2D([], [], color="grey", marker="s", mec="black", ls="", ms=7, label="start of an AGV"),
             plt.Line2D([], [], color="grey", marker="X", mec="black", ls="", ms=8, label="end of an AGV")]
    if plant.obstacles:
        marks.append(plt.Rectangle((0, 0), 1, 1, color="#999999", label="obstacle"))
    if hist and hist.collisions:
        marks.append(plt.Line2D([], [], color="red", marker="*", mec="black", ls="", ms=14, label="collision"))
    ax.set_aspect("equal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("AGV paths (ground truth) over the plant", fontsize=10)
    agv_lines = ax.get_legend_handles_labels()[0]
    ax.legend(handles=agv_lines + marks, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)


def _handover_rows(res, hist) -> list[dict]:
    rows = hist.handovers if hist is not None and hist.handovers else res.handovers
    out = []
    for h in rows:
        pos = h.get("pos_mm") if h.get("pos_mm") is not None else h.get("est_pos_mm")
        head = h.get("head_deg") if h.get("head_deg") is not None else h.get("est_head_deg")
        out.append({**h, "pos": pos, "head": head})
    return out


def _draw_handovers(a1, a2, res, hist, style) -> None:
    rows = _handover_rows(res, hist)
    for agv in sorted({h["agv"] for h in rows}):
        st = style.get(agv, {"color": "black", "marker": "o"})
        mine = [h for h in rows if h["agv"] == agv]
        a1.scatter([h["t"] for h in mine], [h["pos"] for h in mine], s=22, color=st["color"], marker=st["marker"], label=agv)
        a2.scatter([h["t"] for h in mine], [h["head"] for h in mine], s=22, color=st["color"], marker=st["marker"], label=agv)
    a1.axhline(TOLERANCE_MM, color="red", ls="--", lw=1, label=f"tolerance {TOLERANCE_MM:g} mm")
    a2.axhline(TOLERANCE_DEG, color="red", ls="--", lw=1, label=f"tolerance {TOLERANCE_DEG:g}°")
    worst_p = max([h["pos"] for h in rows if h["pos"] is not None] + [TOLERANCE_MM])
    worst_h = max([h["head"] for h in rows if h["head"] is not None] + [TOLERANCE_DEG])
    a1.set_ylim(0, 1.25 * worst_p)
    a2.set_ylim(0, 1.25 * worst_h)
    a1.set_ylabel("position error [mm]")
    a2.set_ylabel("heading error [°]")
    a1.set_title(f"Position error at hand-over (2015 system: up to {ERROR_2015_MM:g} mm)", fontsize=10)
    a2.set_title(f"Heading error at hand-over (2015 system: up to {ERROR_2015_DEG:g}°)", fontsize=10)
    for a in (a1, a2):
        a.set_xlabel("plant time [s]")
        a.legend(fontsize=7, ncol=2)
        _interruption_marks(a, hist)


def _draw_battery(axes, res, plant, hist, style) -> None:
    """One small panel per AGV on shared axes: curves of AGVs that drain alike would
    otherwise lie on top of each other."""
    curves = hist.battery if hist is not None and hist.battery else res.series.get("battery", {})
    off = 0.0 if hist is not None and hist.battery else res.series.get("t_offset", 0.0)
    names = sorted(curves)
    for ax, name in zip(axes, names):
        pts = curves[name]
        st = style.get(name, {"color": "black"})
        if pts:
            ax.plot([p[0] + off for p in pts], [p[1] for p in pts], color=st["color"], lw=1.5)
        ax.axhline(plant.exchange_below_pct, color="red", ls="--", lw=1)
        for e in res.exchanges:
            if name in (e.get("low"), e.get("spare")):
                ax.axvline(e["start"] + res.series.get("t_offset", 0.0), color="grey", ls=":", lw=1.2)
        _interruption_marks(ax, hist)
        ax.set_ylabel(f"{name}\n[%]", fontsize=8)
        ax.set_ylim(0, 105)
        ax.tick_params(labelsize=7)
    for ax in axes[len(names):]:
        ax.axis("off")
    if names:
        axes[0].set_title("Battery charge (telemetry) per AGV", fontsize=10)
        marks = [plt.Line2D([], [], color="red", ls="--", lw=1, label=f"exchange below {plant.exchange_below_pct:g} %")]
        if any(name in (e.get("low"), e.get("spare")) for e in res.exchanges for name in names):
            marks.append(plt.Line2D([], [], color="grey", ls=":", lw=1.2, label="a battery exchange"))
        axes[0].legend(handles=marks, fontsize=7, loc="lower left", ncol=2)
        axes[len(names) - 1].set_xlabel("plant time [s]")


def _save(fig, path: Path, dpi: int = 110) -> None:
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)


def _gantt_roles(res, hist) -> set[str]:
    return {t["agv"] for t in res.series.get("planned", []) if t.get("agv")} | {t["role"] for t in _actual_tasks(res, hist)}


def gantt_figure(res, hist):
    """The planned vs actual Gantt on its own figure, as tall as its roles need."""
    fig, ax = plt.subplots(figsize=(12, 1.6 + 0.8 * max(1, len(_gantt_roles(res, hist)))))
    _draw_gantt(ax, res, hist)
    return fig


def _figures(res, plant, out: Path, hist) -> None:
    style = _agv_style(list((hist.trajectories if hist else {}) or res.series.get("trajectories", {}))
                       + [h["agv"] for h in _handover_rows(res, hist)])
    _save(gantt_figure(res, hist), out / "gantt.png")
    fig, ax = plt.subplots(figsize=(7.5, 8.5))
    _draw_trajectories(ax, res, plant, hist, style)
    _save(fig, out / "trajectories.png")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
    _draw_handovers(a1, a2, res, hist, style)
    _save(fig, out / "handovers.png")
    n = max(1, len((hist.battery if hist and hist.battery else None) or res.series.get("battery", {})))
    fig, axes = plt.subplots(n, 1, figsize=(8, 0.9 + 1.1 * n), sharex=True, squeeze=False)
    _draw_battery(list(axes[:, 0]), res, plant, hist, style)
    _save(fig, out / "battery.png")
    if res.time_budget:
        fig, ax = plt.subplots(figsize=(10, 1.6 + 0.45 * len(res.time_budget.get("agvs", {}))))
        draw_budget(ax, res.time_budget, res.limit_s)
        _save(fig, out / "budget.png")
    _overview(out, res, plant, hist, style, len(_gantt_roles(res, hist)), n)


def _headline(res) -> str:
    done = (f"makespan {res.makespan_s:.0f} s (planned {res.planned_makespan_s:.0f} s)" if res.completed
            else f"ran {res.makespan_s:.0f} s of plant time (planned makespan {res.planned_makespan_s:.0f} s)")
    return (f"pipeless run {res.recipe}  [{res.strategy}, seed {res.seed}]: {res.status}\n"
            f"pieces {res.pieces_done}/{res.pieces_total} · {done} · min separation {_min_sep(res)} · "
            f"collisions {res.collisions} · worst hand-over {res.worst_pos_mm:.1f} mm / "
            f"{res.worst_heading_deg:.2f}° · {res.realtime_factor:.1f}× real time")


def _overview(out: Path, res, plant, hist, style, n_roles: int, n_bat: int) -> None:
    """Every figure on one sheet, drawn at full size (not pasted screenshots)."""
    fig = plt.figure(figsize=(20, 13))
    outer = fig.add_gridspec(2, 2, width_ratios=[2.2, 1.0], height_ratios=[1.0, 1.25], wspace=0.25, hspace=0.3)
    _draw_gantt(fig.add_subplot(outer[0, 0]), res, hist)
    _draw_trajectories(fig.add_subplot(outer[:, 1]), res, plant, hist, style)
    lower = outer[1, 0].subgridspec(1, 2, wspace=0.3)
    left = lower[0, 0].subgridspec(2, 1, hspace=0.6)
    _draw_handovers(fig.add_subplot(left[0, 0]), fig.add_subplot(left[1, 0]), res, hist, style)
    bat = lower[0, 1].subgridspec(max(1, n_bat), 1, hspace=0.15)
    axes = [fig.add_subplot(bat[i, 0]) for i in range(max(1, n_bat))]
    for a in axes[1:]:
        a.sharex(axes[0])
    _draw_battery(axes, res, plant, hist, style)
    fig.suptitle(_headline(res), fontsize=14)
    _save(fig, out / "overview.png", dpi=80)


def _collision_words(hist) -> str:
    return ", ".join(f"{' and '.join(c['agvs'])} at {c['t']:.0f} s" for c in hist.collisions)


def _min_sep(res) -> str:
    if res.min_sep_mm is None or (isinstance(res.min_sep_mm, float) and math.isinf(res.min_sep_mm)):
        return "—"
    return f"{res.min_sep_mm:.0f} mm"


def _limit_words(res) -> str:
    """The run's physical limit (planning/limit.py) and how far the makespan is from it."""
    if getattr(res, "limit_s", None) is None:
        return "— (computed for fresh runs that were not interrupted)"
    what = "proven optimum" if res.limit.get("kind") == "optimum" else "CP-SAT's bound"
    ratio = f"; makespan {res.limit_ratio:.2f}× the limit" if res.limit_ratio is not None else ""
    return (f"{res.limit_s:.1f} s ({what} of the recipe with every transit at the fastest physical drive, "
            f"hand-overs {res.limit.get('clear_s', 0):g} s, docking {res.limit.get('dock_s', 0):g} s, "
            f"undocking {res.limit.get('undock_s', res.limit.get('dock_s', 0)):g} s){ratio}")


def _row(k, v) -> str:
    return f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"


# Link statistics: (key, column heading with its unit, scale to that unit).
LINK_COLUMNS = [("frames_in", "frames in", 1), ("frames_out", "frames out", 1), ("crc_errors", "CRC errors", 1),
                ("retries", "retries", 1), ("ack_timeouts", "ack timeouts", 1), ("nacks", "NACKs", 1),
                ("failures", "failed commands", 1), ("rtt_mean", "RTT mean [ms]", 1000.0),
                ("rtt_max", "RTT max [ms]", 1000.0), ("bytes_in_per_s", "in [B/s]", 1),
                ("bytes_out_per_s", "out [B/s]", 1)]


def _fixed(v, decimals: int) -> str:
    """A table figure with the column's one number of decimals ('—' when undefined)."""
    return "—" if not isinstance(v, (int, float)) or v != v else f"{v:.{decimals}f}"


def _vision_words(v: dict) -> str:
    """The camera loop's figures in words, rounded for people ('—' without a camera)."""
    if not v:
        return "—"
    parts = [f"{v.get('frames', 0)} frames, {v.get('dropped', 0)} dropped, {v.get('detections', 0)} tag detections"]
    if v.get("localize_ms_mean") is not None:
        parts.append(f"localizing {v['localize_ms_mean']:.1f} ms per frame (mean)")
    if v.get("latency_s") is not None:
        parts.append(f"frame latency {1000 * v['latency_s']:.0f} ms")
    return "; ".join(parts)


def _cell(v, scale: float) -> str:
    if isinstance(v, (int, float)) and not isinstance(v, bool) and scale != 1:
        v = v * scale
    if isinstance(v, float):
        v = f"{v:.1f}" if abs(v) >= 10 or scale != 1 else f"{v:.3g}"
    return html.escape("—" if v is None else str(v))


def write_report(res, plant, out_dir: Path) -> Path:
    from .history import read_history

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hist = read_history(res.journal) if res.journal else None
    _figures(res, plant, out, hist)
    sep = _min_sep(res) + (f" ({', '.join(res.min_sep_pair)})" if res.min_sep_pair and _min_sep(res) != "—" else "")
    rows = _handover_rows(res, hist)
    within = sum(1 for h in rows if h.get("within"))
    parts = ""
    if hist is not None and hist.resumes:
        parts = (f"; interrupted and resumed at {', '.join(f'{t:.0f} s' for t in hist.resumes)} of plant time "
                 "(figures and tables cover every part)")
    summary = [
        ("status", f"{res.status}: {res.message}{parts}"), ("recipe", res.recipe), ("plant", res.plant),
        ("strategy", res.strategy), ("seed of the simulated plant", res.seed),
        ("pieces", f"{res.pieces_done}/{res.pieces_total}"), ("layers", f"{res.layers_done}/{res.layers_total}"),
        ("makespan" if res.completed else "plant time run",
         f"{res.makespan_s:.1f} s (planned makespan {res.planned_makespan_s:.1f} s)"),
        ("physical limit", _limit_words(res)),
        ("minimum separation", sep),
        ("collisions", f"{res.collisions}" + (f" ({_collision_words(hist)}; red marks in the figures)"
                                              if hist and hist.collisions else "")),
        ("dock hand-overs", f"{len(rows)}, {within} within {TOLERANCE_MM:g} mm / {TOLERANCE_DEG:g}°; "
                            f"worst {res.worst_pos_mm:.1f} mm / {res.worst_heading_deg:.2f}°"),
        ("pose estimate vs truth (mean)", ", ".join(f"{k} {v:.1f} mm" for k, v in res.pose_error_mm.items()) or "—"),
        ("battery exchanges", ", ".join(f"{e['low']}→{e['spare']} for {e['role']}" for e in res.exchanges) or "none"),
        ("faults applied", res.faults_applied() or "none"),
        ("vision", _vision_words(res.vision)),
        ("speed", f"{res.realtime_factor:.1f}× real time (wall {res.wall_s:.1f} s incl. planning)"),
        ("journal", res.journal),
    ]
    link_rows = "".join(
        "<tr><th>" + html.escape(n) + "</th>" + "".join(f"<td>{_cell(st.get(k), sc)}</td>" for k, _h, sc in LINK_COLUMNS)
        + "</tr>" for n, st in sorted(res.link.items()))
    link_head = "".join(f"<th>{html.escape(h)}</th>" for _k, h, _s in LINK_COLUMNS)
    ho_rows = "".join(
        f"<tr><td>{h['t']:.1f}</td><td>{html.escape(str(h.get('role')))}</td><td>{html.escape(str(h['agv']))}</td>"
        f"<td>{html.escape(str(h['station']))}</td><td>{_fixed(h.get('pos_mm'), 1)}</td><td>{_fixed(h.get('head_deg'), 2)}</td>"
        f"<td>{_fixed(h.get('est_pos_mm'), 1)}</td><td>{_fixed(h.get('est_head_deg'), 2)}</td>"
        f"<td>{'yes' if h.get('within') else '<b>NO</b>'}</td></tr>"
        for h in rows)
    budget = ("" if not res.time_budget else
              '<h2>Where the time went</h2><img src="budget.png"><p>Per AGV and along the critical path '
              "(the chain of work the makespan waited for, traced back from the end): driving, docking and "
              "undocking, station operations, waiting for a station, for another AGV (the dependency graph), "
              "for hardening, for a battery exchange, and idle.</p>" + budget_table(res.time_budget))
    # The links are counted by the process that ran; a resumed run's count starts at its resume.
    link_span = f" since it was resumed at {hist.resumes[-1]:.0f} s" if hist is not None and hist.resumes else ""
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>pipeless run report</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1300px}} table{{border-collapse:collapse;margin:1em 0}}
th,td{{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left}} img{{max-width:100%}}
td{{font-variant-numeric:tabular-nums}}</style></head>
<body><h1>pipeless run: {html.escape(res.recipe)}</h1>
<table>{''.join(_row(k, v) for k, v in summary)}</table>
<p><a href="overview.png">overview.png</a>: every figure on one sheet.</p>
<h2>Planned vs actual</h2><img src="gantt.png">
<h2>Paths</h2><img src="trajectories.png">
<h2>Hand-overs to firmware docking</h2><img src="handovers.png">
<p>Errors are the ground truth of the simulated plant (on hardware: the estimate). Tolerance
{TOLERANCE_MM:g} mm / {TOLERANCE_DEG:g}°.</p>
<table><tr><th>plant time [s]</th><th>role</th><th>AGV</th><th>station</th><th>position error [mm]</th>
<th>heading error [°]</th><th>estimated position error [mm]</th><th>estimated heading error [°]</th>
<th>within tolerance</th></tr>{ho_rows}</table>
{budget}<h2>Battery</h2><img src="battery.png">
<h2>Link statistics</h2><p>Per AGV over the run{link_span}: protocol frames,
errors and retries, round-trip time of acknowledged commands, and radio bytes per second.</p>
<table><tr><th>AGV</th>{link_head}</tr>{link_rows}</table>
</body></html>"""
    index = out / "index.html"
    index.write_text(page, encoding="utf-8")
    return index
