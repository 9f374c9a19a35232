"""The gate in the closed loop: a replay with impossible reports journals each rejection with its
reason, counts them in the summary, still catches the glitching target, and flags (does not
chase) a target whose reports are all impossible."""
from __future__ import annotations

import csv
import json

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
