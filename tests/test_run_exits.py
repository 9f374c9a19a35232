"""Every way out of `mtsp-mav run` sends the vehicles it flew home, writes the summary and exits
non-zero unless the job was done (issue 17, "Unsafe exits": at max_duration it exited leaving the
vehicles armed in AUTO; SIGTERM killed it with no summary). Mock vehicles over UDP in their own
threads; the truth is their own mode, read from the fleet."""
from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import time

import pytest

from mtsp_mav.adapters.journal import read_journal
from mtsp_mav.app.runner import RunOptions, run_with_mocks
from sitl_mocks.fleet import MockFleet

from test_supervisor import scenario

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP (and, for two tests, the command as a process)


def _run_cli(scn, tmp_path, fleet, *extra):
    f = tmp_path / "s.json"
    f.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    args = [sys.executable, "-m", "mtsp_mav", "run", str(f), "--journal", str(tmp_path / "run.jsonl"), "--quiet",
            "--json", *extra]
    for v in scn.vehicles:
        args += ["--vehicle", f"{fleet.endpoints[v.id].sysid}={fleet.endpoints[v.id].url}"]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _finish(proc, timeout=120):
    try:
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()


def _until(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s   # a test-side deadline only (never a hang)
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.mark.subprocess
def test_sigterm_sends_every_vehicle_home_writes_the_summary_and_exits_143(tmp_path):
    scn = scenario()
    with MockFleet(scn, speedup=1.0, seed=1) as fleet:
        proc = _run_cli(scn, tmp_path, fleet)
        _until(lambda: all(fleet.vehicle(v.id).mode == "AUTO" and fleet.vehicle(v.id).armed for v in scn.vehicles),
               60, "both vehicles flying their missions")
        proc.send_signal(signal.SIGTERM)
        out, err = _finish(proc)
        modes = {v.id: fleet.vehicle(v.id).mode for v in scn.vehicles}
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "SIGTERM" in err
    assert modes == {"a": "RTL", "b": "RTL"}
    summary = json.loads(out)
    assert summary["stopped"] == "SIGTERM"
    assert {v["id"]: v["state"] for v in summary["vehicles"]} == {"a": "returning", "b": "returning"}
    assert read_journal(tmp_path / "run.jsonl")[-1]["event"] == "summary"


@pytest.mark.subprocess
def test_the_time_limit_sends_every_vehicle_home_and_exits_1(tmp_path):
    scn = scenario(**{"supervisor.max_duration": 3.0})
    with MockFleet(scn, speedup=1.0, seed=1) as fleet:
        proc = _run_cli(scn, tmp_path, fleet)
        out, err = _finish(proc)
        modes = {v.id: fleet.vehicle(v.id).mode for v in scn.vehicles}
    assert proc.returncode == 1, err
    assert "time limit" in err and "Traceback" not in err
    assert modes == {"a": "RTL", "b": "RTL"}
    summary = json.loads(out)
    assert summary["stopped"] == "deadline"
    assert all(v["state"] == "returning" for v in summary["vehicles"])


def test_a_fatal_error_mid_run_still_sends_every_vehicle_home(tmp_path):
    scn = scenario()
    holder = {}

    def on_tick(sup):
        if sup.t > 3.0 and all(f.started for f in sup.fly.values()):
            raise RuntimeError("boom in the loop")

    def on_summary(fleet):
        holder["fleet"] = fleet
        fleet_modes = holder.setdefault("modes", {})
        orig = fleet.stop_async

        async def stop_async():   # the fleet's own truth, read before it stops
            fleet_modes.update({v.id: fleet.vehicles[v.id].sim.snapshot().mode for v in scn.vehicles})
            await orig()
        fleet.stop_async = stop_async

    journal = tmp_path / "run.jsonl"
    summary = asyncio.run(asyncio.wait_for(run_with_mocks(
        scn, RunOptions("demo", journal, quiet=True, on_tick=on_tick), prepare=on_summary), 120))
    assert summary["stopped"] == "error: boom in the loop"
    assert holder["modes"] == {"a": "RTL", "b": "RTL"}
    assert {v["id"]: v["state"] for v in summary["vehicles"]} == {"a": "returning", "b": "returning"}
    records = read_journal(journal)
    assert {r["vehicle"] for r in records if r["event"] == "command" and r["command"] == "RTL" and r["ok"]} == {"a", "b"}
    assert records[-1]["event"] == "summary"
