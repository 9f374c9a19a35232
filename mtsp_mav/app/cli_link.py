"""`mtsp-mav upload` and `mtsp-mav download`: one mission file to or from one vehicle, by hand.

Everything that can be checked before the network is checked first (file, suffix, URL,
signing key); then the ground station connects, waits for the vehicle's heartbeat and runs
the mission protocol. Every failure is a UsageError (one line on stderr, exit 2), and every
wait has a deadline: the heartbeat wait is `--timeout`, the protocol steps have the mission
client's timeouts and retries, and the whole command has an overall cap on top.
"""
from __future__ import annotations

import argparse
import asyncio
import math
import time
from pathlib import Path
from typing import Any, Awaitable, TypeVar

from ..adapters.files import read_text, write_atomic
from ..adapters.link.connection import LinkError, check_url, mavlink
from ..adapters.link.fence import upload_fence
from ..adapters.link.mission_client import download_settled, download_with_id, same_items, upload
from ..adapters.link.signing import ENV_VAR, Signing, SigningKeyError, command_line_signing, load_key
from ..adapters.link.station import GroundStation, VehicleState
from ..adapters.link.waiting import within
from ..core.errors import MtspError, UsageError
from ..core.export import (FIRMWARE_TYPE, MissionFile, MissionFileError, check_no_rally_points, check_sendable,
                           for_vehicle, home_item, item_frame, plan_dumps, plan_fence, plan_loads, wpl_dumps, wpl_loads)
from ..core.geofence import FencePolygon
from ..core.mission import Mission, MissionItem, mavlink_fields
from .argtypes import int_range, positive_float

T = TypeVar("T")
SUFFIXES = (".plan", ".waypoints")
OVERALL_MARGIN_S = 180.0   # on top of --timeout: the mission protocol's own retries end well before this


# -- argument types and parser blocks --------------------------------------------------------------

def add_connection_args(p: argparse.ArgumentParser) -> None:
    """--connect, --sysid, --timeout, --signing-key, --gcs-sysid, --gcs-compid."""
    p.add_argument("--connect", required=True, metavar="URL",
                   help="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or /dev/DEVICE:BAUD")
    p.add_argument("--sysid", required=True, type=int_range(1, 255), metavar="N", help="the vehicle's system id")
    p.add_argument("--timeout", type=positive_float(86400, "a positive number of seconds"), default=10.0, metavar="S",
                   help="seconds to wait for the vehicle's heartbeat (default 10)")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help=f"MAVLink 2 signing key (32 raw bytes or 64 hex digits; default ${ENV_VAR}, else unsigned)")
    p.add_argument("--gcs-sysid", type=int_range(1, 255), default=255, metavar="N",
                   help="our own system id (default 255)")
    p.add_argument("--gcs-compid", type=int_range(1, 255), default=190, metavar="N",
                   help="our own component id (default 190, MAV_COMP_ID_MISSIONPLANNER)")


# -- shared steps ------------------------------------------------------------------------------

def _signing(args: argparse.Namespace) -> Signing | None:
    try:
        key = load_key(args.signing_key)
    except SigningKeyError as exc:
        raise UsageError(f"--signing-key: {exc}") from None
    return command_line_signing(key)


def _check_connect(url: str) -> None:
    try:
        check_url(url)
    except LinkError as exc:
        raise UsageError(f"--connect: {exc}") from None


async def _connected(args: argparse.Namespace, signing: Signing | None) -> tuple[GroundStation, VehicleState]:
    gs = GroundStation([args.connect], sysid=args.gcs_sysid, compid=args.gcs_compid, signing=signing)
    try:
        await gs.start()
    except LinkError as exc:
        raise UsageError(f"--connect: {exc}") from None
    try:
        v = await gs.wait_vehicle(args.sysid, args.timeout)
    except TimeoutError:
        await gs.close()
        others = sorted(gs.vehicles)
        problem = gs.signing_problem(args.sysid)
        hint = (f" ({problem})" if problem else f" (heard sysid {', '.join(map(str, others))} instead)" if others else
                " (is the URL right, the vehicle up" + (", the signing key the vehicle's?)" if signing else "?)"))
        raise UsageError(f"{args.connect}: no heartbeat from sysid {args.sysid} within {args.timeout:g} s{hint}") from None
    except BaseException:
        await gs.close()
        raise
    return gs, v


def _run(args: argparse.Namespace, coro: Awaitable[T]) -> T:
    cap = args.timeout + OVERALL_MARGIN_S

    async def capped() -> T:
        try:
            return await within(coro, cap)
        except asyncio.TimeoutError as exc:
            if isinstance(exc, MtspError):   # a transfer's own timeout (MissionTimeout) says what timed out
                raise
            raise UsageError(f"{args.connect}: sysid {args.sysid}: gave up after {cap:g} s") from None
    return asyncio.run(capped())


def _file_autopilot(v: VehicleState) -> str:
    """The file convention for a vehicle: ArduPilot's (home at seq 0) or PX4's (no home item)."""
    return "ardupilot" if v.dialect == "ardupilot" else "px4"


# -- upload ------------------------------------------------------------------------------------

def _read_mission_file(path: Path, autopilot: str | None = None) -> MissionFile:
    """The file's mission, checked sendable. A `.waypoints` file does not say which autopilot it is
    for: read before connecting (`autopilot` None) it must be sendable in ArduPilot's or in PX4's
    convention (a PX4 mission whose takeoff is not row 1 was refused as 'ArduPilot needs the takeoff
    at item 1'), and it is read again in the vehicle's own once that is known."""
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UsageError(f"{path}: unknown mission file type {suffix or '(none)'!r} (expected .plan or .waypoints)")
    text = read_text(path, "mission file")
    if suffix == ".plan":
        return check_sendable(plan_loads(text, str(path)), str(path))
    if autopilot is not None:
        return check_sendable(wpl_loads(text, autopilot, str(path)), str(path))
    try:
        return check_sendable(wpl_loads(text, "ardupilot", str(path)), str(path))
    except MissionFileError as as_ardupilot:
        try:
            return check_sendable(wpl_loads(text, "px4", str(path)), str(path))
        except MissionFileError:
            raise as_ardupilot from None


def _read_fence(path: Path) -> tuple[FencePolygon, ...]:
    """A `.plan` file's geoFence polygons (checked; rally points refused); a `.waypoints` file has none."""
    if path.suffix.lower() != ".plan":
        return ()
    text = read_text(path, "mission file")
    check_no_rally_points(text, str(path))     # what is not uploaded is refused, as the fence's circles are
    return plan_fence(text, str(path))


def cmd_upload(args: argparse.Namespace) -> int:
    path = Path(args.file)
    parsed = _read_mission_file(path)          # validated before anything goes on the air
    fence = _read_fence(path)
    _check_connect(args.connect)
    signing = _signing(args)

    async def go() -> str:
        gs, v = await _connected(args, signing)
        try:
            dialect = _file_autopilot(v)
            if path.suffix.lower() == ".plan":
                mf = parsed
                if v.dialect in ("ardupilot", "px4") and mf.autopilot != v.dialect:
                    raise UsageError(f"{path}: a {mf.autopilot} plan, but sysid {args.sysid} is {v.dialect} "
                                 f"(every item would be shifted by one)")
            else:
                mf = _read_mission_file(path, dialect)   # WPL row 0 is home: a mission item for ArduPilot only
            items = [mavlink_fields(it, args.sysid) for it in for_vehicle(mf, v.dialect)]
            name = f"sysid {args.sysid}"
            # the fence first, so that the mission arrives at a vehicle that already knows its zones;
            # a file without polygons leaves the vehicle's own fence alone
            fenced = await upload_fence(gs, args.sysid, fence, verify=not args.no_verify,
                                        vehicle=name) if fence else None
            report = await upload(gs, args.sysid, items, vehicle=name)
            verified = report.verified_by_download
            if not args.no_verify and not verified:
                got, opaque, same = await download_settled(gs, args.sysid, items, vehicle=name,
                                                           expect_opaque=report.opaque_id)
                if not same_items(items, got, v.dialect):
                    raise UsageError(f"vehicle {name}: uploaded, but the mission downloaded back differs")
                if not same:
                    raise UsageError(f"vehicle {name}: uploaded (opaque id {report.opaque_id:#010x}), but the "
                                     f"vehicle now reports opaque id {opaque:#010x}")
                verified = True
            check = ", verified by download" if verified else ""
            fence_note = f"; {fenced.line()}" if fenced is not None else ""
            return (f"uploaded {path.name} to sysid {args.sysid} ({v.dialect}): {report.count} items, "
                    f"opaque id {report.opaque_id:#010x}, {report.seconds:.2f} s, {report.resends} resends{check}"
                    f"{fence_note}")
        finally:
            await gs.close()

    print(_run(args, go()))
    return 0


# -- download ----------------------------------------------------------------------------------

def _check_out(path: Path) -> None:
    if path.suffix.lower() not in SUFFIXES:
        raise UsageError(f"--out: {path} must end in .plan or .waypoints")
    try:
        if not path.parent.is_dir():
            raise UsageError(f"--out: directory {path.parent} does not exist")
        if path.is_dir():
            raise UsageError(f"--out: {path} is a directory")
    except OSError as exc:          # is_dir passes on only some errors: a name too long for the file system
        raise UsageError(f"--out: cannot write {path} ({exc.strerror or exc})") from None


def _as_item(d: dict[str, Any], seq: int) -> MissionItem:
    return MissionItem(seq, item_frame(int(d["frame"])), int(d["command"]), int(d["current"]), int(d["autocontinue"]),
                       float(d["param1"]), float(d["param2"]), float(d["param3"]), float(d["param4"]),
                       int(d["x"]), int(d["y"]), float(d["z"]))


async def _home(gs: GroundStation, v: VehicleState) -> tuple[int, int, float] | None:
    """HOME_POSITION (lat, lon degE7, AMSL m) on request; None if the vehicle does not answer."""
    from ..adapters.link.commands import CommandError, command
    with gs.listen(v.sysid, "HOME_POSITION") as q:
        try:
            await command(gs, v.sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_HOME_POSITION),),
                          timeout_s=0.5, retries=2)
            msg = await within(q.get(), 1.0)
        except (CommandError, asyncio.TimeoutError):
            return None
    return int(msg.latitude), int(msg.longitude), msg.altitude / 1000.0


def _cruise_speed(items: list[MissionItem]) -> float:
    """A DO_CHANGE_SPEED's speed for the .plan's cruiseSpeed (the file needs one); else QGC's 15 m/s default."""
    for it in items:
        if it.command == mavlink.MAV_CMD_DO_CHANGE_SPEED and math.isfinite(it.param2) and it.param2 > 0:
            return float(it.param2)
    return 15.0


def cmd_download(args: argparse.Namespace) -> int:
    out = Path(args.out)
    _check_out(out)
    _check_connect(args.connect)
    signing = _signing(args)

    async def go() -> tuple[Mission, int, float]:
        gs, v = await _connected(args, signing)
        try:
            t0 = time.monotonic()
            got, opaque = await download_with_id(gs, args.sysid, vehicle=f"sysid {args.sysid}")
            items = [_as_item(d, i) for i, d in enumerate(got)]
            autopilot = _file_autopilot(v)
            if autopilot == "ardupilot" and items:
                home = (items[0].x_lat_e7, items[0].y_lon_e7, items[0].z_alt_m)
                items[0] = home_item(*home)      # seq 0 is the vehicle's home; the file keeps it as the home
            else:
                home = await _home(gs, v)
                if home is None:
                    home = (v.lat_e7 or 0, v.lon_e7 or 0, 0.0)
            mission = Mission(f"sysid{args.sysid}", args.sysid, autopilot, tuple(items), (), 0, home[0], home[1],
                              home[2], 0.0, _cruise_speed(items))
            return mission, opaque, time.monotonic() - t0
        finally:
            await gs.close()

    mission, opaque, seconds = _run(args, go())
    assert mission.autopilot in FIRMWARE_TYPE
    try:
        text = plan_dumps(mission) if out.suffix.lower() == ".plan" else wpl_dumps(mission)
        write_atomic(out, text)
    except MissionFileError as exc:
        raise UsageError(f"--out: {exc}") from None
    except OSError as exc:
        raise UsageError(f"--out: cannot write {out} ({exc.strerror or exc})") from None
    print(f"wrote {out}: {mission.count} items from sysid {args.sysid} ({mission.autopilot}), "
          f"opaque id {opaque:#010x}, {seconds:.2f} s")
    return 0
