"""The exit paths against real ArduCopter SITL (issue 17, "Unsafe exits"): SIGTERM mid-mission and
the run's time limit both leave every copter in RTL, landing at its home, seen by an independent
observer on each copter's second port; the run exits 143 / 1 with its summary written. Instances
10-19 only (this suite's share of the machine)."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys

import pytest
import yaml

from mtsp_mav.adapters.sitl import SitlFleet

from test_sitl_ardupilot import (HOMES, LAUNCHER, ROOT, SPEEDUP, TARGETS, _observe_until_landed, pytestmark,  # noqa: F401
                                 signal_when_airborne, sitl_scenario, spec_at)

INSTANCES = range(10, 20)


@pytest.mark.parametrize("how", ["SIGTERM", "deadline"])
def test_sigterm_and_the_time_limit_leave_every_copter_returning_home(tmp_path, how):
    doc = sitl_scenario(2, TARGETS[:4])
    if how == "deadline":   # stop shortly after the copters are off the ground (vehicle seconds)
        doc.setdefault("supervisor", {})["max_duration"] = 12.0
    scn_file = tmp_path / "s.yaml"
    scn_file.write_text(yaml.safe_dump(doc))
    journal = tmp_path / "j.jsonl"
    with SitlFleet([spec_at(i + 1, *HOMES[i]) for i in range(2)], launcher=LAUNCHER, speedup=SPEEDUP,
                   instances=INSTANCES) as sitl:
        cmd = [sys.executable, "-m", "mtsp_mav", "run", str(scn_file), "--journal", str(journal), "--quiet", "--json",
               *[a for v in sitl.vehicles for a in ("--vehicle", f"{v.spec.sysid}={v.url}")]]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        out, err = signal_when_airborne(proc, journal, signal.SIGTERM if how == "SIGTERM" else None, timeout_s=400)
        assert proc.returncode == (143 if how == "SIGTERM" else 1), err
        assert "Traceback" not in err
        seen = [_observe_until_landed(v.tcp_url, v.spec.sysid, HOMES[i], 180) for i, v in enumerate(sitl.vehicles)]
    summary = json.loads(out)
    assert summary["stopped"] == how
    assert all(v["state"] in ("returning", "home") for v in summary["vehicles"]), summary["vehicles"]
    for s in seen:
        assert 6 in s["modes"], s                                  # RTL (ArduCopter custom mode 6)
        assert s["landed_at"] is not None and math.dist(s["landed_at"], s["home"]) <= 3.0, s
