"""The gate in the closed loop: a replay with impossible reports journals each rejection with its
reason, counts them in the summary, still catches the glitching target, and flags (does not
chase) a target whose reports are all impossible; a glitch as a target's first report, far from
where the scenario declares it, is refused and steers nothing."""
from __future__ import annotations

import csv
import json
import math

from mtsp_mav.app.cli import main
from mtsp_mav.adapters.journal import read_journal
from test_supervisor import scenario
import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

GLITCH_EVERY_S = 10


def _write_tracks(path, scn, t_end=120):
    """Each target's true motion at 1 Hz; T1 also reports 400 m off every 10 s (impossible at any
    vehicle's speed), and T3 only ever reports from 300 km east of the origin."""
    glitches = 0
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "target", "east", "north"])
        for k in range(t_end + 1):
            for tg in scn.targets:
                e, n = tg.at(float(k))
                if tg.id == "T3":
                    e += 300_000.0
                w.writerow([f"{k:.1f}", tg.id, f"{e:.3f}", f"{n:.3f}"])
                if tg.id == "T1" and k % GLITCH_EVERY_S == 5:
                    glitches += 1
                    w.writerow([f"{k + 0.5:.1f}", tg.id, f"{e + 400.0:.3f}", f"{n:.3f}"])
    return glitches


def test_replay_with_impossible_reports(tmp_path, capsys):
    scn = scenario()
    scn_file = tmp_path / "s.json"
    scn_file.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    tracks = tmp_path / "tracks.csv"
    _write_tracks(tracks, scn)
    j = tmp_path / "j.jsonl"
    code = main(["replay", str(tracks), "--scenario", str(scn_file), "--journal", str(j), "--quiet", "--json"])
    out = capsys.readouterr()
    summary = json.loads(out.out)
    assert "target T3 not caught (dropped: every report rejected)" in out.err
    records = read_journal(j)
    rejected = [r for r in records if r["event"] == "rejected"]
    by_target = {}
    for r in rejected:
        by_target.setdefault(r["target"], []).append(r)
    # every T1 glitch that arrived before T1 was caught was rejected as a jump, and nothing true was
    caught_t1 = next(t["time"] for t in summary["targets"] if t["id"] == "T1")
    expected = sum(1 for k in range(121) if k % GLITCH_EVERY_S == 5 and k + 0.5 <= caught_t1)
    assert expected > 0 and len(by_target["T1"]) == expected
    assert all("jumped" in r["reason"] and r["east"] > 300 for r in by_target["T1"])
    assert set(by_target) == {"T1", "T3"}
    assert all("km from the origin" in r["reason"] for r in by_target["T3"])
    assert summary["rejected_reports"] == {t: len(rs) for t, rs in by_target.items()}
    by_id = {t["id"]: t for t in summary["targets"]}
    assert all(by_id[t]["caught_by"] is not None for t in ("T1", "T2", "T4"))
    assert by_id["T3"]["caught_by"] is None and "flagged_at" in by_id["T3"]
    assert any("T3: all" in r and "not chased" in r for rp in summary["replans"] for r in rp["reasons"])
    assert code == 1   # a target was not caught: not a success
    # no vehicle was ever planned towards T3's impossible position
    plans = [r for r in records if r["event"] == "plan"]
    assert plans and all(abs(v) < 10_000 for p in plans for v in _numbers(p))


def _numbers(obj):
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)


GLITCH_OFFSET = (0.0, 1000.0)   # T1's first report: 1 km north of where it is (far inside the gate's range)


def test_a_first_report_far_from_the_declared_start_steers_nothing(tmp_path, capsys):
    """T1's first report (t = 0) is 1 km from where the scenario declares it, and from where it is;
    every later report is true. The glitch is refused against the declaration, no plan is ever made
    towards it, and the run catches everything as usual."""
    scn = scenario()
    scn_file = tmp_path / "s.json"
    scn_file.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    t1 = scn.target("T1")
    glitch = (t1.position[0] + GLITCH_OFFSET[0], t1.position[1] + GLITCH_OFFSET[1])   # (120, 1080)
    tracks = tmp_path / "tracks.csv"
    with open(tracks, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "target", "east", "north"])
        for k in range(121):
            for tg in scn.targets:
                e, n = glitch if (tg.id == "T1" and k == 0) else tg.at(float(k))
                w.writerow([f"{k:.1f}", tg.id, f"{e:.3f}", f"{n:.3f}"])
    j = tmp_path / "j.jsonl"
    code = main(["replay", str(tracks), "--scenario", str(scn_file), "--journal", str(j), "--quiet", "--json"])
    summary = json.loads(capsys.readouterr().out)
    records = read_journal(j)
    rejected = [r for r in records if r["event"] == "rejected"]
    assert [(r["target"], r["east"], r["north"]) for r in rejected] == [("T1", *glitch)]
    # 1000 m off at t = 0, the declared time: the reach is 12 m/s * 0 s + 2 * 3 * 3 m (the report's noise)
    assert rejected[0]["reason"] == ("first report 1000.0 m from where the scenario declared T1 (at 0 s), "
                                     "more than 18.0 m possible in 0.00 s at 12 m/s")
    assert summary["rejected_reports"] == {"T1": 1}
    # no plan aimed anywhere near the glitch. The first plan, made on the tick the glitch came in, aims
    # at T1's declared (here: true) motion, as if nothing had been heard; later ones at its estimate
    # from true reports (a track of one position-only report is still tens of metres off: no velocity)
    plans = [r for r in records if r["event"] == "plan"]
    visits = [x for rec in plans for route in rec["routes"] for x in route["visits"] if x["target"] == "T1"]
    assert visits and all(math.dist(x["position"], glitch) > 500.0 for x in visits)
    first = next(x for route in plans[0]["routes"] for x in route["visits"] if x["target"] == "T1")
    assert math.dist(first["position"], t1.at(first["time"])) < 1.0
    estimates = [r for r in records if r["event"] == "estimate" and r["target"] == "T1"]
    assert estimates and all(math.dist((r["east"], r["north"]), glitch) > 500.0 for r in estimates)
    # the target is caught and the run ends as any other
    assert all(t["caught_by"] is not None for t in summary["targets"]), summary["targets"]
    assert summary["stopped"] == "done" and code == 0
