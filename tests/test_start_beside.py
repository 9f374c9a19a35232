"""On a live clock a start waits beside the loop: one copter not yet armable must not stop the
others' catches. Truth is the journal's order and the mocks' own clock (free-running, not stepped):
the pass by `a` is journalled before `b`'s start is accepted, which the mock allows only at 25 s."""
from __future__ import annotations

import asyncio

import pytest

from mtsp_mav.adapters.journal import read_journal
from mtsp_mav.app.runner import RunOptions, run_live
from mtsp_mav.core.scenario import scenario_from_dict
from sitl_mocks.fleet import MockFleet

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ARMABLE_AT_S = 25.0


def test_a_copter_waiting_to_be_armable_does_not_hold_the_others(tmp_path):
    scn = scenario_from_dict({
        "name": "beside", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}, "objective": "makespan",
        "vehicles": [{"id": "a", "sysid": 1, "speed": 10.0, "start": [0, 0], "autopilot": "ardupilot"},
                     {"id": "b", "sysid": 2, "speed": 10.0, "start": [0, 10], "autopilot": "ardupilot"}],
        "targets": [{"id": "T1", "sysid": 101, "position": [60, 0], "velocity": [0.5, 0.0]},
                    {"id": "T2", "sysid": 102, "position": [-80, 10], "velocity": [-0.5, 0.0]}],
        "mission": {"capture_radius": 3.0, "altitude_step": 5.0},
        # every plan counts on b: else, on a loaded machine where b's start drags on, `a` takes both
        # targets and the run ends before b ever starts
        "planner": {"use_all_vehicles": True},
        "supervisor": {"step": 0.2, "ready_timeout": 60.0, "max_duration": 200.0},
        "sim": {"seed": 1, "vehicles": {"b": {"armable_after": ARMABLE_AT_S}},
                "targets": {"T1": {"rate_hz": 2, "noise_m": 0.2}, "T2": {"rate_hz": 2, "noise_m": 0.2}}}})
    journal = tmp_path / "j.jsonl"
    with MockFleet(scn, speedup=4.0, seed=1) as fleet:
        fleet.reject_next_upload("b", 14)   # (b's first mission is refused: it starts from inside the loop)
        opts = RunOptions(mode="run", journal_path=journal, quiet=True,
                          vehicle_urls={v.sysid: fleet.endpoints[v.id].url for v in scn.vehicles},
                          target_urls=[fleet.endpoints[t.id].url for t in scn.targets])
        summary = asyncio.run(asyncio.wait_for(run_live(scn, opts), 240))
    records = read_journal(journal)
    order = [(r["event"], r.get("vehicle"), r.get("target"), r.get("command"), r.get("ok")) for r in records]
    b_starts = [i for i, r in enumerate(records)
                if r["event"] == "command" and r["vehicle"] == "b" and r["command"] == "mission start" and r["ok"]]
    assert b_starts, [o for o in order if o[1] == "b" or o[0] in ("start", "unusable", "summary")]
    b_start = b_starts[0]
    a_catch = next(i for i, r in enumerate(records) if r["event"] == "catch" and r["vehicle"] == "a")
    assert records[b_start]["t"] >= ARMABLE_AT_S - 1.0, order   # (the mock's clock: b could not start sooner)
    assert a_catch < b_start, order
    assert all(t["caught_by"] is not None for t in summary["targets"]), summary["targets"]
