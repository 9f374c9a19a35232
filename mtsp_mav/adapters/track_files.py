"""Recorded target tracks -> time-sorted `TargetReport`s in the scenario's local frame.

Two formats:

* CSV with a header row: `time,target` and either `east,north` (local metres) or `lat,lon`
  (degrees, converted through the scenario origin); optional velocity columns `ve,vn` or
  `vel_east,vel_north` (m/s; empty cells mean "no velocity"). If both east/north and
  lat/lon are present, east/north are used. Times are seconds of scenario time. Columns are
  separated by commas, or by semicolons or tabs when the header has no comma (as spreadsheets
  write CSV in locales whose decimal mark is a comma; the numbers must still use a point).
* MAVLink telemetry logs (`.tlog`, as QGroundControl and MAVProxy write them: each message
  preceded by its 8-byte big-endian microsecond Unix timestamp) holding ADSB_VEHICLE,
  FOLLOW_TARGET or GLOBAL_POSITION_INT from target sysids (ADSB_VEHICLE may also be matched
  by ICAO address). Report times are seconds since the log's first timestamp (of any
  message), so a replay starting at scenario t = 0 starts with the log; pass `t0` to choose
  another zero (e.g. `t0=0.0` for absolute Unix seconds).

Every problem raises `TrackFileError` with one line naming the file, line and column.
"""
from __future__ import annotations

import csv
import itertools
import math
import struct
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

from pydantic import TypeAdapter, ValidationError

from ..core.errors import InputError
from ..core.geodesy import Origin
from ..core.scenario import MAX_DISTANCE_M, MAX_SPEED_MPS, MAX_TIME_S, Ident
from ..core.target_report import TargetReport
from .link.connection import mavlink
from .link.station import target_report

TARGET_MESSAGES = ("ADSB_VEHICLE", "FOLLOW_TARGET", "GLOBAL_POSITION_INT")
_VELOCITY_COLUMNS = (("ve", "vn"), ("vel_east", "vel_north"))


class TrackFileError(InputError, ValueError):
    """A recorded track file that cannot be used: one line naming file, line and column."""


def _sorted(reports: list[TargetReport]) -> list[TargetReport]:
    return sorted(reports, key=lambda r: r.t_s)   # stable: equal times keep file order


# -- CSV -------------------------------------------------------------------------------------

def read_tracks_csv(path: str | Path, origin: Origin | None = None,
                    sysids: Mapping[str, int] | None = None) -> list[TargetReport]:
    """Reports from a CSV track file (see the module docstring); `sysids` maps target -> sysid (else 0)."""
    p = Path(path)
    try:
        with open(p, newline="", encoding="utf-8-sig") as fh:   # (-sig: Excel's "CSV UTF-8" starts with a BOM)
            header = fh.readline()
            reader = csv.reader(itertools.chain([header] if header else [], fh), delimiter=csv_delimiter(header))
            return _sorted(list(_csv_reports(p, reader, origin, dict(sysids or {}))))
    except OSError as exc:
        raise TrackFileError(f"{p}: cannot read track file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise TrackFileError(f"{p}: not a UTF-8 text file") from None
    except csv.Error as exc:
        raise TrackFileError(f"{p}: not valid CSV ({exc})") from None


def csv_delimiter(header: str) -> str:
    """The column separator a header line uses: a comma, else a semicolon or a tab if it has one."""
    if "," in header:
        return ","
    return next((d for d in (";", "\t") if d in header), ",")


def _csv_reports(p: Path, reader: Any, origin: Origin | None, sysids: dict[str, int]) -> Iterable[TargetReport]:
    header = next(reader, None)
    if header is None:
        raise TrackFileError(f"{p}: empty file (expected a header time,target,east,north or time,target,lat,lon)")
    cols = {name.strip().lower(): i for i, name in enumerate(header)}
    if {"east", "north"} <= cols.keys():
        geo = False
    elif {"lat", "lon"} <= cols.keys():
        geo = True
    else:
        raise TrackFileError(f"{p}: line 1: header needs time,target and east,north or lat,lon "
                             f"(got {','.join(header)})")
    for need in ("time", "target"):
        if need not in cols:
            raise TrackFileError(f"{p}: line 1: header has no {need!r} column")
    if geo and origin is None:
        raise TrackFileError(f"{p}: lat/lon tracks need the scenario's origin, and it has none")
    vel = next((pair for pair in _VELOCITY_COLUMNS if set(pair) <= cols.keys()), None)
    count = 0
    for row in reader:
        line = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise TrackFileError(f"{p}: line {line}: {len(row)} columns, the header has {len(header)}")

        def num(name: str, lo: float = -math.inf, hi: float = math.inf) -> float:
            text = row[cols[name]].strip()
            try:
                value = float(text)
            except ValueError:
                raise TrackFileError(f"{p}: line {line}: column {name!r}: not a number ({text!r})") from None
            if not math.isfinite(value):
                raise TrackFileError(f"{p}: line {line}: column {name!r}: not a finite number ({text!r})")
            if not lo <= value <= hi:
                raise TrackFileError(f"{p}: line {line}: column {name!r}: {text} is out of range [{lo:g}, {hi:g}]")
            return value

        target = row[cols["target"]].strip()
        if not target:
            raise TrackFileError(f"{p}: line {line}: column 'target': empty")
        if (problem := _id_problem(target)) is not None:   # (a replay plans for it: the scenario's rule for ids)
            raise TrackFileError(f"{p}: line {line}: column 'target': {problem}")
        t = num("time", -MAX_TIME_S, MAX_TIME_S)
        if geo:
            east, north, _ = origin.to_local(num("lat", -90, 90), num("lon", -180, 180))   # type: ignore[union-attr]
            if max(abs(east), abs(north)) > MAX_DISTANCE_M:
                raise TrackFileError(f"{p}: line {line}: position {max(abs(east), abs(north)) / 1e3:.0f} km from the "
                                     f"origin, beyond the bound of {MAX_DISTANCE_M / 1e3:.0f} km")
        else:
            east, north = num("east", -MAX_DISTANCE_M, MAX_DISTANCE_M), num("north", -MAX_DISTANCE_M, MAX_DISTANCE_M)
        ve = vn = None
        if vel is not None and (row[cols[vel[0]]].strip() or row[cols[vel[1]]].strip()):
            ve, vn = (num(c, -MAX_SPEED_MPS, MAX_SPEED_MPS) for c in vel)
        count += 1
        yield TargetReport(target, sysids.get(target, 0), t, east, north, ve, vn, "csv")
    if count == 0:
        raise TrackFileError(f"{p}: no track rows after the header")


_IDENT = TypeAdapter(Ident)


def _id_problem(text: str) -> str | None:
    """Why `text` cannot be a target id (too long, a control character), or None."""
    try:
        _IDENT.validate_python(text)
    except ValidationError as exc:
        msg = exc.errors()[0]["msg"].removeprefix("Value error, ")
        return msg[0].lower() + msg[1:]
    return None


# -- MAVLink telemetry logs ------------------------------------------------------------------

def read_tlog(path: str | Path, origin: Origin | None, sysid_targets: Mapping[int, str], *,
              icao_targets: Mapping[int, str] | None = None, t0: float | None = None) -> list[TargetReport]:
    """Reports from a .tlog: target messages from `sysid_targets` sysids (or ADSB_VEHICLE with an
    ICAO address in `icao_targets`); t_s = log timestamp - t0 (default: the log's first timestamp)."""
    p = Path(path)
    if origin is None:
        raise TrackFileError(f"{p}: telemetry positions are lat/lon and need the scenario's origin, and it has none")
    if not p.is_file():
        raise TrackFileError(f"{p}: cannot read telemetry log (no such file)")
    icao = dict(icao_targets or {})
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise TrackFileError(f"{p}: cannot read telemetry log ({exc.strerror or exc})") from None
    reports: list[TargetReport] = []
    first: float | None = None
    seen = 0
    fix_types: dict[int, int] = {}   # sysid -> latest GPS_RAW_INT fix_type (GLOBAL_POSITION_INT without a fix is no report)
    for stamp, msg in tlog_frames(data):
        kind = msg.get_type()
        seen += 1
        first = stamp if first is None else first
        src = msg.get_srcSystem()
        if kind == "GPS_RAW_INT":
            fix_types[src] = msg.fix_type
            continue
        if kind not in TARGET_MESSAGES:
            continue
        target = icao.get(msg.ICAO_address) if kind == "ADSB_VEHICLE" else None
        target = target or sysid_targets.get(src)
        if target is None:
            continue
        report = target_report(target, src, kind, msg, origin, stamp - (first if t0 is None else t0),
                               fix_types.get(src))
        if report is not None and _plausible(msg, report):
            reports.append(report)
    if seen == 0:
        raise TrackFileError(f"{p}: no MAVLink messages (not a telemetry log?)")
    if not reports:
        wanted = ", ".join(f"{s}={t}" for s, t in sorted(sysid_targets.items())) or "none given"
        raise TrackFileError(f"{p}: {seen} messages but no usable {'/'.join(TARGET_MESSAGES)} from target sysids "
                             f"({wanted})")
    return _sorted(reports)


def tlog_frames(data: bytes) -> Iterator[tuple[float, Any]]:
    """(Unix seconds, message) for each whole frame of a .tlog (8-byte big-endian microseconds, then a
    MAVLink 1 or 2 frame). What is no frame of a known message with a good checksum (garbage, a frame
    cut off at the end of the log) is skipped a byte at a time, up to the next frame.

    Not pymavlink's file reader: `mavlink_connection` executes a file whose path has a /bin/ in it,
    and its index of a log fails (AttributeError) when a message's first frame is the one cut off."""
    mav = mavlink.MAVLink(None)
    ofs = 0
    while ofs + 16 <= len(data):   # the smallest frame: a timestamp, a MAVLink 1 header and checksum
        marker, length = data[ofs + 8], data[ofs + 9]
        if marker == mavlink.PROTOCOL_MARKER_V1:
            size = length + 8
        elif marker == mavlink.PROTOCOL_MARKER_V2 and ofs + 11 <= len(data):
            size = length + 12 + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if data[ofs + 10] & mavlink.MAVLINK_IFLAG_SIGNED
                                  else 0)
        else:
            ofs += 1
            continue
        try:
            msg = mav.decode(bytearray(data[ofs + 8:ofs + 8 + size])) if ofs + 8 + size <= len(data) else None
        except mavlink.MAVError:
            msg = None
        if msg is None or isinstance(msg, mavlink.MAVLink_unknown):
            ofs += 1
            continue
        yield struct.unpack_from(">Q", data, ofs)[0] * 1e-6, msg
        ofs += 8 + size


def _plausible(msg: Any, report: TargetReport) -> bool:
    """A position on the globe (|lat| <= 90, |lon| <= 180: receivers send garbage such as 214 deg)
    within the scenario's bound on distances from the origin; others are not target reports."""
    on_globe = abs(msg.lat) <= 90 * 10**7 and abs(msg.lon) <= 180 * 10**7
    return on_globe and max(abs(report.east_m), abs(report.north_m)) <= MAX_DISTANCE_M


def write_tlog(path: str | Path, messages_with_times: Iterable[tuple[float, int, Any]], compid: int = 1) -> int:
    """Write (unix time s, source sysid, pymavlink message) as a .tlog; returns the message count.

    Framing is pymavlink's MAVLink 2 encoder with one sequence counter per source, each frame
    preceded by its big-endian microsecond timestamp, as QGroundControl and MAVProxy write.
    """
    encoders: dict[int, Any] = {}
    n = 0
    with open(path, "wb") as fh:
        for t, sysid, msg in messages_with_times:
            mav = encoders.get(sysid)
            if mav is None:
                mav = encoders[sysid] = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            fh.write(struct.pack(">Q", int(round(t * 1e6))) + msg.pack(mav))
            n += 1
    return n


# -- from a scenario -------------------------------------------------------------------------

def target_sysids(scenario: Any) -> dict[int, str]:
    """sysid -> target id for the scenario's targets that have one."""
    return {t.sysid: t.id for t in scenario.targets if t.sysid is not None}


def read_tracks(path: str | Path, scenario: Any, *, icao_targets: Mapping[int, str] | None = None,
                t0: float | None = None, allow_new: bool = False) -> list[TargetReport]:
    """Reports from a .csv or .tlog file, in `scenario`'s frame; reports for targets the scenario does
    not list are refused, unless `allow_new` (a replay where new targets appear mid-mission)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        reports = read_tracks_csv(p, scenario.anchor, {t: s for s, t in target_sysids(scenario).items()})
    elif suffix == ".tlog":
        reports = read_tlog(p, scenario.anchor, target_sysids(scenario), icao_targets=icao_targets, t0=t0)
    else:
        raise TrackFileError(f"{p}: unknown track file type {suffix or '(none)'} (expected .csv or .tlog)")
    known = {t.id for t in scenario.targets}
    unknown = sorted({r.target for r in reports} - known)
    if unknown and not allow_new:
        raise TrackFileError(f"{p}: target {unknown[0]!r} is not in scenario {scenario.name}")
    return reports
