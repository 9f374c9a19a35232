"""Live terminal view of a run (rich): each vehicle's state, next target and ETA, targets left, re-plans."""
from __future__ import annotations

import math
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from ..adapters.link.commands import mode_name


def render(sup: Any) -> Group:
    """One frame from the supervisor's current state."""
    table = Table(title=f"{sup.scenario.name}  t = {sup.t:7.1f} s", title_justify="left")
    for col in ("vehicle", "link", "mode", "armed", "east m", "north m", "alt m", "next target", "ETA s"):
        table.add_column(col, justify="right" if col.endswith(("m", "s")) else "left")
    done = sup._done()   # (caught, or passed and being confirmed: the vehicle has gone on)
    for f in sup.fly.values():
        v = sup.gs.vehicles.get(f.sysid)
        ahead = [x for x in (f.route.visits if f.route else ()) if x.target not in done]
        nxt = ahead[0] if ahead else None
        state = "lost" if f.lost else ("home" if f.home_time is not None else "ok")
        if v is None:
            table.add_row(f.id, "waiting", "-", "-", "-", "-", "-", "-", "-")
            continue
        fmt = (lambda x: "-" if x is None else f"{x:.1f}")
        table.add_row(f.id, state, mode_name(v), "yes" if v.armed else "no", fmt(v.east_m), fmt(v.north_m),
                      fmt(v.relative_alt_m), nxt.target if nxt else "home",
                      fmt(nxt.time_s - sup.t) if nxt else "-")
    left = sup._remaining_targets()
    caught = ", ".join(f"{t} by {v} at {tt:.1f}s (P {sup.out.probability[t]:.2f})" if t in sup.out.probability
                       else f"{t} by {v} at {tt:.1f}s" for t, (v, tt) in sup.out.caught.items()) or "none yet"
    passed = ", ".join(f"{t} (passed by {v} at {tt:.1f}s)" for t, (v, tt) in sup.passed.items())
    last = sup.out.replans[-1] if sup.out.replans else None
    lines = [Text(f"targets left: {len(left)} ({', '.join(left) or '-'})   caught: {caught}"
                  + (f"   confirming: {passed}" if passed else "")),
             Text(f"re-plans: {len(sup.out.replans)}" + (f"   last at {last['t']:.1f} s: {'; '.join(last['reasons'])}"
                                                        if last else ""))]
    if sup.plan is not None and math.isfinite(sup.plan.value):
        lines.append(Text(f"plan: {sup.plan.objective} {sup.plan.value:.1f} s ({sup.plan.status})"))
    return Group(table, *lines)


class LiveView:
    """A rich Live display on stderr, refreshed on every supervisor tick."""

    def __init__(self, console: Console | None = None) -> None:
        self.console = console or Console(stderr=True)
        self.live: Live | None = None

    def __call__(self, sup: Any) -> None:
        if self.live is None:
            self.live = Live(render(sup), console=self.console, refresh_per_second=4, transient=False)
            self.live.start()
        else:
            self.live.update(render(sup))

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()
            self.live = None
