"""The closed loop against sitl_mocks over real UDP: maneuvers, lost links, silent targets, budgets, replays.

Truth is the mock fleet's own: where the vehicles and the targets really are at every tick.
"""
import asyncio
import csv
import json
import math
from pathlib import Path

import pytest

from mtsp_mav.app.cli import main
from mtsp_mav.adapters.files import load_scenario
from mtsp_mav.adapters.journal import read_journal
from mtsp_mav.app.runner import RunOptions, run_with_mocks
from mtsp_mav.core.scenario import scenario_from_dict

from helpers import A_TRACK, BAD_SIMS, demo_refusal, on_a_track, with_sim, with_track_file

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}


def scenario(**over):
    doc = {
        "name": "sup-test", "objective": "makespan", "origin": ORIGIN,
        "vehicles": [{"id": "a", "sysid": 1, "speed": 12.0, "start": [0, 0], "autopilot": "ardupilot"},
                     {"id": "b", "sysid": 2, "speed": 12.0, "start": [0, 0], "autopilot": "px4"}],
        "targets": [{"id": "T1", "sysid": 101, "position": [120, 80], "velocity": [-1.0, 1.5]},
                    {"id": "T2", "sysid": 102, "position": [-100, 120], "velocity": [1.5, 0.5]},
                    {"id": "T3", "sysid": 103, "position": [90, -110], "velocity": [-1.5, -1.0]},
                    {"id": "T4", "sysid": 104, "position": [-120, -60], "velocity": [1.0, -1.5]}],
        "mission": {"capture_radius": 3.0, "acceptance_radius": 1.0, "altitude_step": 5.0},
        "supervisor": {"drift_threshold": 6.0, "target_timeout": 6.0, "climb_rate": 3.0},
        "sim": {"seed": 3,
                "vehicles": {"a": {"max_speed": 15, "climb_rate": 3.0}, "b": {"max_speed": 15, "climb_rate": 3.0}},
                "targets": {t: {"rate_hz": 2, "noise_m": 0.3} for t in ("T1", "T2", "T3", "T4")}},
    }
    for key, value in over.items():
        node = doc
        *path, last = key.split(".")
        for p in path:
            node = node[p]
        node[last] = value
    return scenario_from_dict(doc)


def run(scn, tmp_path, prepare=None, name="run", then=None):
    """Run the loop; record the mocks' true positions at every tick (then call then(sup, fleet))."""
    truth = {}
    holder = {}

    def keep(fleet):
        holder["fleet"] = fleet
        if prepare is not None:
            prepare(fleet)

    def on_tick(sup):
        fleet = holder["fleet"]
        truth[round(sup.t, 6)] = {v.id: fleet.vehicle(v.id).position[:2] for v in scn.vehicles}
        if then is not None:
            then(sup, fleet)

    journal = tmp_path / f"{name}.jsonl"
    summary = asyncio.run(asyncio.wait_for(
        run_with_mocks(scn, RunOptions("demo", journal, quiet=True, on_tick=on_tick), prepare=keep), 240))
    return summary, read_journal(journal), truth, holder["fleet"]


def assert_catches_are_real(summary, records, truth, fleet, radius, slack):
    """Each catch: at that tick the catching vehicle really was within reach of the target's true position."""
    for rec in (r for r in records if r["event"] == "catch"):
        vehicle_at = truth[round(rec["t"], 6)][rec["vehicle"]]
        target_at = fleet.target_position(rec["target"], rec["t"])
        assert math.dist(vehicle_at, target_at) <= radius + slack, rec


def test_target_that_turns_forces_a_replan_and_everything_is_caught(tmp_path):
    scn = scenario(**{"sim.targets.T2": {"rate_hz": 2, "noise_m": 0.3,
                                         "legs": [{"t": 0, "velocity": [1.5, 0.5]}, {"t": 8, "velocity": [0.0, -3.0]}]}})
    summary, records, truth, fleet = run(scn, tmp_path)
    assert all(t["caught_by"] is not None for t in summary["targets"]), summary["targets"]
    reasons = [r for rp in summary["replans"][1:] for r in rp["reasons"]]
    assert any("T2" in r for r in reasons), reasons          # the turn was noticed and planned around
    assert all(v["home_time"] is not None for v in summary["vehicles"])
    assert_catches_are_real(summary, records, truth, fleet, 3.0, 1.5)
    # the realised makespan is the last vehicle home, and it is after every catch
    assert summary["makespan_realised"] == max(v["home_time"] for v in summary["vehicles"])
    assert summary["makespan_realised"] > max(t["time"] for t in summary["targets"])


def test_lost_link_reassigns_its_targets_to_the_others(tmp_path):
    scn = scenario()
    summary, records, truth, fleet = run(scn, tmp_path, prepare=lambda f: f.kill_link_at("b", 8.0))
    lost = [r for r in records if r["event"] == "link_lost"]
    assert [r["vehicle"] for r in lost] == ["b"]
    assert lost[0]["t"] - 8.0 <= scn.supervisor.link_timeout_s + 1.0
    assert {v["id"]: v["lost"] for v in summary["vehicles"]} == {"a": True, "b": True} | {"a": False}
    assert all(t["caught_by"] == "a" or (t["time"] is not None and t["time"] < lost[0]["t"])
               for t in summary["targets"]), summary["targets"]
    assert all(t["caught_by"] is not None for t in summary["targets"])
    assert any("link to b lost" in r for rp in summary["replans"] for r in rp["reasons"])
    assert_catches_are_real(summary, records, truth, fleet, 3.0, 1.5)


@pytest.mark.parametrize("action", ["drop", "flag"])
def test_silent_target_is_dropped_or_flagged_and_the_others_caught(tmp_path, action):
    scn = scenario(**{"sim.targets.T3": {"rate_hz": 2, "noise_m": 0.3, "silent_at": 3.0},
                      "supervisor.on_target_timeout": action,
                      "supervisor.max_duration": 200.0})
    summary, records, truth, fleet = run(scn, tmp_path, name=action)
    timeouts = [r for r in records if r["event"] == "target_timeout"]
    assert [(r["target"], r["action"]) for r in timeouts] == [("T3", action)]
    assert timeouts[0]["t"] >= 3.0 + scn.supervisor.target_timeout_s - 0.5
    by_id = {t["id"]: t for t in summary["targets"]}
    assert all(by_id[t]["caught_by"] is not None for t in ("T1", "T2", "T4"))
    if action == "drop":
        assert "dropped_at" in by_id["T3"] and by_id["T3"]["caught_by"] is None
        assert all(v["home_time"] is not None for v in summary["vehicles"])
    else:
        assert "flagged_at" in by_id["T3"]
    assert_catches_are_real(summary, records, truth, fleet, 3.0, 1.5)


def test_tiny_budget_keeps_the_vehicles_on_the_previous_plan(tmp_path, monkeypatch):
    """On a live clock (mission time runs on while the planner works) a plan later than the budget
    is abandoned: the mocks' stepped clock is made to behave as one."""
    from mtsp_mav.adapters.clocks import SteppedDriver
    monkeypatch.setattr(SteppedDriver, "waits_for_loop", False)
    scn = scenario(**{"supervisor.replan_budget": 1e-6, "supervisor.max_duration": 150.0,
                      "sim.targets.T2": {"rate_hz": 2, "noise_m": 0.3,
                                         "legs": [{"t": 0, "velocity": [1.5, 0.5]}, {"t": 8, "velocity": [0.0, -3.0]}]}})
    summary, records, truth, fleet = run(scn, tmp_path)
    plans = [r for r in records if r["event"] == "plan"]
    uploads = [r for r in records if r["event"] == "upload"]
    assert len(summary["replans"]) > 1                 # re-plans were wanted ...
    first = {r["vehicle"]: [v["target"] for v in r["visits"]] for r in plans[0]["routes"]}
    for later in plans[1:]:                            # ... but every later "plan" is the first one kept
        assert later["kept"] is True and later["candidate"] is None   # (the planner's own was late)
        orders = {r["vehicle"]: [v["target"] for v in r["visits"]] for r in later["routes"]}
        assert all(orders[v] == [t for t in first[v] if t in orders[v]] for v in orders)
    # uploads after the first carry that plan re-timed from the present (same order, fresher points)
    assert {u["t"] for u in uploads} <= {p["t"] for p in plans}
    # whoever caught a target is who the first plan sent after it
    owner = {t: v for v, order in first.items() for t in order}
    for t in summary["targets"]:
        if t["caught_by"] is not None:
            assert t["caught_by"] == owner[t["id"]], t


def test_on_a_clock_that_waits_for_the_loop_a_late_plan_is_still_taken(tmp_path):
    """The stepped clock stands still while the planner works, so a plan past its (tiny) budget is
    not late in mission time: it is adopted, not thrown away (a replay's result must not depend on
    how loaded the machine is)."""
    scn = scenario(**{"supervisor.replan_budget": 1e-6, "supervisor.max_duration": 150.0,
                      "sim.targets.T2": {"rate_hz": 2, "noise_m": 0.3,
                                         "legs": [{"t": 0, "velocity": [1.5, 0.5]}, {"t": 8, "velocity": [0.0, -3.0]}]}})
    summary, records, truth, fleet = run(scn, tmp_path)
    plans = [r for r in records if r["event"] == "plan"]
    assert len(plans) > 1 and all(p["candidate"] is not None for p in plans)
    assert all(t["caught_by"] is not None for t in summary["targets"])
    assert_catches_are_real(summary, records, truth, fleet, 3.0, 1.5)


def _write_csv(path, scn, t_end=120.0, turn_at=10.0):
    """A recorded track: each target's scenario motion, one of them turning at `turn_at`, 1 Hz, east/north."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "target", "east", "north"])
        for k in range(int(t_end) + 1):
            t = float(k)
            for tg in scn.targets:
                e, n = tg.at(t)
                if tg.id == "T1" and t > turn_at:
                    e0, n0 = tg.at(turn_at)
                    e, n = e0 + 2.0 * (t - turn_at), n0
                w.writerow([f"{t:.1f}", tg.id, f"{e:.3f}", f"{n:.3f}"])


def test_replay_twice_gives_identical_journals(tmp_path):
    scn_file = tmp_path / "s.json"
    scn = scenario()
    doc = json.loads(scn.model_dump_json(by_alias=True, exclude_none=True))
    scn_file.write_text(json.dumps(doc))
    tracks = tmp_path / "tracks.csv"
    _write_csv(tracks, scn)
    outs = []
    j = tmp_path / "replay.jsonl"   # the same path both times: the summary names its journal
    for _ in range(2):
        assert main(["replay", str(tracks), "--scenario", str(scn_file), "--journal", str(j), "--quiet",
                     "--json"]) == 0
        outs.append(j.read_bytes())
    assert outs[0] == outs[1]
    records = [json.loads(line) for line in outs[0].splitlines()]
    summary = records[-1]
    assert summary["event"] == "summary"
    assert all(t["caught_by"] is not None for t in summary["targets"])
    assert any("T1" in r for rp in summary["replans"][1:] for r in rp["reasons"])
    # every recorded report went into the journal, at its own mission time
    n_reports = sum(1 for r in records if r["event"] == "report")
    assert n_reports > 0 and all(r["t"] >= 0 for r in records)


def test_demo_command_json_summary(tmp_path, capsys):
    j = tmp_path / "demo.jsonl"
    assert main(["demo", "--journal", str(j), "--quiet", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["journal"] == str(j) and Path(doc["png"]).exists()
    assert all(t["caught_by"] is not None for t in doc["targets"])
    assert doc["makespan_realised"] >= doc["makespan_planned"] * 0.8
    kinds = {r["event"] for r in read_journal(j)}
    assert {"start", "report", "estimate", "vehicle", "replan", "plan", "upload", "command", "catch", "home",
            "summary"} <= kinds


def test_demo_outputs_that_cannot_be_written(tmp_path, capsys, monkeypatch):
    """A --journal or --png that is a directory is refused before the run (it was a traceback, exit 1,
    the --png one after the whole run); a picture refused after the run still prints the summary,
    says why in one line and exits 1."""
    (tmp_path / "d.png").mkdir()
    (tmp_path / "d.jsonl").mkdir()
    j = tmp_path / "demo.jsonl"
    assert main(["demo", "--journal", str(j), "--png", str(tmp_path / "d.png"), "--quiet"]) == 2
    assert capsys.readouterr().err == f"mtsp-mav: error: --png: {tmp_path / 'd.png'} is a directory\n"
    assert main(["demo", "--journal", str(tmp_path / "d.jsonl"), "--quiet"]) == 2
    assert capsys.readouterr().err == f"mtsp-mav: error: --journal: {tmp_path / 'd.jsonl'} is a directory\n"
    assert not j.exists()

    def refused(records, png):
        raise PermissionError(13, "Permission denied", str(png))
    monkeypatch.setattr("mtsp_mav.app.runreport.plot_run", refused)
    assert main(["demo", "--journal", str(j), "--png", str(tmp_path / "x.png"), "--quiet", "--json"]) == 1
    out = capsys.readouterr()
    doc = json.loads(out.out)
    assert doc["png"] is None and all(t["caught_by"] is not None for t in doc["targets"])
    assert out.err == f"mtsp-mav: error: --png: cannot write {tmp_path / 'x.png'} (Permission denied)\n"
    assert read_journal(j)[-1]["event"] == "summary"


def test_run_command_bad_input(tmp_path, capsys):
    f = tmp_path / "s.json"
    f.write_text(scenario().model_dump_json(by_alias=True, exclude_none=True))
    assert main(["run", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no endpoint for vehicle" in err[0]
    assert main(["run", str(f), "--vehicle", "x=udpin:0.0.0.0:1"]) == 2
    assert "SYSID=URL" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing.csv"), "--scenario", str(f)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_run_refuses_the_sim_section_demo_refuses(tmp_path, capsys, sim):
    """run ignores sim:, but one file has one rule: the line demo gives, first (before the missing
    endpoints), and no journal."""
    f = with_sim(tmp_path, sim)
    assert main(["run", str(f), "--journal", str(tmp_path / "run.jsonl")]) == 2
    assert capsys.readouterr().err == demo_refusal(f, tmp_path, capsys)
    assert not (tmp_path / "run.jsonl").exists()


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_replay_with_real_vehicles_refuses_the_sim_section_demo_refuses(tmp_path, capsys, sim):
    """replay --vehicle builds no fleet, so nothing read the section: it went on to wait for the
    vehicles. Now it is demo's line at once (as replay on the mocks gives), and no journal."""
    f = with_sim(tmp_path, sim)
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("time,target,east,north\n0,A,35,12\n")
    j = tmp_path / "replay.jsonl"
    assert main(["replay", str(tracks), "--scenario", str(f), "--vehicle", "1=udpout:127.0.0.1:9",
                 "--vehicle", "2=udpout:127.0.0.1:9", "--journal", str(j), "--quiet"]) == 2
    assert capsys.readouterr().err == demo_refusal(f, tmp_path, capsys)
    assert not j.exists()


def test_demo_replays_the_track_file_beside_the_scenario_from_another_directory(tmp_path, capsys, monkeypatch):
    """sim.targets.A.file: tracks/a.csv is relative to the scenario file (README): demo run from
    another working directory refused it (no such file), as python -m sitl_mocks did not. Now it
    runs, and the mock target really flies the file's track: every report of A the journal holds
    lies on the CSV's own rows (within the 0.5 m noise and the 1 s between reports), and is far
    from A's scenario motion, which the mock would fly without the file."""
    f = with_track_file(tmp_path / "scenario")
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    j = tmp_path / "demo.jsonl"
    assert main(["demo", "--scenario", str(f), "--journal", str(j), "--quiet", "--json"]) == 0
    assert {t["id"]: t["caught_by"] is not None for t in json.loads(capsys.readouterr().out)["targets"]} == \
        {"A": True, "B": True, "C": True}
    reports = [r for r in read_journal(j) if r["event"] == "report" and r["target"] == "A"]
    assert len(reports) >= 10
    for r in reports:   # a report sent at s is journalled when the clock reaches t, s in [t - 1, t]
        off = min(math.dist((r["east"], r["north"]), on_a_track(r["t"] - k / 20)) for k in range(21))
        assert off <= 2.5, r
    a = next(t for t in load_scenario(f).targets if t.id == "A")
    later = [r for r in reports if r["t"] >= 5]
    assert later and all(math.dist((r["east"], r["north"]), a.at(r["t"])) > 10 for r in later)
    assert A_TRACK[-1][0] < reports[-1]["t"]      # the whole track was flown, to its last row


def test_replay_on_the_mocks_reads_the_track_file_beside_the_scenario(tmp_path, capsys, monkeypatch):
    """replay's mock fleet too builds A from its sim file: from another working directory it was
    refused; now the replay (of the same recording) runs and catches everything."""
    f = with_track_file(tmp_path / "scenario")
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    j = tmp_path / "replay.jsonl"
    assert main(["replay", str(f.parent / "tracks" / "a.csv"), "--scenario", str(f), "--journal", str(j),
                 "--quiet", "--json"]) == 0
    assert all(t["caught_by"] is not None for t in json.loads(capsys.readouterr().out)["targets"])


def test_replay_of_a_tlog_with_a_new_target(tmp_path, capsys):
    """A ground station's .tlog (ADSB_VEHICLE from the targets' sysids) drives the loop; a target the
    scenario does not list appears in a CSV replay mid-mission and is planned for and caught."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from mtsp_mav.adapters.track_files import write_tlog

    scn = scenario()
    scn_file = tmp_path / "s.json"
    scn_file.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    origin = scn.anchor
    t0 = 1_700_000_000.0
    msgs = []
    for k in range(0, 121):
        for tg in scn.targets:
            e, n = tg.at(float(k))
            lat, lon, _ = origin.to_geodetic(e, n)
            ve, vn = tg.velocity
            hdg = (math.degrees(math.atan2(ve, vn)) % 360.0) * 100
            msgs.append((t0 + k, tg.sysid, mavlink.MAVLink_adsb_vehicle_message(
                tg.sysid, round(lat * 1e7), round(lon * 1e7), 0, 0, int(hdg), int(math.hypot(ve, vn) * 100), 0,
                tg.id.encode(), 0, 1, 0b1011, 0)))
    tlog = tmp_path / "tracks.tlog"
    write_tlog(tlog, msgs)
    j = tmp_path / "tlog.jsonl"
    assert main(["replay", str(tlog), "--scenario", str(scn_file), "--journal", str(j), "--quiet", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert all(t["caught_by"] is not None for t in summary["targets"]), summary["targets"]
    sources = {r["source"] for r in read_journal(j) if r["event"] == "report"}
    assert sources == {"ADSB_VEHICLE"}

    csv_file = tmp_path / "new.csv"
    _write_csv(csv_file, scn)
    with open(csv_file, "a", newline="") as fh:   # T9 shows up at t = 6 s, 150 m east, moving west
        w = csv.writer(fh)
        for k in range(6, 121):
            w.writerow([f"{k:.1f}", "T9", f"{150.0 - 1.0 * k:.3f}", "30.000"])
    j2 = tmp_path / "new.jsonl"
    assert main(["replay", str(csv_file), "--scenario", str(scn_file), "--journal", str(j2), "--quiet",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    by_id = {t["id"]: t for t in summary["targets"]}
    assert by_id["T9"]["caught_by"] is not None and by_id["T9"]["time"] > 6.0
    assert any("new target T9" in r for rp in summary["replans"] for r in rp["reasons"])


@pytest.mark.subprocess
def test_ctrl_c_during_run_commands_rtl_for_every_vehicle(tmp_path):
    """`mtsp-mav run` against mock vehicles over UDP: SIGINT mid-mission sends every vehicle home (RTL)."""
    import signal
    import subprocess
    import sys
    import time

    from sitl_mocks.fleet import MockFleet

    scn = scenario()
    f = tmp_path / "s.json"
    f.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    with MockFleet(scn, speedup=1.0, seed=1) as fleet:
        args = [sys.executable, "-m", "mtsp_mav", "run", str(f), "--journal", str(tmp_path / "run.jsonl"), "--quiet"]
        for v in scn.vehicles:
            args += ["--vehicle", f"{fleet.endpoints[v.id].sysid}={fleet.endpoints[v.id].url}"]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not all(fleet.vehicle(v.id).mode == "AUTO" for v in scn.vehicles):
                time.sleep(0.2)
            assert all(fleet.vehicle(v.id).armed for v in scn.vehicles)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 130, err   # interrupted: the job was not done
        assert "Traceback" not in err
        assert {v.id: fleet.vehicle(v.id).mode for v in scn.vehicles} == {v.id: "RTL" for v in scn.vehicles}
    assert "caught by" in out or "target" in out   # the summary table is still printed


def test_refused_first_upload_is_retried_and_that_vehicle_starts_late(tmp_path):
    scn = scenario()
    # DENIED: a refusal the link does not retry by itself (a NO_SPACE while storage starts, it does)
    summary, records, truth, fleet = run(scn, tmp_path, prepare=lambda f: f.reject_next_upload("a", 14))
    ups = [r for r in records if r["event"] == "upload" and r["vehicle"] == "a"]
    assert ups[0]["ok"] is False and "MAV_MISSION_DENIED" in ups[0]["error"]
    assert any(u["ok"] for u in ups[1:])
    assert any("retry failed upload" in r for rp in summary["replans"] for r in rp["reasons"])
    starts = [r for r in records if r["event"] == "command" and r["vehicle"] == "a" and r["command"] == "mission start"]
    assert starts and starts[0]["ok"] and starts[0]["t"] > ups[0]["t"]
    assert all(t["caught_by"] is not None for t in summary["targets"])
    assert_catches_are_real(summary, records, truth, fleet, 3.0, 1.5)


def test_unplannable_scenario_is_refused_before_any_vehicle_moves(tmp_path, capsys):
    doc = json.loads(scenario().model_dump_json(by_alias=True, exclude_none=True))
    doc["planner"] = {"use_all_vehicles": True}
    doc["targets"] = doc["targets"][:1]
    f = tmp_path / "s.json"
    f.write_text(json.dumps(doc))
    assert main(["demo", "--scenario", str(f), "--journal", str(tmp_path / "j.jsonl"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "use_all_vehicles" in err[0]
    assert not (tmp_path / "j.jsonl").exists()
    del doc["origin"]
    f.write_text(json.dumps(doc))
    assert main(["run", str(f), "--vehicle", "1=udpout:127.0.0.1:9", "--vehicle", "2=udpout:127.0.0.1:9"]) == 2
    assert "no origin" in capsys.readouterr().err


def test_a_slow_link_at_the_start_does_not_move_the_run_on_the_stepped_clock(tmp_path, monkeypatch):
    """The stepped clock makes a run independent of the machine's speed: the truth is the same run
    without the delay. Here the vehicles' stream requests are answered 0.5 s of wall time late (a busy
    machine): the warm-up used to step on meanwhile, so the first plan came later in mission time and
    the whole run differed (seen on the stress bench under load: one run 1.012 -> 1.315)."""
    from mtsp_mav.adapters.link import telemetry

    def mission_times(summary, records):
        plans = [r["t"] for r in records if r["event"] == "plan"]
        return plans[0], sorted((t["id"], t["caught_by"], t["time"]) for t in summary["targets"]), \
            summary["makespan_realised"]

    scn = scenario()
    prompt = mission_times(*run(scn, tmp_path, name="prompt")[:2])
    answer = telemetry.request_streams

    async def late(*args, **kwargs):
        await asyncio.sleep(0.5)
        return await answer(*args, **kwargs)
    monkeypatch.setattr(telemetry, "request_streams", late)
    assert mission_times(*run(scn, tmp_path, name="late")[:2]) == prompt
