"""Mission micro-service, ground-station side: upload, download, clear, set current.

Follows the MAVLink mission protocol: MISSION_COUNT, then the vehicle pulls each item with
MISSION_REQUEST_INT (legacy MISSION_REQUEST is answered with MISSION_ITEM_INT too), then
MISSION_ACK. Duplicate and out-of-order requests are answered as asked; silence is met by
resending the last message with the spec's timeouts (1.5 s per step, 250 ms per item, at
most 5 resends in a row while the vehicle is silent), shortened to a few round-trip times on
fast links. A vehicle that is alive (its other packets arrive) but whose answers are lost gets
more patience (`patience` resends of one step), so a lossy link slows a transfer down
instead of failing it, and a vehicle that never answers still ends in an error, not a hang; every refusal becomes a MissionResultError naming the vehicle and the result. A
lost final ACK is settled by downloading the mission and comparing, not by guessing.

A peer that is alive but has stopped answering has usually dropped the transaction after its
own timeout (MAVSDK does, and then ignores further requests for it): the transfer is restarted
from its first message (MISSION_REQUEST_LIST, MISSION_COUNT) up to `restarts` times before it
fails. Every item that comes down is validated: a non-finite coordinate or an infinite parameter
is a MissionError naming the vehicle, the item and the field (NaN parameters mean "unset").
"""
from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass
from typing import Any, Awaitable, Callable, Mapping, Sequence, TypeVar

from ...core.errors import OperationError
from .commands import CommandError, command
from .connection import mavlink, opaque_id
from .station import GroundStation
from .stored_form import same_stored
from .waiting import next_within

ITEM_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4",
               "x", "y", "z", "mission_type")


T = TypeVar("T")

STALE_ERRORS = 3   # MISSION_ACK(ERROR)s tolerated before the last item is sent (see upload)
STALE_ACKS = 6     # refusing MISSION_ACKs a download ignores as leftovers of an earlier transaction
FINAL_ACK_RESENDS = 3   # resends of the last item without its final ACK before the check by download
NO_SPACE_RETRIES, NO_SPACE_PAUSE_S = 3, 1.0   # NO_SPACE to a COUNT: tried again after a pause
# a check by download that gives back another mission is asked again this many times, this far apart:
# PX4 SITL once answered the download right after an accepted upload with the mission it replaced
# (its mavlink module re-reads the mission state navigator republishes, asynchronously over uORB)
SETTLE_DOWNLOADS, SETTLE_PAUSE_S = 4, 0.3

# MISSION_ACK results that only ever answer an item of an upload: never a vehicle's answer to a download
ITEM_ONLY_RESULTS = frozenset({
    mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_UNSUPPORTED_FRAME, mavlink.MAV_MISSION_NO_SPACE,
    mavlink.MAV_MISSION_INVALID, mavlink.MAV_MISSION_INVALID_SEQUENCE, mavlink.MAV_MISSION_OPERATION_CANCELLED,
    *range(mavlink.MAV_MISSION_INVALID_PARAM1, mavlink.MAV_MISSION_INVALID_PARAM7 + 1)})


def result_name(code: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"MAV_MISSION_RESULT_{code}"


class MissionError(OperationError, RuntimeError):
    """A mission transfer that did not complete; the vehicle keeps its previous mission."""

    def __init__(self, vehicle: str, message: str) -> None:
        super().__init__(f"vehicle {vehicle}: {message}")
        self.vehicle, self.detail = vehicle, message


class MissionResultError(MissionError):
    """The vehicle refused with a MAV_MISSION_RESULT other than ACCEPTED."""

    def __init__(self, vehicle: str, operation: str, result: int) -> None:
        super().__init__(vehicle, f"mission {operation} refused: {result_name(result)} ({result})")
        self.result = result


class MissionTimeout(MissionError, TimeoutError):
    """The vehicle stopped answering and the retries ran out (`peer_alive`: other packets still came)."""

    def __init__(self, vehicle: str, message: str, peer_alive: bool = False) -> None:
        super().__init__(vehicle, message)
        self.peer_alive = peer_alive


@dataclass(frozen=True)
class Timeouts:
    """Protocol timing (MAVLink defaults); `adaptive` shortens item waits to a few round-trips."""

    step_s: float = 1.5
    item_s: float = 0.25
    retries: int = 5          # resends in a row while nothing at all is heard from the vehicle
    patience: int = 20        # resends of one step while the vehicle is alive but the answer is lost
    adaptive: bool = True
    min_item_s: float = 0.02
    restarts: int = 2         # whole-transaction restarts when the vehicle is alive but stopped answering
    # an upload answers at most this many requests per item (+ patience): PX4 SITL on a loaded machine
    # asked 46 times for 5 items (it asks again while our answers queue behind its telemetry) ...
    requests_per_item: int = 20
    bound_s: float = 30.0        # ... and takes at most bound_s + per_item_s per item of wall time
    per_item_s: float = 0.5

    def transfer_bound_s(self, count: int) -> float:
        """The wall time one transfer of `count` items may take, restarts and check included: a
        hostile or broken peer that keeps it going (endless requests) cannot hold anyone longer."""
        return self.bound_s + self.per_item_s * count

    def max_requests(self, count: int) -> int:
        """How many item requests an upload of `count` items answers before it is ended."""
        return self.requests_per_item * count + self.patience


@dataclass(frozen=True)
class UploadReport:
    """What an upload achieved: the vehicle's opaque mission id (0 if unsupported) and how."""

    vehicle: str
    count: int
    opaque_id: int
    seconds: float
    resends: int
    verified_by_download: bool = False


def item_fields(item: Any) -> dict[str, Any]:
    """MISSION_ITEM_INT fields of an item given as a mapping or an object with `mavlink_fields()`."""
    if hasattr(item, "mavlink_fields"):
        item = item.mavlink_fields()
    if not isinstance(item, Mapping):
        raise TypeError(f"mission item must be a mapping of MISSION_ITEM_INT fields, got {type(item).__name__}")
    out = {k: item[k] for k in ITEM_FIELDS if k in item}
    out.setdefault("mission_type", 0)
    return out


def same_items(sent: Sequence[Mapping[str, Any]], got: Sequence[Mapping[str, Any]], dialect: str = "generic") -> bool:
    """Item-for-item equality as the vehicle stores items (`stored_form`): what the autopilot
    rewrites (ArduPilot's home, frames, dropped params, centimetre altitudes) is not a difference."""
    return len(sent) == len(got) and all(same_stored(a, b, dialect) for a, b in zip(sent, got))


class _Pacer:
    """Item wait times: the spec's 250 ms, or on a fast link a few round-trips of the link itself
    (the lower quartile of recent ones, so that delayed or reordered packets do not slow every
    retry down; an early resend only costs a duplicate). The wait doubles with each unanswered
    resend only while the vehicle is silent; while it is heard (`alive`: any packet within the
    last item timeout), an unanswered resend means a lost packet, not a slow vehicle, and
    backing off would only add idle time (at 20% loss each way, doubling cost 2-3x the upload
    time). Giving up is `_Patience`'s business either way."""

    def __init__(self, t: Timeouts) -> None:
        self.t = t
        self.rtts: list[float] = []

    def observe(self, rtt: float) -> None:
        self.rtts = (self.rtts + [rtt])[-16:]

    def item_wait(self, unanswered: int, alive: bool = False) -> float:
        base = self.t.item_s
        if alive:
            unanswered = 0
        if self.t.adaptive and len(self.rtts) >= 3:
            typical = sorted(self.rtts)[len(self.rtts) // 4]
            base = min(self.t.item_s, max(self.t.min_item_s, 3 * typical + 0.005))
        return min(self.t.step_s, base * (2 ** unanswered))


class _Patience:
    """Counts unanswered resends of one protocol step, and which of them met total silence.

    Gives up after `retries` resends in a row with the vehicle silent (nothing heard during the
    wait nor within the last item timeout), or after `patience` unanswered resends of one step
    that have also taken `patience` item timeouts of time (resends paced at a few round trips
    of a fast link must not exhaust in a fraction of a second a vehicle that is merely slow)."""

    def __init__(self, gs: GroundStation, sysid: int, t: Timeouts) -> None:
        self.gs, self.sysid, self.t = gs, sysid, t
        self.unanswered = self.silent = 0
        self.since = self.step_since = time.monotonic()

    def waiting(self) -> None:
        self.since = time.monotonic()

    def alive(self) -> bool:
        """Whether the vehicle was heard within the last item timeout (its link works, if lossily)."""
        return self.gs.heard_since(self.sysid, time.monotonic() - self.t.item_s)

    def answered(self) -> None:
        self.unanswered = self.silent = 0
        self.step_since = time.monotonic()

    def heard_lately(self) -> bool:
        """Whether the vehicle was heard within the last step timeout: it lives, the transfer does not."""
        return self.gs.heard_since(self.sysid, time.monotonic() - self.t.step_s)

    def exhausted(self) -> bool:
        """Record a timed-out wait; True when it is time to give up."""
        self.unanswered += 1
        heard = self.gs.heard_since(self.sysid, self.since) or self.alive()
        self.silent = 0 if heard else self.silent + 1
        stuck = time.monotonic() - self.step_since >= self.t.patience * self.t.item_s
        return self.silent > self.t.retries or (self.unanswered > self.t.patience and stuck)


def _name(gs: GroundStation, sysid: int, vehicle: str | None) -> str:
    return vehicle or f"sysid {sysid}"


async def _restarting(attempt: Callable[[], Awaitable[T]], timeouts: Timeouts) -> T:
    """`attempt()`, run again from the start while it times out with the peer still alive, at most
    `timeouts.restarts` more times; the last timeout says how often the transaction was restarted."""
    for n in range(timeouts.restarts + 1):
        try:
            return await attempt()
        except MissionTimeout as exc:
            if not exc.peer_alive or n == timeouts.restarts:
                if n:
                    raise MissionTimeout(exc.vehicle, f"{exc.detail} (transaction restarted {n} times)") from None
                raise
    raise AssertionError("unreachable")


async def upload(gs: GroundStation, sysid: int, items: Sequence[Any], *, mission_type: int = 0,
                 timeouts: Timeouts = Timeouts(), vehicle: str | None = None, compid: int = 1) -> UploadReport:
    """Upload `items` (MISSION_ITEM_INT fields) to vehicle `sysid`; raises MissionError on failure.
    The whole transfer (restarts and the check by download included) is bounded in wall time by
    `timeouts.transfer_bound_s(len(items))`."""
    name = _name(gs, sysid, vehicle)
    v = gs.vehicles.get(sysid)
    if v is not None and v.conflict:
        raise MissionError(name, f"upload refused: {v.conflict}; an impostor or a duplicate sysid "
                                 f"(connect to the real vehicle alone)")
    fields = [{**item_fields(it), "seq": i, "mission_type": mission_type} for i, it in enumerate(items)]
    return await _within_bound(
        lambda _counted: _restarting(lambda: _upload_once(gs, sysid, fields, name, mission_type, timeouts, compid),
                                     timeouts),
        gs, sysid, compid, mission_type, name, "upload", len(fields), timeouts)


async def _within_bound(work: Callable[[Callable[[int], None]], Awaitable[T]], gs: GroundStation, sysid: int,
                        compid: int, mission_type: int, name: str, what: str, count: int, timeouts: Timeouts) -> T:
    """`work(counted)` given `timeouts.transfer_bound_s(count)` of wall time from now, or of the count
    it passes to `counted` once it learns one (a download: the vehicle's MISSION_COUNT); past it, the
    vehicle's side of the transfer is cancelled and the transfer is a MissionTimeout."""
    start, items = asyncio.get_running_loop().time(), [count]
    try:
        async with asyncio.timeout(timeouts.transfer_bound_s(count)) as bound:
            def counted(n: int) -> None:
                items[0] = n
                bound.reschedule(start + timeouts.transfer_bound_s(n))
            return await work(counted)
    except TimeoutError as exc:
        if isinstance(exc, MissionError):
            raise
        _cancel(gs, sysid, compid, mission_type)
        raise MissionTimeout(name, f"mission {what} did not finish within {timeouts.transfer_bound_s(items[0]):g} s, "
                                   f"its bound for {items[0]} items") from None


def _cancel(gs: GroundStation, sysid: int, compid: int, mission_type: int,
            result: int = mavlink.MAV_MISSION_OPERATION_CANCELLED) -> None:
    """End the vehicle's side of a transfer we give up (MISSION_ACK with an error, as the protocol says)."""
    gs.send(sysid, gs.mav(sysid).mission_ack_encode(sysid, compid, result, mission_type))


class _Waits:
    """When the current wait for an answer ends: messages that are not an answer (stale ACKs,
    other mission types, a flood of anything) do not make it longer."""

    def __init__(self) -> None:
        self.until = 0.0

    def start(self, seconds: float) -> None:
        self.until = time.monotonic() + seconds

    async def next(self, q: asyncio.Queue) -> Any | None:
        return await next_within(q, max(0.0, self.until - time.monotonic()))


async def _upload_once(gs: GroundStation, sysid: int, fields: list[dict[str, Any]], name: str, mission_type: int,
                       timeouts: Timeouts, compid: int) -> UploadReport:
    """One upload transaction (MISSION_COUNT to the final ACK)."""
    count = len(fields)
    mav = gs.mav(sysid)
    pacer = _Pacer(timeouts)
    started = time.monotonic()
    resends = requests = final_resends = 0
    patience = _Patience(gs, sysid, timeouts)
    waits = _Waits()
    last: int | None = None          # None: the COUNT is the last thing sent; else the seq of the last item sent
    sent_at = started
    ahead = -1                       # the highest seq offered unasked since the vehicle's last request
    last_item_sent = count == 0
    stale_errors = no_space = 0

    def send_count() -> None:
        gs.send(sysid, mav.mission_count_encode(sysid, compid, count, mission_type))

    def send_item(seq: int) -> None:
        nonlocal last_item_sent
        last_item_sent = last_item_sent or seq == count - 1
        f = fields[seq]
        gs.send(sysid, mav.mission_item_int_encode(sysid, compid, f["seq"], f["frame"], f["command"], f["current"],
                                                   f["autocontinue"], f["param1"], f["param2"], f["param3"],
                                                   f["param4"], f["x"], f["y"], f["z"], mission_type))

    def verify() -> Awaitable[UploadReport]:
        return _verify(gs, sysid, fields, name, mission_type, timeouts, started, resends, pacer)

    def ended(why: str) -> MissionError:
        _cancel(gs, sysid, compid, mission_type, mavlink.MAV_MISSION_INVALID_SEQUENCE)
        return MissionError(name, f"mission upload ended: {why}")

    with gs.listen(sysid, "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK") as q:
        send_count()
        waits.start(pacer.item_wait(0, patience.alive()))
        while True:
            msg = await waits.next(q)
            if msg is None:
                # a repeated COUNT is harmless (the vehicle carries on or restarts), so it is paced like items
                if last == count - 1:   # the vehicle asked for the last item, and has not ACKed it
                    final_resends += 1
                    if final_resends > FINAL_ACK_RESENDS:
                        return await verify()   # the final ACK was lost, or the vehicle never re-ACKs: ask it
                if patience.exhausted():
                    if last_item_sent and count > 0:
                        return await verify()
                    raise MissionTimeout(name, f"mission upload timed out after {resends} resends "
                                               f"({'waiting for the first request' if last is None else f'after item {last}'})",
                                         patience.heard_lately())
                resends += 1
                if last is None:
                    send_count()
                else:
                    # Our item or the vehicle's next request was lost: the vehicle expects some seq
                    # in last..ahead+1 (it may have taken items offered earlier and had its request
                    # for the one after lost). Resend that range, one further each unanswered round:
                    # a vehicle that has `last` takes the next at once instead of waiting out its own
                    # re-request timer (which our resends keep resetting); duplicates are dropped.
                    ahead = min(count - 1, max(ahead, last) + 1)
                    for s in range(last, ahead + 1):
                        send_item(s)
                sent_at = time.monotonic()
                patience.waiting()
                waits.start(pacer.item_wait(patience.unanswered, patience.alive()))
                continue
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                    if last_item_sent:
                        return UploadReport(name, count, opaque_id(msg),
                                            time.monotonic() - started, resends)
                    continue   # a stale ACK from an earlier transfer
                if msg.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue   # ArduPilot's NACK for a duplicate item; it re-requests what it wants
                if msg.type == mavlink.MAV_MISSION_NO_SPACE and last is None and no_space < NO_SPACE_RETRIES:
                    no_space += 1   # ArduPilot's storage is not ready for a second or two after boot
                    await asyncio.sleep(NO_SPACE_PAUSE_S)
                    send_count()
                    waits.start(pacer.item_wait(0, patience.alive()))
                    continue
                if msg.type == mavlink.MAV_MISSION_ERROR:
                    if last_item_sent and count > 0:
                        # ArduPilot answers items resent after it stored the mission with ERROR: check
                        return await verify()
                    stale_errors += 1
                    if stale_errors <= STALE_ERRORS:
                        continue   # likely those ERRORs of the previous upload, still arriving
                if msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED and last is not None:
                    # the vehicle gave our transaction up (its own timeout): start it again
                    raise MissionTimeout(name, f"the vehicle cancelled the upload after item {last}", True)
                raise MissionResultError(name, "upload", msg.type)
            seq = msg.seq
            if not 0 <= seq < count:
                raise ended(f"the vehicle asked for item {seq} of a {count}-item mission")
            requests += 1
            if requests > timeouts.max_requests(count):
                raise ended(f"the vehicle asked for {requests} items of a {count}-item mission "
                            f"(at most {timeouts.max_requests(count)} are answered)")
            patience.answered()
            if (last is None and seq == 0 and resends == 0) or (last is not None and seq == last + 1):
                pacer.observe(time.monotonic() - sent_at)
            send_item(seq)
            sent_at = time.monotonic()
            last = ahead = seq
            final_resends = 0
            patience.waiting()
            waits.start(pacer.item_wait(patience.unanswered, patience.alive()))


async def _verify(gs: GroundStation, sysid: int, fields: list[dict[str, Any]], name: str, mission_type: int,
                  timeouts: Timeouts, started: float, resends: int, pacer: "_Pacer | None" = None) -> UploadReport:
    """The final ACK never came: download and compare, so a stored mission is not taken for a failure."""
    try:
        got, opaque, same = await download_settled(gs, sysid, fields, mission_type=mission_type, timeouts=timeouts,
                                                   vehicle=name, _pacer=pacer)
    except MissionError as exc:
        raise MissionTimeout(name, f"no final MISSION_ACK, and the check by download failed: {exc.detail}",
                             getattr(exc, "peer_alive", False)) from None
    if not same:
        # it answers, but holds another mission: it dropped our transaction, so start it again
        raise MissionTimeout(name, "no final MISSION_ACK, and the vehicle's mission differs from the one sent", True)
    return UploadReport(name, len(fields), opaque, time.monotonic() - started, resends, verified_by_download=True)


async def download_settled(gs: GroundStation, sysid: int, sent: Sequence[Any], *, mission_type: int = 0,
                           timeouts: Timeouts = Timeouts(), vehicle: str | None = None, expect_opaque: int = 0,
                           _pacer: "_Pacer | None" = None) -> tuple[list[dict[str, Any]], int, bool]:
    """Download to check an upload: (items, opaque id, whether they are `sent`). A download that gives
    back another mission (or, where both ids are known, another opaque id than `expect_opaque`, the
    one the upload's ACK gave) is asked again, `SETTLE_DOWNLOADS` times in all, `SETTLE_PAUSE_S`
    apart, so that a vehicle still settling its accepted upload is not taken for one that lost it."""
    fields = [item_fields(it) for it in sent]
    v = gs.vehicles.get(sysid)
    dialect = v.dialect if v is not None else "generic"
    for attempt in range(SETTLE_DOWNLOADS):
        if attempt:
            await asyncio.sleep(SETTLE_PAUSE_S)
        got, opaque = await download_with_id(gs, sysid, mission_type=mission_type, timeouts=timeouts,
                                             vehicle=vehicle, _pacer=_pacer)
        same = same_items(fields, got, dialect) and not (expect_opaque and opaque and opaque != expect_opaque)
        if same:
            break
    return got, opaque, same


async def download(gs: GroundStation, sysid: int, *, mission_type: int = 0, timeouts: Timeouts = Timeouts(),
                   vehicle: str | None = None, compid: int = 1) -> list[dict[str, Any]]:
    """The vehicle's stored mission as MISSION_ITEM_INT field dicts."""
    items, _ = await download_with_id(gs, sysid, mission_type=mission_type, timeouts=timeouts, vehicle=vehicle,
                                      compid=compid)
    return items


async def download_with_id(gs: GroundStation, sysid: int, *, mission_type: int = 0, timeouts: Timeouts = Timeouts(),
                           vehicle: str | None = None, compid: int = 1,
                           _pacer: _Pacer | None = None) -> tuple[list[dict[str, Any]], int]:
    """Download, also returning the opaque mission id the vehicle sent with its MISSION_COUNT.
    (`_pacer`: round trips already measured, e.g. by the upload this download checks.)

    MISSION_ACKs are matched to the transaction: results that only answer an upload's items
    (ACCEPTED, NO_SPACE, INVALID_SEQUENCE, CANCELLED, INVALID_PARAMn, ...) are leftovers of an
    earlier upload and never end a download; a refusal that could be the answer (ERROR, DENIED,
    UNSUPPORTED) ends it only after `STALE_ACKS` of them (ArduPilot answers every item resent
    after it stored an upload with ERROR, and those may still arrive). The whole download, restarts
    included, is bounded by `timeouts.transfer_bound_s` of the vehicle's count (of 0 items until the
    vehicle has sent one), as an upload is: bounded per transaction, a vehicle that heartbeats but
    never answers held it for three transactions, 79 s."""
    name = _name(gs, sysid, vehicle)
    pacer = _pacer or _Pacer(timeouts)
    return await _within_bound(
        lambda counted: _restarting(
            lambda: _download_once(gs, sysid, name, mission_type, timeouts, compid, pacer, counted), timeouts),
        gs, sysid, compid, mission_type, name, "download", 0, timeouts)


async def _download_once(gs: GroundStation, sysid: int, name: str, mission_type: int, timeouts: Timeouts,
                         compid: int, pacer: _Pacer, counted: Callable[[int], None]) -> tuple[list[dict[str, Any]], int]:
    """One download transaction (MISSION_REQUEST_LIST to our ACK); `counted` is told the vehicle's count."""
    mav = gs.mav(sysid)
    refusals = [0]   # refusing ACKs seen in this transaction
    with gs.listen(sysid, "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK") as q:
        count_msg = await _exchange(
            gs, sysid, q, lambda: gs.send(sysid, mav.mission_request_list_encode(sysid, compid, mission_type)),
            lambda m: m.get_type() == "MISSION_COUNT" and getattr(m, "mission_type", 0) == mission_type,
            pacer.item_wait, timeouts, name, "download (MISSION_COUNT)", refusals, mission_type)
        items: list[dict[str, Any]] = []

        async def fetch() -> None:
            for seq in range(count_msg.count):
                t0 = time.monotonic()
                msg = await _exchange(
                    gs, sysid, q, lambda: gs.send(sysid, mav.mission_request_int_encode(sysid, compid, seq, mission_type)),
                    lambda m, seq=seq: m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM") and m.seq == seq
                    and getattr(m, "mission_type", 0) == mission_type,
                    pacer.item_wait, timeouts, name, f"download (item {seq})", refusals, mission_type)
                pacer.observe(time.monotonic() - t0)
                items.append(_item_dict(msg, name))
        counted(count_msg.count)
        await fetch()
        gs.send(sysid, mav.mission_ack_encode(sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mission_type))
    return items, opaque_id(count_msg)


def _item_dict(msg: Any, name: str) -> dict[str, Any]:
    """A downloaded item's fields; MissionError naming the item and field for a value that cannot be."""
    d = {k: getattr(msg, k) for k in ITEM_FIELDS if hasattr(msg, k)}
    bad = next((k for k in ("x", "y", "z") if not math.isfinite(d[k])), None)
    bad = bad or next((k for k in ("param1", "param2", "param3", "param4") if math.isinf(d[k])), None)
    if bad is not None:
        raise MissionError(name, f"mission download item {msg.seq}: field {bad} is {d[bad]!r}")
    if msg.get_type() == "MISSION_ITEM":   # legacy float item: bring lat/lon to degE7
        d["x"], d["y"] = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    return d


async def _exchange(gs: GroundStation, sysid: int, q: asyncio.Queue, send, accept, wait_for, timeouts: Timeouts,
                    name: str, what: str, refusals: list[int] | None = None, mission_type: int = 0) -> Any:
    """Send, wait for an accepted answer, resend on silence. A MISSION_ACK of this mission type that
    could refuse the request is answered by asking again, and raises once `refusals[0]` passes
    STALE_ACKS (None: at the first);
    anything else that is not the answer does not extend the wait."""
    patience = _Patience(gs, sysid, timeouts)
    waits = _Waits()
    send()
    waits.start(wait_for(patience.unanswered, patience.alive()))
    while True:
        msg = await waits.next(q)
        if msg is None:
            if patience.exhausted():
                raise MissionTimeout(name, f"mission {what} timed out after {patience.unanswered - 1} resends",
                                     patience.heard_lately())
            send()
            patience.waiting()
            waits.start(wait_for(patience.unanswered, patience.alive()))
            continue
        if accept(msg):
            return msg
        if msg.get_type() != "MISSION_ACK" or getattr(msg, "mission_type", 0) != mission_type \
                or msg.type in ITEM_ONLY_RESULTS:
            continue
        if refusals is not None:
            refusals[0] += 1
            if refusals[0] <= STALE_ACKS:
                send()      # perhaps the leftover of an earlier transaction: ask again; a real refusal
                continue    # comes back at once each time, so it still ends the transfer within a few round trips
        raise MissionResultError(name, what.split(" ")[0], msg.type)


async def clear(gs: GroundStation, sysid: int, *, mission_type: int = 0, timeouts: Timeouts = Timeouts(),
                vehicle: str | None = None, compid: int = 1) -> None:
    """MISSION_CLEAR_ALL, answered by MISSION_ACK."""
    name = _name(gs, sysid, vehicle)
    mav = gs.mav(sysid)
    with gs.listen(sysid, "MISSION_ACK") as q:
        ack = await _exchange(gs, sysid, q, lambda: gs.send(sysid, mav.mission_clear_all_encode(sysid, compid, mission_type)),
                              lambda m: getattr(m, "mission_type", 0) == mission_type,
                              lambda *_: timeouts.step_s, timeouts, name, "clear")
    if ack.type != mavlink.MAV_MISSION_ACCEPTED:
        raise MissionResultError(name, "clear", ack.type)


async def set_current(gs: GroundStation, sysid: int, seq: int, *, confirm: bool = True,
                      timeouts: Timeouts = Timeouts(), vehicle: str | None = None, compid: int = 1) -> None:
    """Point the vehicle at item `seq`: MAV_CMD_DO_SET_MISSION_CURRENT, else MISSION_SET_CURRENT;
    with `confirm`, wait until MISSION_CURRENT reports it. Without, return after the command's ACK, or,
    for a vehicle that takes only the message (PX4), after sending it once: a re-plan then does not
    wait seconds per vehicle; the supervisor confirms through MISSION_CURRENT on later ticks."""
    name = _name(gs, sysid, vehicle)
    mav = gs.mav(sysid)
    with gs.listen(sysid, "MISSION_CURRENT") as q:
        try:
            await command(gs, sysid, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, (float(seq), 0, 0, 0, 0, 0, 0),
                          vehicle=name, compid=compid, timeout_s=timeouts.step_s, retries=timeouts.retries)
            fallback = False
        except CommandError as exc:
            if exc.result not in (mavlink.MAV_RESULT_UNSUPPORTED, None):
                raise MissionError(name, f"cannot set current mission item {seq}: {exc.reason}") from None
            fallback = True
        if not confirm:
            if fallback:   # PX4: only the message; the caller confirms through MISSION_CURRENT later
                gs.send(sysid, mav.mission_set_current_encode(sysid, compid, seq))
            return
        deadline = time.monotonic() + (timeouts.retries + 1) * timeouts.step_s
        while time.monotonic() < deadline:
            if fallback:
                gs.send(sysid, mav.mission_set_current_encode(sysid, compid, seq))
            # ask for it rather than count on a stream (ArduPilot streams nothing unasked); the ACK is not awaited
            gs.send(sysid, mav.command_long_encode(sysid, compid, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                   float(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT), 0, 0, 0, 0, 0, 0))
            msg = await next_within(q, min(timeouts.step_s, max(0.0, deadline - time.monotonic())))
            if msg is not None and msg.seq == seq:
                return
        raise MissionTimeout(name, f"MISSION_CURRENT never confirmed item {seq}")


async def upload_all(gs: GroundStation, missions: Mapping[int, Sequence[Any]], *, timeouts: Timeouts = Timeouts(),
                     names: Mapping[int, str] | None = None) -> dict[int, UploadReport | MissionError]:
    """Upload to several vehicles in parallel; each vehicle's outcome is its report or its error."""
    names = names or {}

    async def one(sysid: int, items: Sequence[Any]) -> UploadReport | MissionError:
        try:
            return await upload(gs, sysid, items, timeouts=timeouts, vehicle=names.get(sysid))
        except MissionError as exc:
            return exc

    results = await asyncio.gather(*(one(s, it) for s, it in missions.items()))
    return dict(zip(missions.keys(), results))
