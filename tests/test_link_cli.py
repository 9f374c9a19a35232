"""`mtsp-mav upload` / `download` against mock autopilots over real UDP: files written by export.py
go up, come back down, and match what the vehicle really stores; bad input is one line, exit 2."""
import dataclasses
import json

import pytest

from mtsp_mav.app.cli import main
from mtsp_mav.core.export import home_item, plan_dumps, plan_loads, wpl_dumps, wpl_loads
from mtsp_mav.adapters.link.mission_client import same_items
from mtsp_mav.core.mission import Mission, MissionItem, mavlink_fields
from sitl_mocks.fleet import MockFleet

from link_helpers import ardupilot_and_px4, sample_items

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

SCENARIO = ardupilot_and_px4("cli-link-test")
HOME = (473977420, 85455940, 488.0)


def mission(autopilot: str, n: int) -> Mission:
    raw = sample_items(n)
    items = [MissionItem(i, d["frame"], d["command"], 0, 1, d["param1"], d["param2"], d["param3"], d["param4"],
                         d["x"], d["y"], d["z"]) for i, d in enumerate(raw)]
    if autopilot == "ardupilot":
        items[0] = home_item(*HOME)
    else:
        items = [dataclasses.replace(it, seq=i) for i, it in enumerate(items[1:])]
    return Mission("v", None, autopilot, tuple(items), (), 0, *HOME, 30.0, 10.0)


def fields(items, sysid):
    return [mavlink_fields(it, sysid) for it in items]


def stored(fleet, vid):
    return [dataclasses.asdict(i) for i in fleet.stored_items(vid)]


def conn(fleet, vid, *extra):
    return ["--connect", fleet.endpoints[vid].url, "--sysid", str(fleet.endpoints[vid].sysid), *extra]


def one_line_error(capsys):
    captured = capsys.readouterr()
    assert captured.err.startswith("mtsp-mav: error: ") and captured.err.count("\n") == 1, captured.err
    assert "Traceback" not in captured.err
    return captured.err


@pytest.fixture(scope="module")
def fleet():
    with MockFleet(SCENARIO, speedup=1.0, seed=3) as f:
        yield f


def test_plan_file_up_and_down_ardupilot(fleet, tmp_path, capsys):
    m = mission("ardupilot", 25)
    src = tmp_path / "ap.plan"
    src.write_text(plan_dumps(m))
    assert main(["upload", str(src), *conn(fleet, "ap")]) == 0
    line = capsys.readouterr().out
    assert line.count("\n") == 1 and "25 items" in line and "verified by download" in line and "opaque id 0x" in line
    sent = fields(m.items, 1)
    assert same_items(sent, stored(fleet, "ap"), "ardupilot")            # the vehicle's own truth

    out = tmp_path / "back.plan"
    assert main(["download", *conn(fleet, "ap"), "--out", str(out)]) == 0
    assert "25 items" in capsys.readouterr().out
    back = plan_loads(out.read_text())
    assert back.autopilot == "ardupilot"
    assert same_items(sent, fields(back.items, 1), "ardupilot")


def test_waypoints_file_up_and_down_px4(fleet, tmp_path, capsys):
    m = mission("px4", 30)
    src = tmp_path / "px.waypoints"
    src.write_text(wpl_dumps(m))                     # row 0 is the home row; not a PX4 mission item
    assert main(["upload", str(src), *conn(fleet, "px"), "--no-verify"]) == 0
    line = capsys.readouterr().out
    assert "29 items" in line and "verified" not in line
    sent = fields(m.items, 2)
    assert same_items(sent, stored(fleet, "px"), "px4")

    out = tmp_path / "back.waypoints"
    assert main(["download", *conn(fleet, "px"), "--out", str(out)]) == 0
    capsys.readouterr()
    back = wpl_loads(out.read_text(), "px4")
    assert same_items(sent, fields(back.items, 2), "px4")
    assert not list(tmp_path.glob(".*.tmp"))          # written atomically, no leftovers


def test_verify_waits_out_a_vehicle_still_reporting_the_replaced_mission(fleet, tmp_path, capsys):
    """PX4 SITL once answered the download right after an accepted upload with the mission the upload
    replaced; the check by download asks again instead of calling the upload a failure."""
    old, new = mission("px4", 5), mission("px4", 9)
    (tmp_path / "old.plan").write_text(plan_dumps(old))
    (tmp_path / "new.plan").write_text(plan_dumps(new))
    assert main(["upload", str(tmp_path / "old.plan"), *conn(fleet, "px"), "--no-verify"]) == 0
    fleet.answer_stale_downloads("px", 2)
    capsys.readouterr()
    assert main(["upload", str(tmp_path / "new.plan"), *conn(fleet, "px")]) == 0
    line = capsys.readouterr().out
    assert "8 items" in line and "verified by download" in line
    assert same_items(fields(new.items, 2), stored(fleet, "px"), "px4")
    log = fleet.vehicles["px"].sim.mission.log
    assert sum("replaced mission" in line for line in log) == 2   # both stale answers were met and asked past


def test_verify_fails_on_a_vehicle_that_keeps_the_replaced_mission(fleet, tmp_path, capsys):
    from mtsp_mav.adapters.link.mission_client import SETTLE_DOWNLOADS
    old, new = mission("px4", 4), mission("px4", 7)
    (tmp_path / "old.plan").write_text(plan_dumps(old))
    (tmp_path / "new.plan").write_text(plan_dumps(new))
    assert main(["upload", str(tmp_path / "old.plan"), *conn(fleet, "px"), "--no-verify"]) == 0
    fleet.answer_stale_downloads("px", SETTLE_DOWNLOADS)   # every check sees the old mission
    capsys.readouterr()
    assert main(["upload", str(tmp_path / "new.plan"), *conn(fleet, "px")]) == 2
    assert "uploaded, but the mission downloaded back differs" in one_line_error(capsys)


def test_waypoints_file_to_ardupilot_keeps_home_row(fleet, tmp_path, capsys):
    m = mission("ardupilot", 12)
    src = tmp_path / "ap.waypoints"
    src.write_text(wpl_dumps(m))
    assert main(["upload", str(src), *conn(fleet, "ap")]) == 0
    assert "12 items" in capsys.readouterr().out
    assert same_items(fields(m.items, 1), stored(fleet, "ap"), "ardupilot")


def _bad_cases(tmp_path, fleet):
    good = tmp_path / "good.plan"
    good.write_text(plan_dumps(mission("ardupilot", 6)))
    px = tmp_path / "px.plan"
    px.write_text(plan_dumps(mission("px4", 6)))
    broken = tmp_path / "broken.plan"
    broken.write_text("{not json")
    short = tmp_path / "short.waypoints"
    short.write_text("QGC WPL 110\n0\t1\t0\t16\n")
    rally = tmp_path / "rally.plan"     # QGC writes rally points as [lat, lon, alt above home]
    rally.write_text(json.dumps({**json.loads(plan_dumps(mission("ardupilot", 6))),
                                 "rallyPoints": {"version": 2, "points": [[47.398, 8.546, 30.0]]}}))
    badkey = tmp_path / "key.bin"
    badkey.write_bytes(b"too short")
    return {
        "missing file": (["upload", str(tmp_path / "nope.plan"), *conn(fleet, "ap")], "nope.plan: cannot read"),
        "invalid json": (["upload", str(broken), *conn(fleet, "ap")], "not valid JSON"),
        "invalid wpl": (["upload", str(short), *conn(fleet, "ap")], "line 2: 4 fields, expected 12"),
        "unknown suffix": (["upload", str(tmp_path / "m.txt"), *conn(fleet, "ap")], "expected .plan or .waypoints"),
        "bad url": (["upload", str(good), "--connect", "udpout:127.0.0.1:notaport", "--sysid", "1"], "--connect"),
        "not a url": (["download", "--connect", str(good), "--sysid", "1", "--out", str(tmp_path / "o.plan")],
                      "not a connection URL"),
        "sysid 0": (["upload", str(good), "--connect", fleet.endpoints["ap"].url, "--sysid", "0"], "--sysid"),
        "no heartbeat": (["upload", str(good), "--connect", fleet.endpoints["ap"].url, "--sysid", "7",
                          "--timeout", "1.5"], "no heartbeat from sysid 7 within 1.5 s (heard sysid 1 instead)"),
        "dialect mismatch": (["upload", str(px), *conn(fleet, "ap")], "a px4 plan, but sysid 1 is ardupilot"),
        "bad key": (["upload", str(good), *conn(fleet, "ap"), "--signing-key", str(badkey)], "--signing-key"),
        "rally points": (["upload", str(rally), *conn(fleet, "ap")], "rallyPoints: rally points are not supported"),
        "bad out suffix": (["download", *conn(fleet, "ap"), "--out", str(tmp_path / "x.json")], "must end in .plan"),
        "out dir missing": (["download", *conn(fleet, "ap"), "--out", str(tmp_path / "no" / "x.plan")],
                            "does not exist"),
        "out name too long": (["download", *conn(fleet, "ap"), "--out", str(tmp_path / ("a" * 260 + ".plan"))],
                              "File name too long"),    # the OS's ENAMETOOLONG; is_dir raised it as a traceback
        "out dir name too long": (["download", *conn(fleet, "ap"), "--out", str(tmp_path / ("d" * 260) / "x.plan")],
                                  "File name too long"),
    }


BAD = ["missing file", "invalid json", "invalid wpl", "unknown suffix", "bad url", "not a url", "sysid 0",
       "no heartbeat", "dialect mismatch", "bad key", "rally points", "bad out suffix", "out dir missing",
       "out name too long", "out dir name too long"]


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_exit_2(fleet, tmp_path, capsys, case):
    before = stored(fleet, "ap")
    argv, message = _bad_cases(tmp_path, fleet)[case]
    assert main(argv) == 2
    assert message in one_line_error(capsys)
    assert stored(fleet, "ap") == before                  # nothing reached the vehicle
    assert not (tmp_path / "o.plan").exists()


def test_refused_upload_exit_2_and_old_mission_kept(fleet, tmp_path, capsys):
    first, second = tmp_path / "a.plan", tmp_path / "b.plan"
    first.write_text(plan_dumps(mission("ardupilot", 8)))
    second.write_text(plan_dumps(mission("ardupilot", 14)))
    assert main(["upload", str(first), *conn(fleet, "ap"), "--no-verify"]) == 0
    capsys.readouterr()
    kept = stored(fleet, "ap")
    fleet.reject_next_upload("ap", 14)   # MAV_MISSION_DENIED (a lone NO_SPACE is retried)
    assert main(["upload", str(second), *conn(fleet, "ap")]) == 2
    err = one_line_error(capsys)
    assert "refused: MAV_MISSION_DENIED" in err and "sysid 1" in err
    assert stored(fleet, "ap") == kept


def test_signed_upload_with_key_from_environment(tmp_path, capsys, monkeypatch):
    key = bytes(range(100, 132))
    with MockFleet(SCENARIO, speedup=1.0, seed=4, signing_keys={"ap": key}) as fleet:
        src = tmp_path / "ap.plan"
        m = mission("ardupilot", 10)
        src.write_text(plan_dumps(m))
        monkeypatch.setenv("MTSP_MAV_SIGNING_KEY", key.hex())
        assert main(["upload", str(src), *conn(fleet, "ap"), "--gcs-sysid", "250", "--gcs-compid", "191"]) == 0
        assert "verified by download" in capsys.readouterr().out
        assert same_items(fields(m.items, 1), stored(fleet, "ap"), "ardupilot")


class _HeartbeatOnly:
    """A vehicle that heartbeats (ArduPilot, sysid 1) on a UDP port and answers nothing else, in a
    thread of its own (the CLI runs its own event loop): raw sockets and pymavlink's encoder only."""

    def __init__(self) -> None:
        import socket
        import threading
        from mtsp_mav.adapters.link.connection import mavlink as M
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
        self.hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 0, 3, 3)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)

    def _serve(self) -> None:
        peer = None
        while not self.stop.is_set():
            try:
                _, peer = self.sock.recvfrom(4096)
            except OSError:
                pass
            if peer is not None:
                self.sock.sendto(self.hb.pack(self.mav), peer)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(2.0)
        self.sock.close()


def test_upload_to_a_vehicle_that_never_answers_names_the_transfer_timeout(tmp_path, capsys, monkeypatch):
    """The mission client's own timeout (a MissionTimeout is a TimeoutError) is what the operator is
    told, not the command's overall cap: that said 'gave up after 190 s' 35 s after the start."""
    import functools
    import time
    from mtsp_mav.adapters.link.mission_client import Timeouts, upload
    from mtsp_mav.app import cli_link
    short = Timeouts(step_s=0.3, item_s=0.05, retries=2, patience=4, adaptive=False, bound_s=1.0, per_item_s=0.1)
    monkeypatch.setattr(cli_link, "upload", functools.partial(upload, timeouts=short))
    src = tmp_path / "ap.plan"
    src.write_text(plan_dumps(mission("ardupilot", 6)))
    with _HeartbeatOnly() as peer:
        t0 = time.monotonic()
        assert main(["upload", str(src), "--connect", f"udpout:127.0.0.1:{peer.port}", "--sysid", "1",
                     "--timeout", "5"]) == 2
        took = time.monotonic() - t0
    err = one_line_error(capsys)
    assert "vehicle sysid 1: mission upload" in err and "gave up after" not in err, err
    assert took < short.transfer_bound_s(6) + 5.0


def test_an_empty_px4_mission_downloaded_goes_back_up_as_the_protocols_clear(fleet, tmp_path, capsys):
    """A PX4 file with no items (QGC's empty plan; what `download` writes for a cleared PX4) is
    MISSION_COUNT 0: the vehicle's mission is cleared, as an ArduPilot file with only its home row
    leaves ArduPilot with only its home. It was refused, 'mission has no items'."""
    full = tmp_path / "full.plan"
    full.write_text(plan_dumps(mission("px4", 9)))
    assert main(["upload", str(full), *conn(fleet, "px"), "--no-verify"]) == 0
    empty = mission("px4", 9)
    empty = dataclasses.replace(empty, items=())
    for name, text in (("empty.plan", plan_dumps(empty)), ("empty.waypoints", wpl_dumps(empty))):
        assert main(["upload", str(full), *conn(fleet, "px"), "--no-verify"]) == 0
        assert len(stored(fleet, "px")) == 8
        (tmp_path / name).write_text(text)
        capsys.readouterr()
        assert main(["upload", str(tmp_path / name), *conn(fleet, "px")]) == 0, capsys.readouterr().err
        assert "0 items" in capsys.readouterr().out
        assert stored(fleet, "px") == []                     # the vehicle's own truth
    out = tmp_path / "back.waypoints"
    assert main(["download", *conn(fleet, "px"), "--out", str(out)]) == 0
    assert main(["upload", str(out), *conn(fleet, "px")]) == 0
    capsys.readouterr()


PX4_WAYPOINT_FIRST = ("QGC WPL 110\n"
                      "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
                      "1\t0\t2\t178\t1\t5\t-1\t0\t0\t0\t0\t1\n"
                      "2\t0\t3\t16\t0\t0\t0\tnan\t47.3985\t8.5462\t30\t1\n"
                      "3\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t30\t1\n"
                      "4\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t1\n")


def test_a_px4_waypoints_file_is_not_held_to_ardupilots_takeoff_rule(fleet, tmp_path, capsys):
    """A .waypoints file does not say its autopilot; before connecting it was checked as ArduPilot's
    and a PX4 mission with a waypoint before its takeoff was refused ('ArduPilot needs the takeoff at
    item 1'). PX4 gets it (pymavlink's loader is the reading of the file); ArduPilot still refuses it."""
    from pymavlink import mavwp
    src = tmp_path / "px.waypoints"
    src.write_text(PX4_WAYPOINT_FIRST)
    assert main(["upload", str(src), *conn(fleet, "px")]) == 0, capsys.readouterr().err
    assert "4 items" in capsys.readouterr().out
    loader = mavwp.MAVWPLoader()
    loader.load(str(src))
    rows = [loader.wp(i) for i in range(1, loader.count())]          # row 0 is the home
    got = stored(fleet, "px")
    assert [(g["command"], g["x"], g["y"]) for g in got] == \
        [(w.command, round(w.x * 1e7), round(w.y * 1e7)) for w in rows]
    before = stored(fleet, "ap")
    assert main(["upload", str(src), *conn(fleet, "ap")]) == 2
    assert "item 3 (NAV_TAKEOFF): ArduPilot starts a mission on the ground only with its takeoff" in one_line_error(capsys)
    assert stored(fleet, "ap") == before
