"""Human-readable tables of plans (and, later, of runs), drawn with rich."""
from __future__ import annotations

from rich.console import Console
from rich.table import Table

from ..core.plan import Plan


def plan_table(plan: Plan, console: Console | None = None) -> None:
    """Print each vehicle's route with catch times, then the value and what is proven."""
    console = console or Console()
    title = f"{plan.scenario}: {plan.objective} = {plan.value:.3f} s ({plan.status}, {plan.method}"
    if "auto" in plan.extra:
        title += " chosen by auto"
    title += f", {plan.solve_seconds:.3f} s)"
    table = Table(title=title, title_justify="left")
    table.add_column("vehicle")
    table.add_column("route")
    table.add_column("catches (target @ time s, east/north m)")
    table.add_column("home at s", justify="right")
    for r in plan.routes:
        route = " - ".join(["O", *[v.target for v in r.visits], "O"])
        catches = "\n".join(f"{v.target} @ {v.time_s:.3f}  ({v.position[0]:.2f}, {v.position[1]:.2f})"
                            for v in r.visits) or "-"
        table.add_row(r.vehicle, route, catches, f"{r.return_time_s:.3f}")
    console.print(table)
    bound = f"lower bound {plan.lower_bound:.6f}"
    if plan.status != "optimal":
        bound += f" (gap {plan.gap * 100:.4f}%)"
    if "model_value" in plan.extra:
        bound += f"; model's own value {plan.extra['model_value']:.6f}"
    console.print(bound)
