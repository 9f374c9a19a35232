"""Target reports that cannot be positions (no GPS fix, out of range) are no reports, live and from .tlog."""
from __future__ import annotations

import math

import pymap3d
import pytest

from mtsp_mav.core.geodesy import Origin
from mtsp_mav.adapters.link.connection import mavlink as M
from mtsp_mav.adapters.link.station import GroundStation, target_report
from mtsp_mav.adapters.track_files import TrackFileError, read_tlog, write_tlog

ORIGIN = Origin(47.397742, 8.545594, 488.0)
T0 = 1_700_000_000.0


def _geo(e: float, n: float) -> tuple[int, int]:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
    return int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))


def _gpi(lat7: int, lon7: int) -> M.MAVLink_global_position_int_message:
    return M.MAVLink_global_position_int_message(0, lat7, lon7, 0, 0, 100, 200, 0, 65535)


def _gps_raw(fix_type: int) -> M.MAVLink_gps_raw_int_message:
    return M.MAVLink_gps_raw_int_message(0, fix_type, 0, 0, 0, 65535, 65535, 65535, 65535, 0)


def _adsb(lat7: int, lon7: int) -> M.MAVLink_adsb_vehicle_message:
    return M.MAVLink_adsb_vehicle_message(1, lat7, lon7, 0, 0, 0, 0, 0, b"T", 0, 1, M.ADSB_FLAGS_VALID_COORDS, 0)


def _follow(lat7: int, lon7: int, vel: list[float]) -> M.MAVLink_follow_target_message:
    return M.MAVLink_follow_target_message(0, 1 | 2, lat7, lon7, 0.0, vel, [0.0] * 3, [1.0, 0.0, 0.0, 0.0],
                                           [0.0] * 3, [0.0] * 3, 0)


IMPOSSIBLE = [(0, 0), (900_000_001, 10), (10, 1_800_000_001), (-900_000_001, 0), (10, -1_800_000_001)]


@pytest.mark.parametrize("lat7,lon7", IMPOSSIBLE)
@pytest.mark.parametrize("make", [_gpi, _adsb, lambda a, b: _follow(a, b, [0.0, 0.0, 0.0])])
def test_impossible_coordinates_are_no_report(make, lat7, lon7):
    msg = make(lat7, lon7)
    assert target_report("T", 50, msg.get_type(), msg, ORIGIN, 1.0) is None


def test_gps_raw_fix_type_below_3d_is_no_report_and_nan_velocity_is_dropped():
    lat7, lon7 = _geo(30.0, 40.0)
    msg = _gpi(lat7, lon7)
    for fix in (M.GPS_FIX_TYPE_NO_GPS, M.GPS_FIX_TYPE_NO_FIX, M.GPS_FIX_TYPE_2D_FIX):
        assert target_report("T", 50, "GLOBAL_POSITION_INT", msg, ORIGIN, 1.0, fix) is None
    for fix in (None, M.GPS_FIX_TYPE_3D_FIX, M.GPS_FIX_TYPE_RTK_FIXED):
        r = target_report("T", 50, "GLOBAL_POSITION_INT", msg, ORIGIN, 1.0, fix)
        assert r is not None and r.east_m == pytest.approx(30.0, abs=0.02) and r.north_m == pytest.approx(40.0, abs=0.02)
    nan = target_report("T", 50, "FOLLOW_TARGET", _follow(lat7, lon7, [math.nan, 1.0, 0.0]), ORIGIN, 1.0)
    assert nan is not None and nan.vel_east_mps is None and nan.vel_north_mps is None


def _decoded(sysid: int, msg):
    """The message as it arrives: packed by a peer with `sysid`, parsed by pymavlink."""
    return M.MAVLink(None).decode(bytearray(msg.pack(M.MAVLink(None, srcSystem=sysid, srcComponent=1))))


def test_station_ignores_no_fix_target_reports():
    gs = GroundStation([], origin=ORIGIN, target_sysids={50: "T"}, clock=lambda: 2.0)
    good = _geo(5.0, 6.0)
    for msg in (_gpi(0, 0), _gps_raw(M.GPS_FIX_TYPE_NO_FIX), _gpi(*good), _gps_raw(M.GPS_FIX_TYPE_3D_FIX),
                _gpi(*good), _gpi(0, 0)):
        gs._on_message(None, _decoded(50, msg))
    got = []
    while not gs.target_reports.empty():
        got.append(gs.target_reports.get_nowait())
    assert len(got) == 1 and got[0].east_m == pytest.approx(5.0, abs=0.02)
    assert gs.last_report["T"] == got[0]


def test_tlog_no_fix_reports_dropped_and_all_no_fix_is_an_error(tmp_path):
    a, b = _geo(10.0, 0.0), _geo(20.0, 0.0)
    path = tmp_path / "f.tlog"
    write_tlog(path, [(T0, 101, _gpi(0, 0)), (T0 + 1, 101, _gpi(0, 0)),              # before the fix
                      (T0 + 2, 101, _gps_raw(M.GPS_FIX_TYPE_2D_FIX)), (T0 + 3, 101, _gpi(*a)),
                      (T0 + 4, 101, _gps_raw(M.GPS_FIX_TYPE_3D_FIX)), (T0 + 5, 101, _gpi(*b))])
    reports = read_tlog(path, ORIGIN, {101: "a"})
    assert [(r.t_s, round(r.east_m)) for r in reports] == [(5.0, 20)]
    only = tmp_path / "sub.tlog"
    write_tlog(only, [(T0 + i, 101, _gpi(0, 0)) for i in range(10)])
    with pytest.raises(TrackFileError, match="no usable"):
        read_tlog(only, ORIGIN, {101: "a"})
