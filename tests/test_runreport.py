"""Run reports from a synthetic journal: summary values, rebuilt summary of a killed run, PNG, CLI."""
from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image
from rich.console import Console

from mtsp_mav.app.cli import main
from mtsp_mav.adapters.journal import Journal, read_journal
from mtsp_mav.app.runreport import plot_run, print_summary, summary_from_journal


def _write_run(path, *, finished: bool = True):
    """Two vehicles, two targets, one re-plan; v2 loses its link. A hand-made but plausible run."""
    with Journal(path) as j:
        j.write("start", 0.0, scenario="synthetic", mode="replay", origin={"lat": 47.0, "lon": 8.0, "alt": 0.0},
                vehicles=[{"id": "v1", "sysid": 1, "home": [0.0, 0.0]}, {"id": "v2", "sysid": 2, "home": [0.0, 10.0]}],
                targets=["t1", "t2"], obstacles=[{"id": "z", "polygon": [[20, 20], [30, 20], [30, 30], [20, 30]]}],
                objective="makespan")
        j.write("plan", 0.0, method="exact", status="optimal", value=22.0, lower_bound=22.0, routes=[
            {"vehicle": "v1", "visits": [{"target": "t1", "time": 10.0, "position": [40.0, 5.0]}],
             "path": [[0, 0, 0], [40, 5, 10], [0, 0, 20]]},
            {"vehicle": "v2", "visits": [{"target": "t2", "time": 9.0, "position": [10.0, 50.0]}],
             "path": [[0, 10, 0], [10, 50, 9], [0, 10, 22]]}])
        for k in range(25):
            t = float(k)
            j.write("report", t, target="t1", east=30.0 + t, north=5.0, vel=[1.0, 0.0], source="ADSB_VEHICLE")
            j.write("report", t, target="t2", east=10.0, north=40.0 + t, vel=None, source="GLOBAL_POSITION_INT")
            e1 = min(4.0 * t, 41.0) if t <= 11 else max(0.0, 41.0 - 4.0 * (t - 11))
            j.write("vehicle", t, vehicle="v1", east=e1, north=5.0 * min(t, 11) / 11, alt=30.0, mode="AUTO",
                    armed=True, seq=2)
            if t <= 6:
                j.write("vehicle", t, vehicle="v2", east=1.5 * t, north=10.0 + 6.0 * t, alt=30.0, mode="AUTO",
                        armed=True, seq=1)
            if k == 4:
                j.write("replan", t, reasons=["drift t1 6.0 m > 5.0 m"])
                j.write("plan", t, method="exact", status="optimal", value=23.5, lower_bound=23.5, routes=[
                    {"vehicle": "v1", "visits": [{"target": "t1", "time": 11.0, "position": [41.0, 5.0]}],
                     "path": [[16, 2, 4], [41, 5, 11], [0, 0, 23.5]]},
                    {"vehicle": "v2", "visits": [], "path": [[6, 34, 4], [0, 10, 9]]}])
                j.write("upload", t, vehicle="v1", items=4, ok=True, error=None)
            if k == 7:
                j.write("link_lost", t, vehicle="v2")
            if k == 11:
                j.write("catch", t, target="t1", vehicle="v1", distance_m=1.2, probability=0.9, evidence="prediction")
            if k == 12:   # a report confirms it: the summary's probability is the report's
                j.write("catch_confirmed", t, target="t1", vehicle="v1", by="report", probability=0.875)
        j.write("target_timeout", 20.0, target="t2", action="flag")
        j.write("home", 22.5, vehicle="v1")
        if finished:
            j.write("summary", 22.5, targets=[{"id": "t1", "caught_by": "v1", "time": 11.0, "probability": 0.875},
                                              {"id": "t2", "caught_by": None, "time": None}],
                    expected_false_catches=0.125,
                    vehicles=[{"id": "v1", "home_time": 22.5, "lost": False},
                              {"id": "v2", "home_time": None, "lost": True}],
                    replans=[{"t": 4.0, "reasons": ["drift t1 6.0 m > 5.0 m"]}],
                    makespan_planned=23.5, makespan_realised=22.5, journal=str(path))
    return path


EXPECTED = {
    "targets": [{"id": "t1", "caught_by": "v1", "time": 11.0, "probability": 0.875},
                {"id": "t2", "caught_by": None, "time": None}],
    "expected_false_catches": 0.125,   # (1 - 0.875, exact in binary)
    "vehicles": [{"id": "v1", "home_time": 22.5, "lost": False}, {"id": "v2", "home_time": None, "lost": True}],
    "replans": [{"t": 4.0, "reasons": ["drift t1 6.0 m > 5.0 m"]}],
    "makespan_planned": 23.5, "makespan_realised": 22.5,
}


def test_summary_event_and_rebuilt_summary_agree(tmp_path):
    full = summary_from_journal(read_journal(_write_run(tmp_path / "full.jsonl")))
    killed = summary_from_journal(read_journal(_write_run(tmp_path / "killed.jsonl", finished=False)))
    for s in (full, killed):
        assert {k: s[k] for k in EXPECTED} == EXPECTED
    assert full["complete"] is True and full["journal"] == str(tmp_path / "full.jsonl")
    assert killed["complete"] is False and killed["scenario"] == full["scenario"] == "synthetic"
    assert summary_from_journal([]) ["targets"] == [] and summary_from_journal([])["makespan_planned"] is None


def test_print_summary_tables():
    out = io.StringIO()
    print_summary({**EXPECTED, "scenario": "synthetic", "complete": False}, Console(file=out, width=120))
    text = out.getvalue()
    for needle in ("synthetic: targets (rebuilt from", "the run did not finish", "t1", "v1", "11.00", "not caught", "LOST",
                   "drift t1 6.0 m > 5.0 m", "makespan planned 23.500 s, realised 22.500 s", "P within radius", "0.875",
                   "expected false catches (the sum of 1 - P over the catches): 0.12"):
        assert needle in text, needle


def test_plot_run_draws_a_png(tmp_path):
    png = tmp_path / "run.png"
    plot_run(read_journal(_write_run(tmp_path / "run.jsonl")), png)
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size == (825, 770)
        pixels = np.asarray(im.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50        # not blank: lines, fills, text
    plot_run([], tmp_path / "empty.png")                              # nothing to draw still gives a picture
    assert (tmp_path / "empty.png").stat().st_size > 1000


def test_cli_report(tmp_path, capsys):
    journal = _write_run(tmp_path / "run.jsonl")
    assert main(["report", str(journal)]) == 0
    out = capsys.readouterr().out
    assert "makespan planned 23.500 s" in out and f"wrote {tmp_path / 'run.png'}" in out
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert main(["report", str(journal), "--json", "--png", str(tmp_path / "other.png")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {k: doc[k] for k in EXPECTED} == EXPECTED and (tmp_path / "other.png").exists()


@pytest.mark.parametrize("setup, args, message", [
    (None, ["missing.jsonl"], "cannot read journal"),
    ("not json\n{}\n", ["bad.jsonl"], "line 1: not JSON"),
    ("", ["empty.jsonl"], "no events"),
    ('{"event":"start","t":0}\n', ["ok.jsonl", "--png", "x.jpg"], "--png: "),
    ('{"event":"start","t":0}\n', ["ok.jsonl", "--png", "nodir/x.png"], "does not exist"),
    # a traceback each (ValueError drawing the zone, KeyError rebuilding the summary)
    ('{"event":"start","t":0,"obstacles":[{"id":"z","polygon":[[0,0,1],[5,0,1],[5,5,1]]}]}\n', ["z.jsonl"],
     "record 1 (start): obstacles[0].polygon[0]: expected two numbers [east, north], got 3"),
    ('{"event":"start","t":0}\n{"event":"catch","t":2,"target":"x"}\n', ["c.jsonl"],
     "record 2 (catch): vehicle: missing required field"),
])
def test_cli_report_bad_input(tmp_path, capsys, monkeypatch, setup, args, message):
    monkeypatch.chdir(tmp_path)
    if setup is not None:
        (tmp_path / args[0]).write_text(setup)
    assert main(["report", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("mtsp-mav: error: ")


def test_cli_report_picture_that_cannot_be_written(tmp_path, capsys, monkeypatch):
    """--png at a directory, or a picture the file system refuses: one line naming the file, exit 2, and
    nothing on stdout (the summary used to be printed first, then a traceback, exit 1)."""
    journal = _write_run(tmp_path / "run.jsonl")
    (tmp_path / "dir.png").mkdir()
    assert main(["report", str(journal), "--json", "--png", str(tmp_path / "dir.png")]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err == f"mtsp-mav: error: --png: {tmp_path / 'dir.png'} is a directory\n"

    def refused(records, png):
        raise PermissionError(13, "Permission denied", str(png))
    monkeypatch.setattr("mtsp_mav.app.runreport.plot_run", refused)
    assert main(["report", str(journal), "--json", "--png", str(tmp_path / "x.png")]) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err == f"mtsp-mav: error: --png: cannot write {tmp_path / 'x.png'} (Permission denied)\n"


def test_a_journal_whose_catches_carry_no_probability_expects_nothing_it_cannot_know(tmp_path):
    """Journals written before catches carried their probability: the rebuilt summary names no
    expected false catches (not 0), and the printed one says nothing about them."""
    path = tmp_path / "old.jsonl"
    with Journal(path) as j:
        j.write("start", 0.0, scenario="old", vehicles=[{"id": "v1", "home": [0.0, 0.0]}], targets=["t1", "t2"])
        j.write("catch", 5.0, target="t1", vehicle="v1", distance_m=0.4)
        j.write("catch", 7.0, target="t2", vehicle="v1", distance_m=0.2, probability=0.95)
    summary = summary_from_journal(read_journal(path))
    assert summary["expected_false_catches"] is None
    assert [t.get("probability") for t in summary["targets"]] == [None, 0.95]
    out = io.StringIO()
    print_summary(summary, Console(file=out, width=120))
    assert "expected false catches" not in out.getvalue() and "0.950" in out.getvalue()
