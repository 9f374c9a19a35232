"""Recorded tracks: CSV and .tlog written with the csv module / pymavlink, read back as reports."""
from __future__ import annotations

import csv
import math
import struct

import numpy as np
import pymap3d
import pytest

from mtsp_mav.core.geodesy import Origin
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.core.scenario import scenario_from_dict
from mtsp_mav.adapters.track_files import TrackFileError, read_tlog, read_tracks, read_tracks_csv, write_tlog

ORIGIN = Origin(47.397742, 8.545594, 488.0)
T0 = 1_700_000_000.0   # Unix seconds of the log's first message


def _write_csv(path, header, rows):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def _enu(lat, lon):
    e, n, _ = pymap3d.geodetic2enu(lat, lon, ORIGIN.alt, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
    return float(e), float(n)


def _scenario(**extra):
    doc = {"name": "s", "origin": {"lat": ORIGIN.lat, "lon": ORIGIN.lon, "alt": ORIGIN.alt},
           "vehicles": [{"id": "v", "speed": 10.0}],
           "targets": [{"id": "a", "position": [0.0, 0.0], "sysid": 101},
                       {"id": "b", "position": [50.0, 0.0], "sysid": 102}]}
    doc.update(extra)
    return scenario_from_dict(doc)


def test_csv_lat_lon_round_trip_sorted_with_velocity(tmp_path):
    rng = np.random.default_rng(0)
    rows, truth = [], {}
    for i in range(40):
        t = float(rng.uniform(0, 100))
        tgt = "a" if i % 2 else "b"
        lat, lon = ORIGIN.lat + float(rng.uniform(-0.01, 0.01)), ORIGIN.lon + float(rng.uniform(-0.01, 0.01))
        vel = (repr(float(rng.normal())), repr(float(rng.normal()))) if i % 3 else ("", "")
        rows.append([repr(t), tgt, repr(lat), repr(lon), *vel])
        truth[(t, tgt)] = (_enu(lat, lon), vel)
    path = _write_csv(tmp_path / "tracks.csv", ["time", "target", "lat", "lon", "vel_east", "vel_north"], rows)
    reports = read_tracks_csv(path, ORIGIN, {"a": 101})
    assert [r.t_s for r in reports] == sorted(r.t_s for r in reports) and len(reports) == 40
    for r in reports:
        (e, n), vel = truth[(r.t_s, r.target)]
        assert abs(r.east_m - e) < 1e-3 and abs(r.north_m - n) < 1e-3
        assert (r.vel_east_mps, r.vel_north_mps) == ((float(vel[0]), float(vel[1])) if vel[0] else (None, None))
        assert r.source == "csv" and r.sysid == (101 if r.target == "a" else 0)


@pytest.mark.parametrize("sep", [";", "\t"])
def test_csv_separated_by_semicolons_or_tabs_reads_as_with_commas(tmp_path, sep):
    # spreadsheets in locales whose decimal mark is a comma write ";" between columns
    rows = [["time", "target", "east", "north"], ["0", "a", "1.5", "-2"], ["0.5", "b", "3", "4"]]
    (tmp_path / "comma.csv").write_text("".join(",".join(r) + "\n" for r in rows))
    (tmp_path / "other.csv").write_text("".join(sep.join(r) + "\n" for r in rows))
    other = read_tracks_csv(tmp_path / "other.csv")
    assert other == read_tracks_csv(tmp_path / "comma.csv")
    assert [(r.target, r.t_s, r.east_m, r.north_m) for r in other] == [("a", 0.0, 1.5, -2.0), ("b", 0.5, 3.0, 4.0)]


def test_csv_with_decimal_commas_names_the_cell(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time;target;east;north\n0;a;1,5;2\n")
    with pytest.raises(TrackFileError, match=r"t\.csv: line 2: column 'east': not a number \('1,5'\)"):
        read_tracks_csv(path)


def test_empty_csv_says_it_is_empty(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("")
    with pytest.raises(TrackFileError, match="empty file"):
        read_tracks_csv(path)


def test_csv_local_frame_and_scenario_dispatch(tmp_path):
    path = _write_csv(tmp_path / "t.csv", [" Time", "target", "east", "north", "ve", "vn"],
                      [["2", "b", "5", "6", "", ""], ["1", "a", "1.5", "-2", "0.5", "0"], []])
    reports = read_tracks(path, _scenario())
    assert [(r.target, r.t_s, r.east_m, r.north_m, r.vel_east_mps, r.sysid) for r in reports] == [
        ("a", 1.0, 1.5, -2.0, 0.5, 101), ("b", 2.0, 5.0, 6.0, None, 102)]
    assert [(r.east_m, r.sysid) for r in read_tracks_csv(path)] == [(1.5, 0), (5.0, 0)]   # no origin needed


@pytest.mark.parametrize("header, rows, match", [
    (["time", "target", "lat", "lon"], [["0", "a", "47.4", "8.5"], ["1", "a", "x", "8.5"]],
     r"t\.csv: line 3: column 'lat': not a number \('x'\)"),
    (["time", "target", "east", "north"], [["0", "a", "1", "2"], ["nan", "a", "1", "2"]],
     r"line 3: column 'time': not a finite number \('nan'\)"),
    (["time", "target", "east", "north"], [["0", "a", "-inf", "2"]], r"line 2: column 'east': not a finite number \('-inf'\)"),
    (["time", "target", "lat", "lon"], [["0", "a", "91", "8.5"]], r"line 2: column 'lat': 91 is out of range"),
    (["time", "target", "east", "north"], [["0", "a", "1"]], r"line 2: 3 columns, the header has 4"),
    (["time", "target", "east", "north"], [["0", " ", "1", "2"]], r"line 2: column 'target': empty"),
    (["time", "target", "east", "north", "ve", "vn"], [["0", "a", "1", "2", "1", ""]],
     r"line 2: column 'vn': not a number"),
    (["time", "who", "east", "north"], [["0", "a", "1", "2"]], r"line 1: header has no 'target' column"),
    (["time", "target", "x", "y"], [["0", "a", "1", "2"]], r"line 1: header needs"),
    (["time", "target", "east", "north"], [], r"no track rows"),
])
def test_csv_bad_rows_are_one_line_errors(tmp_path, header, rows, match):
    path = _write_csv(tmp_path / "t.csv", header, rows)
    with pytest.raises(TrackFileError, match=match) as info:
        read_tracks_csv(path, ORIGIN)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_csv_lat_lon_without_origin_and_missing_file(tmp_path):
    path = _write_csv(tmp_path / "g.csv", ["time", "target", "lat", "lon"], [["0", "a", "47.4", "8.5"]])
    with pytest.raises(TrackFileError, match="need the scenario's origin"):
        read_tracks_csv(path, None)
    with pytest.raises(TrackFileError, match="cannot read track file"):
        read_tracks_csv(tmp_path / "missing.csv", ORIGIN)
    with pytest.raises(TrackFileError, match="need the scenario's origin"):
        read_tracks(path, _scenario(origin=None))
    other = _write_csv(tmp_path / "o.csv", ["time", "target", "east", "north"], [["0", "zz", "1", "2"]])
    with pytest.raises(TrackFileError, match="target 'zz' is not in scenario s"):
        read_tracks(other, _scenario())
    with pytest.raises(TrackFileError, match="unknown track file type .txt"):
        read_tracks(tmp_path / "x.txt", _scenario())


def _geo(e, n):
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
    return int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))


def _adsb(e, n, icao, ve=3.0, vn=4.0, flags=None):
    lat7, lon7 = _geo(e, n)
    hdg = int(round(math.degrees(math.atan2(ve, vn)) % 360 * 100))
    flags = flags if flags is not None else (M.ADSB_FLAGS_VALID_COORDS | M.ADSB_FLAGS_VALID_HEADING
                                             | M.ADSB_FLAGS_VALID_VELOCITY)
    return M.MAVLink_adsb_vehicle_message(icao, lat7, lon7, M.ADSB_ALTITUDE_TYPE_GEOMETRIC, 0, hdg,
                                          int(round(math.hypot(ve, vn) * 100)), 0, b"T", 0, 1, flags, 0)


def _gpi(e, n, ve=1.0, vn=-2.0):
    lat7, lon7 = _geo(e, n)
    return M.MAVLink_global_position_int_message(0, lat7, lon7, 0, 0, int(vn * 100), int(ve * 100), 0, 65535)


def _follow(e, n):
    lat7, lon7 = _geo(e, n)
    return M.MAVLink_follow_target_message(0, 1 | 2, lat7, lon7, 0.0, [0.5, -0.25, 0.0], [0.0] * 3,
                                           [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, 0)


def test_tlog_round_trip(tmp_path):
    path = tmp_path / "flight.tlog"
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3)
    msgs = [(T0, 1, hb),                                       # the vehicle: sets t = 0, not a target
            (T0 + 0.5, 101, _gpi(10.0, 20.0)),
            (T0 + 1.25, 102, _adsb(-30.0, 5.0, icao=0xABCDEF)),
            (T0 + 1.0, 101, _follow(11.0, 21.0)),               # out of order in the file: sorted on read
            (T0 + 2.0, 7, _adsb(100.0, 100.0, icao=0x123456)),  # unmapped sysid but mapped ICAO
            (T0 + 3.0, 9, _gpi(0.0, 0.0)),                      # unknown sysid: ignored
            (T0 + 4.0, 101, _adsb(1.0, 1.0, 0, flags=0))]       # no valid coordinates: ignored
    assert write_tlog(path, msgs) == len(msgs)
    reports = read_tlog(path, ORIGIN, {101: "a", 102: "b"}, icao_targets={0x123456: "c"})
    got = [(r.target, r.sysid, r.t_s, r.source) for r in reports]
    assert got == [("a", 101, 0.5, "GLOBAL_POSITION_INT"), ("a", 101, 1.0, "FOLLOW_TARGET"),
                   ("b", 102, 1.25, "ADSB_VEHICLE"), ("c", 7, 2.0, "ADSB_VEHICLE")]
    for r, (_, _, m) in zip(reports, [msgs[1], msgs[3], msgs[2], msgs[4]]):
        e, n = _enu(m.lat / 1e7, m.lon / 1e7)           # what was written, through pymap3d
        assert abs(r.east_m - e) < 1e-3 and abs(r.north_m - n) < 1e-3
    assert (reports[0].vel_east_mps, reports[0].vel_north_mps) == pytest.approx((1.0, -2.0))
    assert (reports[1].vel_east_mps, reports[1].vel_north_mps) == pytest.approx((-0.25, 0.5))
    assert (reports[2].vel_east_mps, reports[2].vel_north_mps) == pytest.approx((3.0, 4.0), abs=0.01)
    absolute = read_tlog(path, ORIGIN, {101: "a"}, t0=0.0)
    assert absolute[0].t_s == pytest.approx(T0 + 0.5, abs=1e-6)


def test_tlog_via_scenario_truncated_and_bad(tmp_path):
    path = tmp_path / "f.tlog"
    write_tlog(path, [(T0 + i, 101, _gpi(float(i), 0.0)) for i in range(5)])
    data = path.read_bytes()
    (tmp_path / "cut.tlog").write_bytes(data[:-7])               # killed mid-message
    reports = read_tracks(tmp_path / "cut.tlog", _scenario())
    assert [r.t_s for r in reports] == [0.0, 1.0, 2.0, 3.0] and {r.target for r in reports} == {"a"}
    with pytest.raises(TrackFileError, match="no usable .* from target sysids \\(5=x\\)"):
        read_tlog(path, ORIGIN, {5: "x"})
    with pytest.raises(TrackFileError, match="need the scenario's origin"):
        read_tlog(path, None, {101: "a"})
    with pytest.raises(TrackFileError, match="no such file"):
        read_tlog(tmp_path / "none.tlog", ORIGIN, {101: "a"})
    (tmp_path / "junk.tlog").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(TrackFileError, match="junk.tlog: "):
        read_tlog(tmp_path / "junk.tlog", ORIGIN, {101: "a"})


def test_tlog_adsb_latitudes_off_the_globe_are_not_targets(tmp_path):
    """Issue 17: ADS-B latitudes of +-214 deg were taken as targets 1,436 km and 3,598 km away."""
    path = tmp_path / "adsb.tlog"
    good = _adsb(5.0, 6.0, icao=0xABCDEF)
    north, south = _adsb(5.0, 6.0, icao=0xABCDEF), _adsb(5.0, 6.0, icao=0xABCDEF)
    north.lat, south.lat = 2140000000, -2140000000
    far = _adsb(2.0e6, 0.0, icao=0xABCDEF)                  # on the globe, but 2,000 km out
    write_tlog(path, [(T0, 102, good), (T0 + 1, 102, north), (T0 + 2, 102, south), (T0 + 3, 102, far)])
    reports = read_tlog(path, ORIGIN, {102: "b"})
    assert [(r.t_s, round(r.east_m, 1), round(r.north_m, 1)) for r in reports] == [(0.0, 5.0, 6.0)]   # degE7: cm


def test_tlog_cut_off_in_a_new_message_type_under_a_bin_directory(tmp_path):
    """A log whose last frame, cut off, is the first of its type (a HEARTBEAT after the targets'
    positions) gave a traceback from pymavlink's index; a log in a directory named bin was executed
    as a program. Both read up to the last whole frame, as written."""
    hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3)
    written = [(T0 + i, 101, _gpi(float(i), 2.0 * i)) for i in range(4)]
    (tmp_path / "bin").mkdir()
    for path in (tmp_path / "cut.tlog", tmp_path / "bin" / "f.tlog"):
        write_tlog(path, [*written, (T0 + 5, 1, hb)])
        path.write_bytes(path.read_bytes()[:-3])
        path.chmod(0o755)
        reports = read_tlog(path, ORIGIN, {101: "a"})
        assert [r.t_s for r in reports] == [0.0, 1.0, 2.0, 3.0]
        for r, (_, _, m) in zip(reports, written):
            e, n = _enu(m.lat / 1e7, m.lon / 1e7)
            assert abs(r.east_m - e) < 1e-3 and abs(r.north_m - n) < 1e-3


def test_tlog_frames_after_garbage_and_in_mavlink_1(tmp_path):
    """Bytes that are no frame (before the first, between two) are skipped to the next whole frame;
    MAVLink 1 frames read as MAVLink 2 ones do."""
    from pymavlink.dialects.v10 import ardupilotmega as M1
    v1 = M1.MAVLink(None, srcSystem=101, srcComponent=1)
    path = tmp_path / "g.tlog"
    write_tlog(path, [(T0 + i, 101, _gpi(float(i), 0.0)) for i in range(3)])
    frames = path.read_bytes()
    one = M1.MAVLink_global_position_int_message(0, *_geo(7.0, 0.0), 0, 0, 0, 0, 0, 65535).pack(v1)
    step = len(frames) // 3
    path.write_bytes(b"\xfd\x09garbage\xfe" + frames[:step] + bytes(range(250, 256)) * 3 + frames[step:]
                     + struct.pack(">Q", int((T0 + 7) * 1e6)) + one)
    reports = read_tlog(path, ORIGIN, {101: "a"})
    assert [(r.t_s, round(r.east_m, 1)) for r in reports] == [(0.0, 0.0), (1.0, 1.0), (2.0, 2.0), (7.0, 7.0)]


@pytest.mark.parametrize("bad, words", [("x" * 65, "at most 64 characters"), ("a\x1b[31mb", "control character")])
def test_csv_target_ids_the_scenario_would_refuse(tmp_path, bad, words):
    """A replay plans for a target it has never heard of, so its id must be one a scenario could have:
    a 65-character id or one with a control character stopped the replay mid-mission (a pydantic
    ValidationError at the next re-plan, every target abandoned); now the file is refused, naming the cell."""
    from mtsp_mav.core.scenario import ScenarioError
    doc = {"name": "s", "vehicles": [{"id": "v", "speed": 10.0}], "targets": [{"id": bad, "position": [0.0, 0.0]}]}
    with pytest.raises(ScenarioError, match=words):
        scenario_from_dict(doc)
    path = _write_csv(tmp_path / "t.csv", ["time", "target", "east", "north"], [["0", "a", "1", "2"], ["1", bad, "1", "2"]])
    with pytest.raises(TrackFileError, match=f"t.csv: line 3: column 'target': .*{words}") as info:
        read_tracks(path, _scenario(), allow_new=True)
    assert "\n" not in str(info.value)
