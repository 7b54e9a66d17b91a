"""The run's time budget as a chart and a table: per AGV and along the critical path, the
seconds in each activity (the budget `pipeless run --json` gives as `time_budget`)."""

from __future__ import annotations

import html

# One colour per activity: work in strong colours, waits in pale ones, idle grey.
ACTIVITY_COLOURS = {"driving": "tab:blue", "docking": "tab:cyan", "station": "tab:green",
                    "waiting_station": "#f4a582", "waiting_agv": "#d6604d", "waiting_hardening": "#fddb82",
                    "waiting_battery": "#b2abd2", "idle": "#d9d9d9"}


def _label(activity: str) -> str:
    return activity.replace("_", " ")


def _rows(budget: dict) -> list[tuple[str, dict]]:
    rows = [("critical path", budget["critical_path"])] if budget.get("critical_path") else []
    return rows + sorted(budget.get("agvs", {}).items())


def draw_budget(ax, budget: dict, limit_s: float | None = None) -> None:
    """Stacked bars, one per AGV and one for the critical path (on top)."""
    rows = _rows(budget)
    acts = budget.get("activities") or list(ACTIVITY_COLOURS)
    shown: set[str] = set()  # one legend entry per activity drawn
    for i, (_name, d) in enumerate(rows):
        left = 0.0
        for act in acts:
            v = d.get(act, 0.0)
            if v <= 0:
                continue
            ax.barh(i, v, left=left, color=ACTIVITY_COLOURS.get(act, "black"), edgecolor="white", lw=0.5,
                    label=None if act in shown else _label(act))
            shown.add(act)
            if v >= 0.06 * budget["makespan_s"]:
                ax.text(left + v / 2, i, f"{v:.0f}", ha="center", va="center", fontsize=7)
            left += v
    if limit_s:
        ax.axvline(limit_s, color="black", ls="--", lw=1.2, label=f"physical limit {limit_s:.0f} s")
    ax.set_yticks(range(len(rows)), [n for n, _d in rows])
    ax.invert_yaxis()
    ax.set_xlabel("seconds of the makespan")
    ax.set_xlim(0, budget["makespan_s"] * 1.01)
    ax.set_title(f"Where the time went: makespan {budget['makespan_s']:.0f} s")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def budget_table(budget: dict) -> str:
    """The same figures as an HTML table (seconds)."""
    acts = budget.get("activities") or list(ACTIVITY_COLOURS)
    head = "".join(f"<th>{html.escape(_label(a))} [s]</th>" for a in acts)
    body = "".join("<tr><th>" + html.escape(name) + "</th>"
                   + "".join(f"<td>{d.get(a, 0.0):.1f}</td>" for a in acts)
                   + f"<td>{sum(d.values()):.1f}</td></tr>" for name, d in _rows(budget))
    return f"<table><tr><th></th>{head}<th>total [s]</th></tr>{body}</table>"
