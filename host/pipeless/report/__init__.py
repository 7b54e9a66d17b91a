"""Run reports: one HTML page with PNG figures (matplotlib, Agg backend).

    write_report(result, plant, out_dir) -> path of index.html

Figures: planned vs actual Gantt of the station tasks, ground-truth trajectories over the
plant floor, pose error at every dock hand-over, battery curves; the page adds the summary
and the link statistics per AGV.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
STATION_TASKS = ("pickup", "fill", "mix", "store", "exchange")


def _gantt(res, path: Path) -> None:
    series = res.series
    off = series.get("t_offset", 0.0)
    planned = [t for t in series.get("planned", []) if t["kind"] in STATION_TASKS and t["agv"]]
    actual = [t for t in series.get("tasks", []) if t["end"] is not None]
    roles = sorted({t["agv"] for t in planned} | {t["role"] for t in actual})
    fig, ax = plt.subplots(figsize=(12, 1.0 + 0.8 * max(1, len(roles))))
    kinds = {k: COLOURS[i % len(COLOURS)] for i, k in enumerate(STATION_TASKS)}
    for i, role in enumerate(roles):
        for t in planned:
            if t["agv"] == role:
                ax.barh(i + 0.2, t["end"] - t["start"], left=t["start"] + off, height=0.35,
                        color=kinds[t["kind"]], alpha=0.35, edgecolor="none")
        for t in actual:
            if t["role"] == role:
                ax.barh(i - 0.2, t["end"] - t["start"], left=t["start"] + off, height=0.35,
                        color=kinds[t["op"]], edgecolor="black", linewidth=0.3)
    ax.set_yticks(range(len(roles)), [f"{r}\n(plan ▲ / actual ▼)" for r in roles], fontsize=8)
    ax.set_xlabel("plant time [s]")
    ax.set_title("Station tasks: planned (light, upper) vs actual (solid, lower)")
    for k, c in kinds.items():
        ax.barh(-5, 0, color=c, label=k)
    ax.set_ylim(-0.7, len(roles) - 0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _trajectories(res, plant, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 8.5))
    x0, x1, y0, y1 = plant.floor
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=True, color="#f4f1ea", zorder=0))
    for st in plant.stations.values():
        for (a, b) in st.tape_lines():
            ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=2, zorder=1)
        ap = st.approach
        ax.plot(ap.x, ap.y, marker="o", color="grey", ms=4, zorder=2)
        ax.annotate(st.name, (ap.x, ap.y), fontsize=8, xytext=(4, 4), textcoords="offset points")
    for i, (name, pts) in enumerate(sorted(res.series.get("trajectories", {}).items())):
        if not pts:
            continue
        xs = [p[1] for p in pts]
        ys = [p[2] for p in pts]
        ax.plot(xs, ys, lw=0.8, color=COLOURS[i % len(COLOURS)], label=name, zorder=3)
        ax.plot(xs[0], ys[0], marker="s", color=COLOURS[i % len(COLOURS)], zorder=4)
    ax.set_aspect("equal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("AGV trajectories (ground truth) over the plant")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _handovers(res, path: Path) -> None:
    hos = res.handovers
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.6))
    ts = [h["t"] for h in hos]
    pos = [h["pos_mm"] if h["pos_mm"] is not None else h["est_pos_mm"] for h in hos]
    head = [h["head_deg"] if h["head_deg"] is not None else h["est_head_deg"] for h in hos]
    a1.scatter(ts, pos, s=14)
    a1.axhline(10, color="red", ls="--", lw=1, label="10 mm")
    a1.axhline(70, color="grey", ls=":", lw=1, label="2015: 70 mm")
    a1.set_ylabel("position error [mm]")
    a2.scatter(ts, head, s=14, color="tab:orange")
    a2.axhline(1, color="red", ls="--", lw=1, label="1°")
    a2.axhline(2, color="grey", ls=":", lw=1, label="2015: 2°")
    a2.set_ylabel("heading error [°]")
    for a in (a1, a2):
        a.set_xlabel("plant time [s]")
        a.legend(fontsize=7)
        a.set_ylim(bottom=0)
    fig.suptitle("Pose error (ground truth) at every hand-over to firmware docking")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _battery(res, plant, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 3.4))
    off = res.series.get("t_offset", 0.0)
    for i, (name, pts) in enumerate(sorted(res.series.get("battery", {}).items())):
        if pts:
            ax.plot([p[0] + off for p in pts], [p[1] for p in pts], label=name, color=COLOURS[i % len(COLOURS)])
    ax.axhline(plant.exchange_below_pct, color="red", ls="--", lw=1, label="exchange threshold")
    for e in res.exchanges:
        ax.axvline(e["start"] + off, color="grey", ls=":", lw=1)
    ax.set_xlabel("plant time [s]")
    ax.set_ylabel("battery (telemetry) [%]")
    ax.legend(fontsize=7)
    ax.set_title("Battery state of charge")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _overview(out: Path, res) -> None:
    """All figures on one sheet with the headline numbers (a picture of the report)."""
    import matplotlib.image as mpimg

    fig = plt.figure(figsize=(16, 12))
    grid = fig.add_gridspec(2, 3, width_ratios=[1.3, 1.3, 1.0])
    spots = [("gantt.png", grid[0, 0:2]), ("trajectories.png", grid[:, 2]),
             ("handovers.png", grid[1, 0]), ("battery.png", grid[1, 1])]
    for name, spot in spots:
        ax = fig.add_subplot(spot)
        ax.imshow(mpimg.imread(out / name))
        ax.axis("off")
    fig.suptitle(f"pipeless run {res.recipe} [{res.strategy}, seed {res.seed}]: {res.status}; "
                 f"pieces {res.pieces_done}/{res.pieces_total}; makespan {res.makespan_s:.0f} s; "
                 f"min sep {res.min_sep_mm:.0f} mm; collisions {res.collisions}; worst hand-over "
                 f"{res.worst_pos_mm:.1f} mm / {res.worst_heading_deg:.2f}°; {res.realtime_factor:.1f}× real time",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "overview.png", dpi=80)
    plt.close(fig)


def _row(k, v) -> str:
    return f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"


def write_report(res, plant, out_dir: Path) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _gantt(res, out / "gantt.png")
    _trajectories(res, plant, out / "trajectories.png")
    _handovers(res, out / "handovers.png")
    _battery(res, plant, out / "battery.png")
    _overview(out, res)
    sep = "–" if res.min_sep_mm is None or (isinstance(res.min_sep_mm, float) and math.isinf(res.min_sep_mm)) \
        else f"{res.min_sep_mm:.0f} mm ({', '.join(res.min_sep_pair or [])})"
    summary = [
        ("status", f"{res.status}: {res.message}"), ("recipe", res.recipe), ("plant", res.plant),
        ("strategy", res.strategy), ("seed", res.seed),
        ("pieces", f"{res.pieces_done}/{res.pieces_total}"), ("layers", f"{res.layers_done}/{res.layers_total}"),
        ("makespan", f"{res.makespan_s:.1f} s (planned {res.planned_makespan_s:.1f} s)"),
        ("minimum separation", sep), ("collisions", res.collisions),
        ("dock hand-overs", f"{len(res.handovers)}, {res.handovers_within} within 10 mm / 1°; "
                            f"worst {res.worst_pos_mm:.1f} mm / {res.worst_heading_deg:.2f}°"),
        ("pose estimate vs truth (mean)", ", ".join(f"{k} {v:.1f} mm" for k, v in res.pose_error_mm.items())),
        ("battery exchanges", ", ".join(f"{e['low']}→{e['spare']} for {e['role']}" for e in res.exchanges) or "none"),
        ("faults", ", ".join(f"{k}={v}" for k, v in res.faults.items() if v) or "none"),
        ("vision", ", ".join(f"{k} {v}" for k, v in res.vision.items())),
        ("speed", f"{res.realtime_factor:.1f}× real time (wall {res.wall_s:.1f} s incl. planning)"),
        ("journal", res.journal),
    ]
    link_keys = ["frames_in", "frames_out", "crc_errors", "retries", "ack_timeouts", "nacks", "failures",
                 "rtt_mean", "rtt_max", "bytes_in_per_s", "bytes_out_per_s"]
    link_rows = "".join(
        "<tr><th>" + html.escape(n) + "</th>" + "".join(
            f"<td>{html.escape(str(round(st.get(k), 4) if isinstance(st.get(k), float) else st.get(k)))}</td>"
            for k in link_keys) + "</tr>"
        for n, st in sorted(res.link.items()))
    ho_rows = "".join(
        f"<tr><td>{h['t']}</td><td>{html.escape(h['role'])}</td><td>{html.escape(h['agv'])}</td>"
        f"<td>{html.escape(h['station'])}</td><td>{h['pos_mm']}</td><td>{h['head_deg']}</td>"
        f"<td>{h['est_pos_mm']}</td><td>{h['est_head_deg']}</td><td>{'yes' if h['within'] else 'NO'}</td></tr>"
        for h in res.handovers)
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>pipeless run report</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1200px}} table{{border-collapse:collapse;margin:1em 0}}
th,td{{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left}} img{{max-width:100%}}</style></head>
<body><h1>pipeless run: {html.escape(res.recipe)}</h1>
<table>{''.join(_row(k, v) for k, v in summary)}</table>
<p><a href="overview.png">overview.png</a>: all figures on one sheet.</p>
<h2>Planned vs actual</h2><img src="gantt.png">
<h2>Trajectories</h2><img src="trajectories.png">
<h2>Hand-overs to firmware docking</h2><img src="handovers.png">
<table><tr><th>t [s]</th><th>role</th><th>AGV</th><th>station</th><th>error [mm]</th><th>heading [°]</th>
<th>estimate [mm]</th><th>estimate [°]</th><th>within</th></tr>{ho_rows}</table>
<h2>Battery</h2><img src="battery.png">
<h2>Link statistics</h2><table><tr><th>AGV</th>{''.join(f'<th>{k}</th>' for k in link_keys)}</tr>{link_rows}</table>
</body></html>"""
    index = out / "index.html"
    index.write_text(page, encoding="utf-8")
    return index
