"""Plan pictures with matplotlib: target tracks, vehicle routes, catch points, zones."""
from __future__ import annotations

import io

from matplotlib import rcParams
from matplotlib.figure import Figure

from ..core.plan import Plan
from ..core.scenario import Scenario


def plot_plan(scenario: Scenario, plan: Plan) -> bytes:
    """Draw the plan like the paper's Fig. 4a / Fig. 5; returns the PNG (the shell writes it)."""
    fig = Figure(figsize=(7.5, 7.0), dpi=110)   # no pyplot: no GUI backend chosen or forced
    ax = fig.subplots()
    t_end = max([plan.value if plan.objective == "makespan" else 0.0] + [r.return_time_s for r in plan.routes])
    for o in scenario.obstacles:
        xs, ys = zip(*o.polygon)
        ax.fill(xs, ys, color="0.8", edgecolor="0.4", zorder=1)
        ax.annotate(o.id, (sum(xs) / len(xs), sum(ys) / len(ys)), ha="center", fontsize=8, color="0.3")
    caught = {v.target: v.time_s for r in plan.routes for v in r.visits}
    for t in scenario.targets:
        t_stop = caught.get(t.id, t_end)
        (x0, y0), (x1, y1) = t.at(0.0), t.at(t_stop)
        ax.plot([x0, x1], [y0, y1], ls="--", color="0.45", lw=1, zorder=2)
        ax.plot([x0], [y0], marker="o", mfc="white", mec="0.3", zorder=3)
        ax.annotate(t.id, (x0, y0), textcoords="offset points", xytext=(5, 5), fontsize=9, color="0.3")
    colours = rcParams["axes.prop_cycle"].by_key()["color"]
    for i, r in enumerate(plan.routes):
        c = colours[i % len(colours)]
        xs, ys = [p[0] for p in r.path], [p[1] for p in r.path]
        ax.plot(xs, ys, "-", color=c, lw=2, label=f"{r.vehicle} (home {r.return_time_s:.2f} s)", zorder=4)
        ax.plot([xs[0]], [ys[0]], marker="s", color=c, ms=8, zorder=5)
        ax.plot([xs[-1]], [ys[-1]], marker="*", color=c, ms=12, zorder=5)
        for v in r.visits:
            ax.plot([v.position[0]], [v.position[1]], marker="X", color=c, ms=9, zorder=6)
            ax.annotate(f"{v.target} {v.time_s:.2f}s", v.position, textcoords="offset points", xytext=(6, -12),
                        fontsize=9, color=c)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{plan.scenario}: {plan.objective} {plan.value:.3f} s ({plan.status}, {plan.method})")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
