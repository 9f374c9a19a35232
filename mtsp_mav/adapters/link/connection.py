"""One MAVLink connection from a URL, read by the asyncio event loop without polling.

URLs are pymavlink's: `udpin:HOST:PORT` (listen; answer whoever sends), `udpout:HOST:PORT`
(send first), `tcp:HOST:PORT`, `tcpin:HOST:PORT`, or a serial device `/dev/ttyUSB0:57600`.
MAVLink 2 is forced (extension fields such as mission_type and signing need it).
"""
from __future__ import annotations

import asyncio
import contextlib
import errno
import os
import socket
import time
from typing import Any, Callable

from pymavlink import mavutil

from ...core.errors import OperationError
from .signing import Signing, TimestampStore, install_check

# MAVLink 2 framing, the one place it is chosen: mavutil reads MAVLINK20 when it picks its dialect,
# so the dialect is picked again here, whoever imported mavutil first and however
os.environ["MAVLINK20"] = "1"
mavutil.set_dialect("ardupilotmega")
mavlink = mavutil.mavlink

MessageHandler = Callable[["Link", Any], None]


def extension_u32(msg: Any, offset: int) -> int:
    """A uint32 extension field at `offset` in the payload, read from the raw frame.

    pymavlink 2.4's generated dialects predate the `opaque_id` / `mission_id` extensions of
    MISSION_COUNT (offset 5), MISSION_ACK (offset 4) and MISSION_CURRENT (offset 6); MAVLink 2
    trims trailing zero bytes, so a missing byte reads as 0.
    """
    if hasattr(msg, "opaque_id") and offset in (4, 5):
        return int(msg.opaque_id)
    if hasattr(msg, "mission_id") and offset == 6:
        return int(msg.mission_id)
    buf = bytes(getattr(msg, "_msgbuf", b"") or b"")
    if len(buf) < 10 or buf[0] != 0xFD:
        return 0
    payload = buf[10:10 + buf[1]] + bytes(offset + 4)
    return int.from_bytes(payload[offset:offset + 4], "little")


OPAQUE_OFFSET = {"MISSION_ACK": 4, "MISSION_COUNT": 5, "MISSION_CURRENT": 6}


def opaque_id(msg: Any) -> int:
    """The opaque mission id of a MISSION_ACK, MISSION_COUNT or MISSION_CURRENT (0 = none)."""
    return extension_u32(msg, OPAQUE_OFFSET[msg.get_type()])


SIGNING_NOTES = {
    "unsigned": "sends unsigned packets, which this signed run refuses: give the vehicle the signing key, "
                "or run without one",
    "other key": "signs its packets with another key: they fail this run's signing key (not the vehicle's)",
    "no key": "signs its packets, but this run has no signing key: the vehicle will refuse what we send "
              "(give --signing-key)",
}


def signing_note(frame: bytes, we_sign: bool, accepted: bool) -> tuple[int, str] | None:
    """(sysid, key of SIGNING_NOTES) when a frame shows that the peer and we disagree about signing:
    refused by our signing as unsigned or as signed with another key, or signed while we have no
    key (the peer will refuse our unsigned packets); None when they agree."""
    if len(frame) < 10 or frame[0] != 0xFD:
        return (frame[3], "unsigned") if we_sign and not accepted and len(frame) > 3 and frame[0] == 0xFE else None
    signed = bool(frame[2] & 0x01)
    if we_sign and not accepted:
        return frame[5], "other key" if signed else "unsigned"
    if not we_sign and accepted and signed:
        return frame[5], "no key"
    return None


class LinkError(OperationError, OSError):
    """A connection that cannot be opened: one line naming the URL."""


_NETWORK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")


def check_url(url: str) -> None:
    """Refuse what is not a connection URL before pymavlink sees it (it would open any other
    existing path as a log file to replay, and a mistyped device as a serial port)."""
    scheme, sep, rest = url.partition(":")
    if sep and scheme in _NETWORK_SCHEMES:
        host, sep, port = rest.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise LinkError(f"{url}: expected {scheme}:HOST:PORT with a port from 1 to 65535")
        return
    if url.startswith("/dev/") or (url.upper().startswith("COM") and url[3:].split(":")[0].isdigit()):
        dev, _ = _pymavlink_url(url)
        if url.startswith("/dev/") and not os.path.exists(dev):
            raise LinkError(f"{url}: no such serial device {dev}")
        return
    raise LinkError(f"{url}: not a connection URL (expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, "
                    f"tcpin:HOST:PORT or /dev/DEVICE:BAUD)")


def _pymavlink_url(url: str) -> tuple[str, int]:
    """Split `/dev/ttyUSB0:57600` into device and baud; other URLs pass through."""
    if url.startswith("/dev/") and ":" in url:
        dev, baud = url.rsplit(":", 1)
        if baud.isdigit():
            return dev, int(baud)
    return url, 115200


MAVLINK_MAGIC = (0xFD, 0xFE)   # every MAVLink 2 / 1 frame, so every MAVLink datagram, starts with one
READ_BUDGET = 64               # messages handled per wake-up of the event loop (a flood cannot starve it)
DROP_BUDGET = 1024             # datagrams dropped unparsed per wake-up before the loop gets its turn
RECEIVE_BUFFER = 4 << 20       # bytes asked for the listening socket's receive buffer
UNTRUSTED_PER_S = 200          # datagrams per second parsed from addresses that never sent a valid message


class _AddressedSocket:
    """A listening UDP socket that remembers the source address of the datagram it read last
    (pymavlink's listening UDP link does not say who sent a message; the station needs it to spot
    impostors), and sheds garbage before pymavlink parses it: a datagram that does not start with
    a MAVLink magic byte is dropped, and from addresses that never sent a valid message (`trust`)
    at most UNTRUSTED_PER_S datagrams a second are parsed. Parsing is what costs (pymavlink looks
    at junk byte by byte); reading and dropping does not, so a flood of 10k datagrams a second
    neither fills the socket's buffer (where the vehicles' own packets would be lost) nor holds
    the event loop."""

    def __init__(self, sock: Any) -> None:
        self._sock = sock
        self.last_source: tuple[str, int] | None = None
        self.trusted: set[tuple[str, int]] = set()
        self.dropped = 0
        self._allowance, self._allowance_at = float(UNTRUSTED_PER_S), time.monotonic()

    def trust(self, source: tuple[str, int]) -> None:
        self.trusted.add(source)

    def _untrusted_allowed(self) -> bool:
        now = time.monotonic()
        self._allowance = min(float(UNTRUSTED_PER_S), self._allowance + (now - self._allowance_at) * UNTRUSTED_PER_S)
        self._allowance_at = now
        if self._allowance < 1.0:
            return False
        self._allowance -= 1.0
        return True

    def recvfrom(self, n: int) -> tuple[bytes, Any]:
        for _ in range(DROP_BUDGET):
            data, addr = self._sock.recvfrom(n)   # BlockingIOError when empty: pymavlink reads that as no data
            source = (addr[0], addr[1])
            if data and data[0] in MAVLINK_MAGIC and (source in self.trusted or self._untrusted_allowed()):
                self.last_source = source
                return data, addr
            self.dropped += 1
        raise BlockingIOError(errno.EAGAIN, "garbage shed; the event loop gets its turn")

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sock, name)


class Link:
    """A pymavlink connection whose socket the event loop watches; every message goes to `on_message`."""

    def __init__(self, url: str, *, source_system: int = 255, source_component: int = 190,
                 signing: Signing | None = None, on_message: MessageHandler | None = None) -> None:
        check_url(url)
        device, baud = _pymavlink_url(url)
        try:
            self.conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                                   source_component=source_component, autoreconnect=False)
        except Exception as exc:  # pymavlink raises assorted OSError/ValueError/SerialException types
            raise LinkError(f"{url}: cannot open MAVLink connection ({exc})") from None
        self.url = url
        if getattr(self.conn, "udp_server", False):
            with contextlib.suppress(OSError):   # room for bursts (the kernel caps it at net.core.rmem_max)
                self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
            self.conn.port = _AddressedSocket(self.conn.port)
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.on_message = on_message
        self.signing = signing
        if signing is not None:
            self.conn.setup_signing(signing.key, sign_outgoing=True, link_id=signing.link_id,
                                    allow_unsigned_callback=(lambda *_: True) if signing.accept_unsigned else None)
            install_check(self.conn.mav)
            self.timestamps: TimestampStore | None = TimestampStore(signing.timestamps_path, self.conn.mav.signing)
        else:
            self.timestamps = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.received = 0
        self.rejected = 0
        self.signing_notes: dict[int, str] = {}   # sysid -> how it and we disagree on signing (SIGNING_NOTES)
        self.on_signing_note: Callable[[], None] | None = None

    @property
    def last_source(self) -> str:
        """Where the message being handled came from: the peer address on a listening UDP link,
        else the link's URL (one peer per link)."""
        addr = getattr(self.conn.port, "last_source", None) if hasattr(self.conn, "port") else None
        return f"{addr[0]}:{addr[1]}" if addr else self.url

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        """Register the socket with the loop; messages then arrive as they come."""
        self._loop = loop
        loop.add_reader(self.conn.fd, self._readable)

    def _readable(self) -> None:
        for _ in range(READ_BUDGET):   # then back to the loop; it calls again while data is waiting
            try:
                msgs = self._datagram() if isinstance(getattr(self.conn, "port", None), _AddressedSocket) \
                    else [self.conn.recv_msg()]
            except (OSError, ConnectionError):
                return
            if not msgs or msgs[0] is None:
                return
            for msg in msgs:
                self._handle(msg)

    def _datagram(self) -> list[Any] | None:
        """The messages of one datagram of a listening UDP link (None: nothing waiting). A datagram
        holds whole frames, so what a junk datagram leaves in the parser is dropped before the next
        one: it would swallow the start of a real packet."""
        data = self.conn.recv()
        if not data:
            return None
        mav = self.conn.mav
        mav.buf, mav.buf_index, mav.have_prefix_error = bytearray(), 0, False
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:   # pymavlink raises assorted errors on junk it half-parsed
            msgs = []
        for msg in msgs:
            self.conn.post_message(msg)
        return msgs or [mavlink.MAVLink_bad_data(bytearray(data[:8]), "junk datagram")]

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
            # (an unknown message id has no CRC_EXTRA, so pymavlink cannot check it: junk passes as one)
            self.rejected += 1
            if "signature" in str(getattr(msg, "reason", "")):
                self._note_signing(bytes(msg.data), accepted=False)
            self._forget_sender()
            return
        if self.signing is None and len(self.signing_notes) < 256:
            self._note_signing(bytes(msg.get_msgbuf()[:10]), accepted=True)
        self._trust_sender()
        self.received += 1
        if self.timestamps is not None:
            self.timestamps.maybe_save()
        if self.on_message is not None:
            self.on_message(self, msg)

    def _note_signing(self, frame: bytes, accepted: bool) -> None:
        note = signing_note(frame, self.signing is not None, accepted)
        if note is not None and note[0] not in self.signing_notes and len(self.signing_notes) < 256:
            self.signing_notes[note[0]] = note[1]
            if self.on_signing_note is not None:
                self.on_signing_note()

    def _trust_sender(self) -> None:
        port = getattr(self.conn, "port", None)
        if isinstance(port, _AddressedSocket) and port.last_source is not None:
            port.trust(port.last_source)

    def _forget_sender(self) -> None:
        """pymavlink's listening link sends to every address it read a datagram from: one that sent
        only garbage is not a peer (a flood would get our heartbeats, commands and RTLs too)."""
        port = getattr(self.conn, "port", None)
        if isinstance(port, _AddressedSocket) and port.last_source not in port.trusted:
            clients = getattr(self.conn, "clients", None)
            for addr in [a for a in (clients or ()) if (a[0], a[1]) == port.last_source]:
                clients.discard(addr)
                getattr(self.conn, "clients_last_alive", {}).pop(addr, None)

    def send(self, msg: Any) -> None:
        """Pack (and sign, if configured) and send one message."""
        try:
            self.conn.mav.send(msg)
        except OSError:
            pass   # a send to a peer that is gone is like a lost packet: the protocols retry

    def close(self) -> None:
        if self.timestamps is not None:
            self.timestamps.save()
        if self._loop is not None:
            try:
                self._loop.remove_reader(self.conn.fd)
            except (ValueError, OSError):
                pass
            self._loop = None
        self.conn.close()
