"""What happened in a run, from its journal: the summary, its tables, and a picture.

`summary_from_journal` takes the supervisor's `summary` event when there is one, and
otherwise rebuilds the same document from the other events, so that a killed run still
reports what it got done (then `complete` is False).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from rich.console import Console
from rich.table import Table

from ..core.outcome import expected_false

Record = dict[str, Any]


def _events(records: Iterable[Record], kind: str) -> list[Record]:
    return [r for r in records if r.get("event") == kind]


def _plan_makespan(plan: Record) -> float | None:
    """The latest time on any route of a plan event (its value when it has no paths)."""
    ends = [p[-1][2] for p in (r.get("path") or [] for r in plan.get("routes") or []) if p]
    return max(ends) if ends else plan.get("value")


def summary_from_journal(records: list[Record]) -> dict[str, Any]:
    """The run summary: the last `summary` event's fields, or one rebuilt from the events."""
    start = next(iter(_events(records, "start")), {})
    done = _events(records, "summary")
    if done:
        out = {k: v for k, v in done[-1].items() if k != "event"}
        out.setdefault("scenario", start.get("scenario"))
        out.setdefault("complete", True)
        return out
    vehicle_ids = [v["id"] for v in start.get("vehicles") or []]
    target_ids = list(start.get("targets") or [])
    for r in records:          # ids only seen in events still count
        if r.get("vehicle") is not None and r["vehicle"] not in vehicle_ids:
            vehicle_ids.append(r["vehicle"])
        if r.get("event") in ("report", "estimate", "catch", "miss", "target_timeout") and r.get("target") not in (
                None, *target_ids):
            target_ids.append(r["target"])
    caught: dict[str, Record] = {}
    for c in _events(records, "catch"):
        caught.setdefault(c["target"], c)
    probability = {t: c["probability"] for t, c in caught.items() if c.get("probability") is not None}
    for c in _events(records, "catch_confirmed"):   # (a report's confirmation of a catch on prediction)
        if c["target"] in caught and c.get("probability") is not None:
            probability[c["target"]] = c["probability"]
    home = {h["vehicle"]: h["t"] for h in _events(records, "home")}
    lost: set[str] = set()   # lost at the end: a link_lost not followed by a link_back
    for x in (r for r in records if r.get("event") in ("link_lost", "link_back")):
        (lost.add if x["event"] == "link_lost" else lost.discard)(x["vehicle"])
    plans = _events(records, "plan")
    return {
        "scenario": start.get("scenario"),
        "targets": [{"id": t, "caught_by": caught[t]["vehicle"] if t in caught else None,
                     "time": caught[t]["t"] if t in caught else None,
                     **({"probability": probability[t]} if t in probability else {})} for t in target_ids],
        # (None when a catch says no probability: a journal written before catches carried one)
        "expected_false_catches": expected_false(probability.values()) if probability.keys() >= caught.keys() else None,
        "vehicles": [{"id": v, "home_time": home.get(v), "lost": v in lost} for v in vehicle_ids],
        "replans": [{"t": r["t"], "reasons": list(r.get("reasons") or [])} for r in _events(records, "replan")],
        "makespan_planned": _plan_makespan(plans[-1]) if plans else None,
        "makespan_realised": max(home.values()) if home else None,
        "journal": None,
        "complete": False,
    }


def _s(value: Any, fmt: str = "{:.2f}") -> str:
    return "-" if value is None else fmt.format(value) if isinstance(value, (int, float)) else str(value)


def print_summary(summary: dict[str, Any], console: Console | None = None) -> None:
    """Tables: targets (caught by, when), vehicles (home time, lost), re-plans; then the makespans."""
    console = console or Console()
    name = summary.get("scenario") or "run"
    note = "" if summary.get("complete", True) else " (rebuilt from events: the run did not finish)"
    title = f"{name}: targets{note}"
    targets = Table(title=title, title_justify="left", min_width=len(title))   # (a title wider than its table wraps)
    for col, just in (("target", "left"), ("caught by", "left"), ("time s", "right"), ("P within radius", "right")):
        targets.add_column(col, justify=just)   # type: ignore[arg-type]
    for t in summary.get("targets") or []:   # with what confirmed the catch (report, prediction), or why not
        how = t.get("evidence") or t.get("why")
        who = _s(t.get("caught_by")) if t.get("caught_by") else "not caught"
        targets.add_row(str(t["id"]), f"{who} ({how})" if how else who, _s(t.get("time")),
                        _s(t.get("probability") if t.get("caught_by") else None, "{:.3f}"))
    console.print(targets)
    if summary.get("expected_false_catches") is not None:
        doubt = summary["expected_false_catches"]
        console.print(f"expected false catches (the sum of 1 - P over the catches): {doubt:.2f}")
    vehicles = Table(title="vehicles", title_justify="left")
    for col, just in (("vehicle", "left"), ("home at s", "right"), ("link", "left"), ("at the end", "left")):
        vehicles.add_column(col, justify=just)   # type: ignore[arg-type]
    for v in summary.get("vehicles") or []:
        link = "LOST" if v.get("lost") else (f"unusable: {v['unusable']}" if v.get("unusable") else "ok")
        vehicles.add_row(str(v["id"]), _s(v.get("home_time")), link, _s(v.get("state")))
    console.print(vehicles)
    replans = summary.get("replans") or []
    if replans:
        table = Table(title=f"re-plans ({len(replans)})", title_justify="left")
        table.add_column("t s", justify="right")
        table.add_column("reasons")
        for r in replans:
            table.add_row(_s(r.get("t")), "; ".join(r.get("reasons") or []) or "-")
        console.print(table)
    else:
        console.print("no re-plans")
    if summary.get("stopped") not in (None, "done"):
        console.print(f"stopped: {_s(summary.get('stopped'))}")
    console.print(f"makespan planned {_s(summary.get('makespan_planned'), '{:.3f}')} s, "
                  f"realised {_s(summary.get('makespan_realised'), '{:.3f}')} s")


def _catch_points(records: list[Record]) -> list[tuple[str, float, float, float]]:
    """(target, t, east, north) per catch: the event's own east/north if it has them, else the
    target's latest report before it, else the catching vehicle's latest position."""
    seen: dict[tuple[str, str], tuple[float, float]] = {}
    out = []
    for r in records:
        kind = r.get("event")
        if kind in ("report", "vehicle") and r.get("east") is not None and r.get("north") is not None:
            seen[(kind, r["target"] if kind == "report" else r["vehicle"])] = (r["east"], r["north"])
        elif kind == "catch":
            where = ((r["east"], r["north"]) if r.get("east") is not None and r.get("north") is not None
                     else seen.get(("report", r["target"])) or seen.get(("vehicle", r.get("vehicle"))))
            if where is not None:
                out.append((r["target"], r["t"], *where))
    return out


def plot_run(records: list[Record], png_path: str | Path) -> None:
    """Planned routes (latest bold, earlier faint), flown and target tracks, catches, zones; saved as PNG."""
    from matplotlib import rcParams
    from matplotlib.figure import Figure

    start = next(iter(_events(records, "start")), {})
    fig = Figure(figsize=(7.5, 7.0), dpi=110)   # no pyplot: no GUI backend chosen or forced
    ax = fig.subplots()
    for o in start.get("obstacles") or []:
        xs, ys = zip(*o["polygon"])
        ax.fill(xs, ys, color="0.85", edgecolor="0.4", zorder=1)
        ax.annotate(o["id"], (sum(xs) / len(xs), sum(ys) / len(ys)), ha="center", fontsize=8, color="0.3")

    tracks: dict[str, list[tuple[float, float]]] = {}
    for r in _events(records, "report"):
        if r.get("east") is not None and r.get("north") is not None:
            tracks.setdefault(r["target"], []).append((r["east"], r["north"]))
    for i, (target, pts) in enumerate(tracks.items()):
        xs, ys = zip(*pts)
        ax.plot(xs, ys, ".", color="0.5", ms=2.5, zorder=2, label="target reports" if i == 0 else None)
        ax.annotate(target, pts[0], textcoords="offset points", xytext=(5, 5), fontsize=9, color="0.3")

    vehicle_ids = [v["id"] for v in start.get("vehicles") or []]
    for r in records:
        if r.get("vehicle") is not None and r["vehicle"] not in vehicle_ids:
            vehicle_ids.append(r["vehicle"])
    palette = rcParams["axes.prop_cycle"].by_key()["color"]
    colour = {v: palette[i % len(palette)] for i, v in enumerate(vehicle_ids)}

    plans = _events(records, "plan")
    for k, plan in enumerate(plans):
        latest = k == len(plans) - 1
        for route in plan.get("routes") or []:
            path = route.get("path") or []
            if len(path) < 2:
                continue
            ax.plot([p[0] for p in path], [p[1] for p in path], "--", color=colour.get(route["vehicle"], "k"),
                    lw=2.2 if latest else 0.9, alpha=1.0 if latest else 0.3, zorder=4 if latest else 3,
                    label=f"{route['vehicle']} plan (latest)" if latest else None)

    flown: dict[str, list[tuple[float, float]]] = {}
    for r in _events(records, "vehicle"):
        if r.get("east") is not None and r.get("north") is not None:
            flown.setdefault(r["vehicle"], []).append((r["east"], r["north"]))
    for v, pts in flown.items():
        xs, ys = zip(*pts)
        ax.plot(xs, ys, "-", color=colour[v], lw=1.6, zorder=5, label=f"{v} flown")
        ax.plot([xs[0]], [ys[0]], marker="s", color=colour[v], ms=8, zorder=6)
    for v in start.get("vehicles") or []:
        if v.get("home") is not None:
            ax.plot([v["home"][0]], [v["home"][1]], marker="*", color=colour[v["id"]], ms=13, zorder=6,
                    markeredgecolor="k", markeredgewidth=0.5)

    positions = _catch_points(records)
    catch_vehicle = {c["target"]: c.get("vehicle") for c in _events(records, "catch")}
    for i, (target, t, e, n) in enumerate(positions):
        c = colour.get(catch_vehicle.get(target), "k")
        ax.plot([e], [n], marker="X", color=c, ms=10, zorder=7, markeredgecolor="k", markeredgewidth=0.5,
                label="catch" if i == 0 else None)
        ax.annotate(f"{target} {t:.1f}s", (e, n), textcoords="offset points", xytext=(6, -12), fontsize=9, color=c)

    summary = summary_from_journal(records)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    caught = sum(1 for t in summary["targets"] if t.get("caught_by"))
    title = f"{summary.get('scenario') or 'run'}: {caught}/{len(summary['targets'])} caught"
    if summary.get("makespan_realised") is not None:
        title += f", home by {summary['makespan_realised']:.1f} s"
    ax.set_title(title + f", {len(plans)} plan{'s' if len(plans) != 1 else ''}")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path)
