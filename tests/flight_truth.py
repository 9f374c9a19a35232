"""The closed-loop SITL tests' truth: where the vehicles (their own telemetry) and the targets
(the emitters' true positions) were at each tick, and how close a vehicle really came to a target
around the time the loop claimed a catch. Independent of the product's catch test."""
from __future__ import annotations

import math
from typing import Sequence

Row = tuple[float, dict, dict]   # (mission t_s, {target: (e, n)}, {vehicle: (e, n)})


def min_distance(a0, a1, b0, b1, steps: int = 200) -> float:
    """Least distance between two points moving linearly from a0 to a1 and b0 to b1 (sampled finely)."""
    return min(math.dist((a0[0] + (a1[0] - a0[0]) * s, a0[1] + (a1[1] - a0[1]) * s),
                         (b0[0] + (b1[0] - b0[0]) * s, b0[1] + (b1[1] - b0[1]) * s))
               for s in (i / steps for i in range(steps + 1)))


def true_approach(truth: Sequence[Row], vehicle: str, target: str, t_s: float, window_s: float = 1.0,
                  max_gap_s: float = 1.0) -> float:
    """How close the vehicle came to the target between the truth rows within `window_s` of `t_s`,
    each pair of rows no more than `max_gap_s` apart swept linearly (as the loop sweeps its fixes);
    inf when no row of that window saw the vehicle. A catch is claimed for a sweep of fixes, or at
    the fix nearest a confirming report, not at a tick, so one sample is not the truth of it."""
    rows = [r for r in truth if abs(r[0] - t_s) <= window_s and vehicle in r[2] and target in r[1]]
    best = min((math.dist(r[2][vehicle], r[1][target]) for r in rows), default=math.inf)
    for (t0, tp0, vp0), (t1, tp1, vp1) in zip(rows, rows[1:]):
        if t1 - t0 <= max_gap_s:
            best = min(best, min_distance(vp0[vehicle], vp1[vehicle], tp0[target], tp1[target]))
    return best
