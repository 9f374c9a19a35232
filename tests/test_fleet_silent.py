"""A live run whose every vehicle goes silent still ends: mission time follows the vehicles' own
clocks, and with none of them heard it must still run on, or the link-loss and the run's own limit
(both in mission time) would never come. Free-running mocks (not stepped); truth is the journal
and the run's end within a guard far beyond its own bounds."""
from __future__ import annotations

import asyncio

import pytest

from mtsp_mav.adapters.journal import read_journal
from mtsp_mav.app.run_cli import _exit_status
from mtsp_mav.app.runner import RunOptions, run_live
from mtsp_mav.core.scenario import scenario_from_dict
from sitl_mocks.fleet import MockFleet

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

LOST_AT_S = 12.0   # sim seconds: the only copter's link dies, mid-flight to a far target
LINK_TIMEOUT_S = 3.0


def test_a_run_whose_only_vehicle_goes_silent_declares_it_lost_and_ends(tmp_path, capsys):
    scn = scenario_from_dict({
        "name": "silent", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}, "objective": "makespan",
        "vehicles": [{"id": "a", "sysid": 1, "speed": 10.0, "start": [0, 0], "autopilot": "ardupilot"}],
        "targets": [{"id": "T1", "sysid": 101, "position": [300, 0], "velocity": [0.5, 0.0]}],
        "mission": {"capture_radius": 3.0},
        "supervisor": {"step": 0.2, "link_timeout": LINK_TIMEOUT_S, "max_duration": 120.0},
        "sim": {"seed": 1, "targets": {"T1": {"rate_hz": 2, "noise_m": 0.2}}}})
    journal = tmp_path / "j.jsonl"
    with MockFleet(scn, speedup=4.0, seed=1) as fleet:
        fleet.kill_link_at("a", LOST_AT_S)
        opts = RunOptions(mode="run", journal_path=journal, quiet=True,
                          vehicle_urls={1: fleet.endpoints["a"].url},
                          target_urls=[fleet.endpoints["T1"].url])
        # guard against a hang only: the run ends about 20 wall s in (its own limit is 120 mission s = 30 wall s at speedup 4); a frozen clock never ends it
        summary = asyncio.run(asyncio.wait_for(run_live(scn, opts), 180))
    records = read_journal(journal)
    lost = [r for r in records if r["event"] == "link_lost"]
    assert [r["vehicle"] for r in lost] == ["a"], [r["event"] for r in records][-20:]
    assert _exit_status(summary) == 1
    line = capsys.readouterr().err.strip()
    assert line.startswith("mtsp-mav: run incomplete: target T1 not caught") and "vehicle a (link lost)" in line, line
    assert summary["targets"][0]["caught_by"] is None
    assert summary["vehicles"][0]["lost"] is True
