"""A mixed fleet, as a user runs it: one ArduCopter SITL and two PX4 SITL copters in one `mtsp-mav run`.

Live target reports come from mock targets (the test's `sitl_mocks` emitters, on their own UDP
port, one target turning). One run is interrupted by Ctrl-C once every copter is airborne: each
copter, watched through its own MAVLink port by the test's raw pymavlink observer (not the
product's link), must show RTL and land. Another flies to the end with PX4 copter p3 killed
mid-mission: the others take its targets, every target is caught and both copters come home.

PX4 runs in real time, so ArduCopter does too during the runs (mission time is the vehicles' own
time, one clock for all); it boots at --speedup 5 and is switched to real time (SIM_SPEEDUP 1)
once booted, so its 40 s to armable cost 9 s. Every wait is bounded and on an event. Instances:
PX4 40-49, ArduCopter 65-69.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from mtsp_mav.core.geodesy import Origin
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.sitl import (Px4Fleet, SitlFleet, SitlSpec, find_launcher, find_px4_launcher, px4_gcs_port,
                           px4_install_problem)
from link_helpers import free_udp_port

ROOT = Path(__file__).resolve().parents[1]
AP_LAUNCHER, PX4_LAUNCHER = find_launcher(), find_px4_launcher()
_WHY = ("no ArduCopter SITL: set MTSP_ARDUPILOT_SITL or put ../shared/sitl/ardupilot-sitl beside the project"
        if AP_LAUNCHER is None else
        "no PX4 SITL: set MTSP_PX4_SITL or put ../shared/sitl/px4-sitl beside the project"
        if PX4_LAUNCHER is None else px4_install_problem(PX4_LAUNCHER))
pytestmark = [pytest.mark.sitl, pytest.mark.skipif(_WHY is not None, reason=_WHY or "")]

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
HOME = Origin(47.397742, 8.545594, 488.0)
VEHICLES = [("c1", 1, "ardupilot", (0.0, 0.0)), ("p2", 2, "px4", (15.0, 0.0)), ("p3", 3, "px4", (0.0, 15.0))]
TARGETS = [{"id": "A", "sysid": 101, "position": [45, 35], "velocity": [0.5, 0.0]},
           {"id": "B", "sysid": 102, "position": [-40, 35], "velocity": [0.0, -0.4]},
           {"id": "C", "sysid": 103, "position": [35, -40], "velocity": [-0.4, 0.4]},
           {"id": "D", "sysid": 104, "position": [-35, -35], "velocity": [0.4, 0.2]}]
TURN = [{"t": 0, "velocity": [0.5, 0.0]}, {"t": 25, "velocity": [0.0, -0.8]}]   # target A turns
RTL = {"ardupilot": lambda mode: mode == 6,                                     # ArduCopter RTL
       "px4": lambda mode: mode == (4 << 16) | (5 << 24)}                      # PX4 AUTO.RTL
AP_BOOTED_S = 45.0   # ArduCopter vehicle seconds before it is switched to real time (armable at 37-41 s)
STALLED_S = 30.0     # wall seconds without progress (a vehicle's clock, the run's journal) that mean it is stuck
READY_S = 120.0      # the run's ready_timeout: the longest it waits for a copter to be armable before it gives up
MAX_DURATION_S = 240.0   # the run's max_duration: it returns every copter and exits by then (mission s = wall s)
LANDING_S = 120.0    # after the run's limit: RTL rounds, the flight home and the landing


def spec_at(sysid: int, east: float, north: float) -> SitlSpec:
    lat, lon, _ = HOME.to_geodetic(east, north, 0.0)
    return SitlSpec(sysid, lat, lon, HOME.alt)


class Observer:
    """The test's own raw pymavlink connection to one copter's second MAVLink port, read all the
    time by a thread that keeps what matters (heartbeats, GPS fix, parameter replies) with the time
    it came, so nothing is judged from a stale buffer and nothing that came is lost."""

    KEPT = ("HEARTBEAT", "GPS_RAW_INT", "PARAM_VALUE")

    def __init__(self, url: str, sysid: int, autopilot: str) -> None:
        self.sysid, self.autopilot = sysid, autopilot
        self.conn = self._connect(url)
        self.seen: list[tuple[float, object]] = []
        self.clock_ms = -1   # the copter's own clock: the latest ATTITUDE time_boot_ms (sent from boot on)
        self.changed = threading.Condition()
        self.running = True
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    @staticmethod
    def _connect(url: str, timeout_s: float = 30.0):
        """(ArduCopter's TCP port listens a moment after the process starts: retried until it does.)"""
        end = time.monotonic() + timeout_s
        while True:
            try:
                return mavutil.mavlink_connection(url, source_system=250, source_component=191, autoreconnect=False)
            except OSError:
                if time.monotonic() > end:
                    raise
                time.sleep(0.5)

    def _read(self) -> None:
        sent = 0.0
        while self.running:
            if time.monotonic() - sent > 0.5:   # keeps the port talking to us
                self.conn.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                sent = time.monotonic()
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except OSError:
                return
            if (self.autopilot == "ardupilot" and msg is not None and msg.get_srcSystem() == self.sysid
                    and msg.get_type() == "ATTITUDE"):   # (only ArduCopter's boot is waited for; PX4 sends it at 100 Hz)
                with self.changed:
                    self.clock_ms = max(self.clock_ms, msg.time_boot_ms)
                    self.changed.notify_all()
                continue
            if msg is None or msg.get_srcSystem() != self.sysid or msg.get_type() not in self.KEPT:
                continue
            if msg.get_type() == "HEARTBEAT" and msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                continue
            with self.changed:
                self.seen.append((time.monotonic(), msg))
                self.changed.notify_all()

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=2)
        self.conn.close()

    def wait(self, pred, timeout_s: float, since: float | None = None):
        """The first kept message since `since` (default now) satisfying `pred`, within `timeout_s`."""
        since = time.monotonic() if since is None else since
        end = time.monotonic() + timeout_s
        with self.changed:
            while True:
                hit = next((m for t, m in self.seen if t >= since and pred(m)), None)
                if hit is not None or time.monotonic() >= end:
                    return hit
                self.changed.wait(timeout=end - time.monotonic())

    def modes_since(self, since: float) -> list[int]:
        """The custom modes its heartbeats showed since `since`, each change once."""
        with self.changed:
            modes = [m.custom_mode for t, m in self.seen if t >= since and m.get_type() == "HEARTBEAT"]
        return [m for k, m in enumerate(modes) if k == 0 or modes[k - 1] != m]

    def wait_rtl(self, since: float, timeout_s: float) -> tuple[bool, list[int]]:
        """Whether the copter showed RTL since `since` (within `timeout_s` more), and its modes since."""
        hit = self.wait(lambda m: m.get_type() == "HEARTBEAT" and RTL[self.autopilot](m.custom_mode), timeout_s, since)
        return hit is not None, self.modes_since(since)

    def wait_landed(self, since: float, timeout_s: float):
        """Disarmed (both firmwares disarm after landing) since `since`."""
        return self.wait(lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
                         timeout_s, since)

    def switch_to_real_time(self, booted_s: float, stalled_s: float) -> bool:
        """ArduCopter: once its own clock (ATTITUDE's time_boot_ms, sent from boot on) passes
        `booted_s` with a 3D GPS fix, SIM_SPEEDUP 1 (confirmed). Waited for as long as its clock
        advances (a loaded machine slows it down, it does not stop it); False if its clock stood
        still for `stalled_s` wall seconds. (GPS_RAW_INT's time_usec is GPS time: 0 until a fix.)"""
        self.conn.mav.request_data_stream_send(self.sysid, 1, M.MAV_DATA_STREAM_ALL, 4, 1)
        clock_ms, progressed = -1, time.monotonic()
        while time.monotonic() - progressed < stalled_s:
            with self.changed:
                self.changed.wait_for(lambda: self.clock_ms > clock_ms, timeout=1.0)
                if self.clock_ms <= clock_ms:
                    continue
                clock_ms, progressed = self.clock_ms, time.monotonic()
            fix = self.latest("GPS_RAW_INT")
            if clock_ms >= booted_s * 1000 and fix is not None and fix.fix_type >= 3:
                return self.speedup(1.0)
        return False

    def latest(self, kind: str):
        """The latest kept message of a type, or None."""
        with self.changed:
            return next((m for _, m in reversed(self.seen) if m.get_type() == kind), None)

    def speedup(self, factor: float) -> bool:
        """ArduCopter SITL: SIM_SPEEDUP (it takes effect at once), confirmed by its PARAM_VALUE."""
        since = time.monotonic()
        self.conn.mav.param_set_send(self.sysid, 1, b"SIM_SPEEDUP", factor, M.MAV_PARAM_TYPE_REAL32)
        return self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "SIM_SPEEDUP"
                         and m.param_value == factor, 10, since) is not None


def scenario_doc(targets) -> dict:
    """The run's scenario; targets at their true positions and velocities now (mission time 0 is the run's start)."""
    now = [{**t, "position": [round(c, 2) for c in targets.target_position(t["id"])],
            "velocity": [round(a - b, 3) for a, b in zip(targets.target_position(t["id"]),
                                                         targets.target_position(t["id"], targets.clock.now() - 1.0))]}
           for t in TARGETS]
    return {"name": "mixed", "objective": "makespan", "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
            "vehicles": [{"id": vid, "sysid": sysid, "speed": 8.0, "start": list(home), "altitude": 10,
                          "autopilot": ap} for vid, sysid, ap, home in VEHICLES],
            "targets": now, "mission": {"capture_radius": 3.0, "altitude_step": 4.0},
            "supervisor": {"drift_threshold": 8.0, "target_timeout": 30.0, "link_timeout": 5.0,
                           "ready_timeout": READY_S, "max_duration": MAX_DURATION_S}}


def records(journal: Path) -> list[dict]:
    """The run's journal so far (a line still being written is skipped)."""
    if not journal.exists():
        return []
    return [json.loads(line) for line in journal.read_text().splitlines() if line.endswith("}")]


def altitudes(journal: Path) -> dict[str, float]:
    alts: dict[str, float] = {}
    for rec in records(journal):
        if rec["event"] == "vehicle":
            alts[rec["vehicle"]] = rec["alt"] or 0.0
    return alts


def launch(tmp_path: Path, name: str, doc: dict, urls: dict[int, str], targets_port: int):
    scn = tmp_path / f"{name}.yaml"
    scn.write_text(yaml.safe_dump(doc))
    journal = tmp_path / f"{name}.jsonl"
    cmd = [sys.executable, "-m", "mtsp_mav", "run", str(scn), "--journal", str(journal), "--quiet", "--json",
           "--targets", f"udpin:127.0.0.1:{targets_port}",
           *[a for sysid, url in urls.items() for a in ("--vehicle", f"{sysid}={url}")]]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    return proc, journal


def wait_journal(proc, journal: Path, pred, timeout_s: float) -> None:
    """Until the run's journal satisfies `pred` (the run's own record, read every half second).

    `timeout_s` is a bound the run itself keeps (its ready_timeout plus the flight), so it fails
    a run that broke its own bound, not a slow one: a run that gives up exits, which ends the wait
    at once. A journal that, once begun, stops growing for STALLED_S means a hung run (before its
    first record the run waits for the copters' telemetry, within its ready_timeout)."""
    end = time.monotonic() + timeout_s
    size, grown = 0, time.monotonic()
    while not pred(journal):
        if proc.poll() is not None:
            raise AssertionError(f"run ended early ({proc.returncode}): {proc.stderr.read()[-2000:]}")
        now_size = journal.stat().st_size if journal.exists() else 0
        if now_size != size:
            size, grown = now_size, time.monotonic()
        assert size == 0 or time.monotonic() - grown < STALLED_S, f"the run's journal stood still; tail {records(journal)[-3:]}"
        assert time.monotonic() < end, f"timeout; journal tail {records(journal)[-3:]}"
        time.sleep(0.5)


@contextlib.contextmanager
def mixed_fleet():
    """One ArduCopter (booted, then real time) and two PX4 SITL copters with their ground-station URLs,
    the test's observers, and the emitters' scenario; everything stopped afterwards."""
    ap_specs = [spec_at(s, *h) for _, s, ap, h in VEHICLES if ap == "ardupilot"]
    px4_specs = [spec_at(s, *h) for _, s, ap, h in VEHICLES if ap == "px4"]
    with SitlFleet(ap_specs, launcher=AP_LAUNCHER, speedup=5.0, instances=range(65, 70)) as ap, \
            Px4Fleet(px4_specs, launcher=PX4_LAUNCHER, instances=range(40, 50)) as px4:
        sitl = {v.spec.sysid: v for v in [*ap.vehicles, *px4.vehicles]}
        # PX4's link answers only the first address it hears: introduce it to a port the run listens on
        urls = {**{v.spec.sysid: v.url for v in ap.vehicles},
                **{v.spec.sysid: f"udpin:127.0.0.1:{px4_gcs_port(v)}" for v in px4.vehicles}}
        autopilot = {sysid: kind for _, sysid, kind, _ in VEHICLES}
        observers = {s: Observer(v.observer_url, s, autopilot[s]) for s, v in sitl.items()}
        try:
            assert observers[1].switch_to_real_time(AP_BOOTED_S, STALLED_S), "ArduCopter's clock stopped before it booted"
            yield sitl, urls, observers, scenario_from_dict(scenario_doc_static())
        finally:
            for o in observers.values():
                o.close()


def test_mixed_fleet_ctrl_c_puts_every_copter_in_rtl(tmp_path):
    """Ctrl-C once all three are airborne: exit 130, every copter shows RTL on the test's own
    connection to its second port, and lands."""
    from sitl_mocks.fleet import MockFleet   # the target emitters (the test's, not the product's)

    port = free_udp_port()
    with mixed_fleet() as (sitl, urls, observers, emit), \
            MockFleet(emit, speedup=1.0, gcs=("127.0.0.1", port)) as targets:
        proc, journal = launch(tmp_path, "ctrl-c", scenario_doc(targets), urls, port)
        try:
            wait_journal(proc, journal, lambda j: len(a := altitudes(j)) == 3 and all(x > 4.0 for x in a.values()),
                         READY_S + 60)
            interrupted = time.monotonic()
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 130 and "Traceback" not in err, err
        rtl = {s: o.wait_rtl(interrupted, 15) for s, o in observers.items()}
        assert all(ok for ok, _ in rtl.values()), rtl
        assert observers[1].speedup(5.0)          # (no run is listening: ArduCopter lands 5 times faster)
        landed = {s: o.wait_landed(interrupted, 60) is not None for s, o in observers.items()}
    assert all(landed.values()), landed


def test_mixed_fleet_with_a_px4_copter_killed_catches_every_target(tmp_path):
    """The full run (A turning 25 s in); PX4 copter p3 killed once it flies its mission: its link is
    lost, the others take its targets, every target is caught, c1 and p2 come home. The run still
    exits 1, naming p3: a vehicle that flew and was never confirmed home is not a job done."""
    from sitl_mocks.fleet import MockFleet   # the target emitters (the test's, not the product's)

    port = free_udp_port()
    t0 = time.monotonic()
    with mixed_fleet() as (sitl, urls, observers, emit), \
            MockFleet(emit, speedup=1.0, gcs=("127.0.0.1", port)) as targets:
        proc, journal = launch(tmp_path, "run", scenario_doc(targets), urls, port)
        try:
            wait_journal(proc, journal, lambda j: altitudes(j).get("p3", 0.0) > 8.0, READY_S + 60)
            sitl[3].kill()
            killed_at = max(r["t"] for r in records(journal))
            out, err = proc.communicate(timeout=MAX_DURATION_S + LANDING_S)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 1, err
    assert "vehicle p3 (link lost)" in err and "not caught" not in err, err
    summary = json.loads(out)
    recs = records(journal)
    assert all(t["caught_by"] for t in summary["targets"]), summary["targets"]
    assert {v["id"]: (v["home_time"] is not None, v["lost"]) for v in summary["vehicles"]} == {
        "c1": (True, False), "p2": (True, False), "p3": (False, True)}, summary["vehicles"]
    plans_before = [r for r in recs if r["event"] == "plan" and r["t"] <= killed_at]
    had = {x["target"] for r in plans_before[-1]["routes"] if r["vehicle"] == "p3" for x in r["visits"]}
    assert had, "p3 had nothing to catch when it was killed"
    assert [r["vehicle"] for r in recs if r["event"] == "link_lost"] == ["p3"]
    assert any("link to p3 lost" in why for rp in summary["replans"] for why in rp["reasons"])
    taken = {t["id"]: t["caught_by"] for t in summary["targets"] if t["id"] in had}
    assert any(by in ("c1", "p2") for by in taken.values()), taken      # the others took its targets
    print(json.dumps({"makespan_planned": summary["makespan_planned"],
                      "makespan_realised": summary["makespan_realised"], "p3_had": sorted(had), "taken": taken,
                      "wall_s": round(time.monotonic() - t0, 1)}))


def scenario_doc_static() -> dict:
    """The emitters' own scenario: the targets (A turning) and one idle mock vehicle off the copters' sysids."""
    return {"name": "emit", "origin": {"lat": HOME.lat, "lon": HOME.lon, "alt": HOME.alt},
            "vehicles": [{"id": "idle", "sysid": 250, "speed": 8.0, "start": [0, 0]}], "targets": TARGETS,
            "sim": {"seed": 1, "targets": {**{t["id"]: {"rate_hz": 2, "noise_m": 0.3} for t in TARGETS},
                                           "A": {"rate_hz": 2, "noise_m": 0.3, "legs": TURN}}}}
