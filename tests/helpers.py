"""Shared test helpers: random scenarios and an independent brute-force planner."""
from __future__ import annotations

import itertools
import math
from functools import lru_cache
from typing import Any

import numpy as np

from mtsp_mav.core.scenario import Scenario, scenario_from_dict


def random_scenario_dict(rng: np.random.Generator, n: int, k: int, *, objective: str = "makespan",
                         mixed: bool = True, area: float = 200.0, speed_ratio: tuple[float, float] = (0.1, 0.6),
                         use_all: bool = False) -> dict[str, Any]:
    """Random vehicles (mixed speeds, starts, start times, homes) and constant-velocity targets."""
    vehicles = []
    for i in range(k):
        speed = float(rng.uniform(8, 15)) if mixed else 10.0
        start = [float(x) for x in rng.uniform(-area / 4, area / 4, 2)] if mixed else [0.0, 0.0]
        v: dict[str, Any] = {"id": f"v{i}", "speed": speed, "start": start}
        if mixed:
            v["start_time"] = float(rng.uniform(0, 5))
            if rng.random() < 0.5:
                v["home"] = [float(x) for x in rng.uniform(-area / 4, area / 4, 2)]
        vehicles.append(v)
    slowest = min(v["speed"] for v in vehicles)
    targets = []
    for j in range(n):
        spd = float(rng.uniform(*speed_ratio)) * slowest
        ang = float(rng.uniform(0, 2 * math.pi))
        targets.append({"id": f"t{j}", "position": [float(x) for x in rng.uniform(-area, area, 2)],
                        "velocity": [spd * math.cos(ang), spd * math.sin(ang)]})
    return {"name": "random", "objective": objective, "vehicles": vehicles, "targets": targets,
            "planner": {"use_all_vehicles": use_all}}


def random_scenario(rng: np.random.Generator, n: int, k: int, **kw: Any) -> Scenario:
    return scenario_from_dict(random_scenario_dict(rng, n, k, **kw))


def scalar_catch(p: tuple[float, float], t: float, q0: tuple[float, float], v: tuple[float, float],
                 s: float) -> float:
    """Closed-form catch written independently of mtsp_mav.core.intercept (plain quadratic formula)."""
    dx = q0[0] + v[0] * t - p[0]
    dy = q0[1] + v[1] * t - p[1]
    a = s * s - v[0] ** 2 - v[1] ** 2
    b = dx * v[0] + dy * v[1]
    c = dx * dx + dy * dy
    return t + (b + math.sqrt(b * b + a * c)) / a


def brute_force(s: Scenario) -> tuple[float, dict[str, list[str]]]:
    """Optimum by enumerating every assignment of targets to vehicles and every visiting order."""
    best_val, best_orders, _ = _enumerate(s)
    return best_val, best_orders


def brute_force_least_sum_at_makespan(s: Scenario) -> tuple[float, float]:
    """(optimal makespan, the least sum of return times over the assignments that reach it), by enumeration."""
    assert s.objective == "makespan"
    best_val, _, every = _enumerate(s)
    return best_val, min(sum(times) for times in every if max(times) <= best_val * (1 + 1e-9))


def _enumerate(s: Scenario):
    vs, ts = s.vehicles, s.targets

    @lru_cache(maxsize=None)
    def best_route(k: int, subset: frozenset[int]) -> tuple[float, tuple[int, ...]]:
        v = vs[k]
        best = (math.inf, ())
        for perm in itertools.permutations(sorted(subset)):
            p, t = v.start, v.start_time_s
            for j in perm:
                t = scalar_catch(p, t, ts[j].position, ts[j].velocity, v.speed_mps)
                p = ts[j].at(t)
            h = v.home_point
            t += math.hypot(h[0] - p[0], h[1] - p[1]) / v.speed_mps
            if t < best[0]:
                best = (t, perm)
        return best

    best_val, best_orders, every = math.inf, {}, []
    for assign in itertools.product(range(len(vs)), repeat=len(ts)):
        groups = [frozenset(j for j, a in enumerate(assign) if a == k) for k in range(len(vs))]
        if s.planner.use_all_vehicles and any(not g for g in groups):
            continue
        routes = [best_route(k, g) for k, g in enumerate(groups)]
        times = [r[0] for r in routes]
        val = max(times) if s.objective == "makespan" else sum(times)
        every.append(times)
        if val < best_val - 1e-12:
            best_val = val
            best_orders = {vs[k].id: [ts[j].id for j in r[1]] for k, r in enumerate(routes)}
    return best_val, best_orders, every


# sim: sections the mock fleet refuses (an unknown key, a target the scenario lacks, a track file that is
# not there: relative, so it shows the file is looked for where demo looks), for paper_two_uav.yaml
BAD_SIMS = ["{seeed: 3}", "{targets: {X: {noise_m: 1.0}}}", "{targets: {A: {file: no-such-track.csv}}}"]


def with_sim(tmp_path, sim: str, name: str = "sim.yaml"):
    """configs/paper_two_uav.yaml with `sim: <sim>` appended, written under tmp_path (from any working directory)."""
    from pathlib import Path
    f = tmp_path / name
    f.write_text((Path(__file__).resolve().parents[1] / "configs/paper_two_uav.yaml").read_text() + f"sim: {sim}\n")
    return f


def demo_refusal(scenario_file, tmp_path, capsys) -> str:
    """The one stderr line with which `mtsp-mav demo` refuses the file (the mock fleet refuses it
    while it is built, before any socket is opened); asserts exit 2 and that no journal was left."""
    from mtsp_mav.app.cli import main
    journal = tmp_path / "demo.jsonl"
    assert main(["demo", "--scenario", str(scenario_file), "--journal", str(journal), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mtsp-mav: error: "), err
    assert not journal.exists()
    return err


def spy_fleet_check(monkeypatch) -> list[str]:
    """The names of the scenarios the mock fleet's `check` is asked about from now on (it still checks)."""
    from sitl_mocks.fleet import MockFleet
    asked: list[str] = []
    real = MockFleet.check
    monkeypatch.setattr(MockFleet, "check", staticmethod(lambda s, **kw: asked.append(s.name) or real(s, **kw)))
    return asked


# A recorded track for configs/paper_two_uav.yaml's target A, unlike its scenario motion (south at
# 4.6 m/s): east at 3 m/s for 10 s, then north at 3 m/s for 10 s, then still. Rows (t, east, north).
A_TRACK = [(0.0, 35.0, 12.0), (10.0, 65.0, 12.0), (20.0, 65.0, 42.0)]


def on_a_track(t: float) -> tuple[float, float]:
    """Where A_TRACK puts A at time t (straight between its rows, held after the last)."""
    for (t0, e0, n0), (t1, e1, n1) in zip(A_TRACK, A_TRACK[1:]):
        if t <= t1:
            f = max(0.0, (t - t0) / (t1 - t0))
            return e0 + f * (e1 - e0), n0 + f * (n1 - n0)
    return A_TRACK[-1][1], A_TRACK[-1][2]


def with_track_file(folder, tracks_in=None, noise_m: float = 0.5):
    """folder/s.yaml: configs/paper_two_uav.yaml whose mock target A replays `file: tracks/a.csv`
    (relative), and that file written under `tracks_in` (default: folder, i.e. beside the scenario):
    A on A_TRACK, B and C on their scenario motion, 1 Hz for 60 s (so it is also a replay's recording)."""
    import csv
    from pathlib import Path

    from mtsp_mav.adapters.files import load_scenario
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    f = with_sim(folder, f"{{targets: {{A: {{file: tracks/a.csv, noise_m: {noise_m}}}}}}}", name="s.yaml")
    scenario = load_scenario(f)
    csv_file = Path(tracks_in if tracks_in is not None else folder) / "tracks" / "a.csv"
    csv_file.parent.mkdir(parents=True, exist_ok=True)
    with open(csv_file, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "target", "east", "north"])
        for k in range(61):
            for tg in scenario.targets:
                e, n = on_a_track(k) if tg.id == "A" else tg.at(float(k))
                w.writerow([f"{k:.1f}", tg.id, f"{e:.3f}", f"{n:.3f}"])
    return f
