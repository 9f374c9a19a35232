"""The run journal: written line by line, survives a kill, reads back exactly."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mtsp_mav.adapters.journal import Journal, JournalError, read_journal


def test_write_and_read_back_in_order_without_rounding(tmp_path):
    path = tmp_path / "run.jsonl"
    with Journal(path) as j:
        j.write("start", 0.0, scenario="s", origin=None, vehicles=[{"id": "v", "sysid": 1, "home": (0.0, 1.5)}])
        j.write("report", 0.1, target="a", east=1 / 3, north=-2e-17, vel=None, source="csv")
        j.write("estimate", 0.2, target="a", east=math.nan, north=math.inf, vel=np.array([1.0, 2.0]),
                sigma_m=np.float32(0.5))
        assert path.read_text().count("\n") == 3      # flushed as written, before close
    assert j.closed
    lines = path.read_text().splitlines()
    assert lines[1] == '{"event":"report","t":0.1,"target":"a","east":0.3333333333333333,"north":-2e-17,' \
                       '"vel":null,"source":"csv"}'
    recs = read_journal(path)
    assert [r["event"] for r in recs] == ["start", "report", "estimate"]
    assert list(recs[0]) == ["event", "t", "scenario", "origin", "vehicles"]
    assert recs[1]["east"] == 1 / 3 and recs[0]["vehicles"][0]["home"] == [0.0, 1.5]
    assert recs[2]["east"] is None and recs[2]["north"] is None and recs[2]["vel"] == [1.0, 2.0]
    with pytest.raises(ValueError, match="closed"):
        j.write("home", 1.0, vehicle="v")


def test_identical_inputs_give_identical_files_and_append(tmp_path):
    for name in ("a", "b"):
        with Journal(tmp_path / name, fsync=True) as j:
            j.write("replan", 3.0, reasons=["drift t1 6.2 m"])
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()
    with Journal(tmp_path / "a") as j:
        j.write("home", 9.0, vehicle="v")
    assert [r["event"] for r in read_journal(tmp_path / "a")] == ["replan", "home"]
    with pytest.raises(ValueError, match="reserved"), Journal(tmp_path / "c") as j:
        j.write("x", 0.0, event="y")
    with pytest.raises(TypeError, match="cannot write a object"), Journal(tmp_path / "d") as j:
        j.write("x", 0.0, thing=object())


@pytest.mark.subprocess
def test_killed_writer_leaves_a_readable_journal(tmp_path):
    path = tmp_path / "killed.jsonl"
    code = (f"import os, sys\nfrom mtsp_mav.adapters.journal import Journal\nj = Journal({str(path)!r})\n"
            "for i in range(5):\n    j.write('vehicle', float(i), vehicle='v', east=i)\n"
            "j._fh.write('{\"event\":\"vehicle\",\"t\":5.0,\"veh')\nj._fh.flush()\nos._exit(9)\n")
    proc = subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": os.getcwd()})
    assert proc.returncode == 9
    recs = read_journal(path)
    assert [r["t"] for r in recs] == [0.0, 1.0, 2.0, 3.0, 4.0]
    with Journal(path) as j:                          # reopening cuts the partial line before appending
        j.write("home", 6.0, vehicle="v")
    assert [r["event"] for r in read_journal(path)][-2:] == ["vehicle", "home"]
    assert all(json.loads(line) for line in path.read_text().splitlines())


def test_bad_journals(tmp_path):
    with pytest.raises(JournalError, match="cannot read journal"):
        read_journal(tmp_path / "missing.jsonl")
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"event":"a","t":0}\nnot json\n{"event":"b","t":1}\n')
    with pytest.raises(JournalError, match=r"bad.jsonl: line 2: not JSON"):
        read_journal(bad)
    bad.write_text('{"event":"a","t":0}\n[1, 2]\n')
    with pytest.raises(JournalError, match=r"line 2: not a journal record"):
        read_journal(bad)
    only_partial = tmp_path / "p.jsonl"
    only_partial.write_text('{"event":"sta')
    assert read_journal(only_partial) == []
    with Journal(only_partial) as j:
        j.write("start", 0.0)
    assert only_partial.read_text() == '{"event":"start","t":0.0}\n'
