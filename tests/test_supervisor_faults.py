"""The closed loop under faults (issue 17, "The supervisor under faults"): a link that comes back
is used again, and every way out of a run sends every vehicle it flew home, lost or not. Truth
is the mock fleet's own state (its vehicles' modes, where they are)."""
from __future__ import annotations

import os
import signal

from test_supervisor import run as run_loop, scenario
import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP


def run(scn, tmp_path, on_tick, prepare=None):
    """test_supervisor's run, with on_tick(sup, fleet) at every tick: (summary, records, fleet)."""
    summary, records, _, fleet = run_loop(scn, tmp_path, prepare=prepare, then=on_tick)
    return summary, records, fleet


def test_a_vehicle_whose_link_comes_back_is_planned_in_again(tmp_path):
    scn = scenario()
    back = {}

    def on_tick(sup, fleet):
        if "b" not in back and any(f.lost for f in sup.fly.values()):
            back["b"] = sup.t
            fleet.restore_link("b")

    summary, records, fleet = run(scn, tmp_path, on_tick, prepare=lambda f: f.kill_link_at("b", 6.0))
    events = [(r["event"], r["vehicle"]) for r in records if r["event"] in ("link_lost", "link_back")]
    assert events == [("link_lost", "b"), ("link_back", "b")]
    t_back = next(r["t"] for r in records if r["event"] == "link_back")
    later_plans = [r for r in records if r["event"] == "plan" and r["t"] >= t_back]
    assert later_plans and all("b" in {x["vehicle"] for x in p["routes"]} for p in later_plans)   # planned in
    b_targets = {v["target"] for x in later_plans[-1]["routes"] if x["vehicle"] == "b" for v in x["visits"]}
    caught = {t["id"]: t["caught_by"] for t in summary["targets"]}
    assert b_targets and all(caught[t] == "b" for t in b_targets)      # and it flew them
    by_id = {v["id"]: v for v in summary["vehicles"]}
    assert by_id["b"]["lost"] is False and by_id["b"]["home_time"] is not None
    assert all(t["caught_by"] is not None for t in summary["targets"])


def test_sigint_sends_every_flown_vehicle_home_the_lost_one_too(tmp_path):
    """b's link dies mid-mission; it comes back in the tick the operator presses Ctrl-C, before the
    loop has seen it: b still counts as lost, and is sent home with the others."""
    scn = scenario()
    sent = []

    def on_tick(sup, fleet):
        if not sent and sup.fly["b"].lost:
            sent.append(sup.t)
            fleet.restore_link("b")
            os.kill(os.getpid(), signal.SIGINT)

    summary, records, fleet = run(scn, tmp_path, on_tick, prepare=lambda f: f.kill_link_at("b", 6.0))
    assert summary["stopped"] == "SIGINT"
    rtl = [r for r in records if r["event"] == "command" and r["command"] == "RTL"]
    assert {r["vehicle"] for r in rtl if r["ok"]} == {"a", "b"}
    assert {v.id: fleet.vehicle(v.id).mode for v in scn.vehicles} == {"a": "RTL", "b": "RTL"}
    assert {v["id"]: v["state"] for v in summary["vehicles"]} == {"a": "returning", "b": "returning"}
    assert records[-1]["event"] == "summary"
