"""MAVLink 2 message signing: where keys come from and how a link uses them.

The key is 32 bytes shared out of band. It never comes from the scenario file (which gets
shared); it comes from a key file or an environment variable, as 32 raw bytes or 64 hex
characters.

Incoming signed packets are checked by `check_signature` instead of pymavlink's own, which
stores a packet's timestamp for its stream *before* checking the signature: one forged packet
with timestamp 2^48-1 made every later genuine packet of that stream "old". Here the signature
is checked first, so nothing unauthenticated changes signing state. Replays: a packet is
accepted only if its timestamp is newer than the last accepted one of its stream
(link id, sysid, compid), and a new stream only if at most a minute behind our own clock.
A fresh start would accept a capture taken seconds earlier, so `Signing.timestamps_path`
keeps the last accepted timestamp per stream across runs (the signing spec's persistence).
"""
from __future__ import annotations

import hashlib
import json
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...core.errors import InputError

ENV_VAR = "MTSP_MAV_SIGNING_KEY"
STATE_ENV_VAR = "MTSP_MAV_STATE_DIR"
NEW_STREAM_WINDOW = 6_000_000   # 60 s in the signing timestamp's 10 us units
SAVE_PERIOD_S = 1.0             # accepted timestamps are written out at most this often (and on close)

Stream = tuple[int, int, int]   # (link id, sysid, compid), as pymavlink keys `stream_timestamps`


class SigningKeyError(InputError, ValueError):
    """A key that cannot be used: one line naming its source."""


@dataclass(frozen=True)
class Signing:
    """How a link signs: the key, and whether unsigned packets are still accepted."""

    key: bytes
    accept_unsigned: bool = False
    link_id: int = 0
    timestamps_path: Path | None = None   # last accepted timestamp per stream, kept across runs

    def __post_init__(self) -> None:
        if len(self.key) != 32:
            raise SigningKeyError(f"signing key must be 32 bytes, got {len(self.key)}")


def parse_key(data: bytes, source: str) -> bytes:
    """32 raw bytes, or 64 hex characters (surrounding whitespace ignored)."""
    text = data.strip()
    if len(data) == 32:
        return data
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        raise SigningKeyError(f"{source}: signing key is neither 32 raw bytes nor 64 hex characters") from None
    if len(key) != 32:
        raise SigningKeyError(f"{source}: signing key has {len(key)} bytes, needs 32")
    return key


def load_key(path: str | Path | None = None, env: str = ENV_VAR) -> bytes | None:
    """The key from `path` if given, else from the environment variable, else None (no signing)."""
    if path is not None:
        try:
            return parse_key(Path(path).read_bytes(), str(path))
        except OSError as exc:
            raise SigningKeyError(f"{path}: cannot read signing key ({exc.strerror})") from None
    value = os.environ.get(env)
    return parse_key(value.encode(), f"${env}") if value else None


def default_timestamps_path() -> Path:
    """Where the command line keeps signing timestamps: $MTSP_MAV_STATE_DIR, else ~/.local/state/mtsp-mav."""
    base = os.environ.get(STATE_ENV_VAR) or Path.home() / ".local" / "state" / "mtsp-mav"
    return Path(base) / "signing-timestamps.json"


def signed_stamp(msgbuf: bytes) -> tuple[int, int]:
    """(link id, timestamp) of a signed MAVLink 2 frame (the 13-byte signature block at its end)."""
    low, high = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
    return msgbuf[-13], low + (high << 32)


def signature_valid(key: bytes, msgbuf: bytes) -> bool:
    """Whether the frame's 48-bit signature is SHA-256(key + frame up to the signature)[:6]."""
    return hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6] == bytes(msgbuf[-6:])


def fresh(last: int | None, timestamp: int, own_timestamp: int) -> bool:
    """Whether a validly signed timestamp may be accepted: newer than its stream's last, or for a
    new stream, at most a minute behind our own clock."""
    return timestamp > last if last is not None else timestamp + NEW_STREAM_WINDOW >= own_timestamp


def check_signature(state: Any, msgbuf: bytes, src_system: int, src_component: int) -> bool:
    """pymavlink's `MAVLink.check_signature`, signature first: `state` (a `MAVLinkSigning`) changes
    only for an authentic, fresh packet."""
    if not signature_valid(state.secret_key, msgbuf):
        return False
    link_id, timestamp = signed_stamp(msgbuf)
    stream = (link_id, src_system, src_component)
    if not fresh(state.stream_timestamps.get(stream), timestamp, state.timestamp):
        return False
    state.stream_timestamps[stream] = timestamp
    state.timestamp = max(state.timestamp, timestamp)
    return True


def install_check(mav: Any) -> None:
    """Make a pymavlink `MAVLink` object verify signatures with `check_signature`."""
    mav.check_signature = lambda msgbuf, src, comp: check_signature(mav.signing, msgbuf, src, comp)


def load_timestamps(path: Path | None) -> dict[Stream, int]:
    """The saved last-accepted timestamps (empty if none or unreadable: then only the clock guards)."""
    if path is None:
        return {}
    try:
        doc = json.loads(Path(path).read_text())
        return {tuple(int(x) for x in k.split(",")): int(v) for k, v in doc.items()}   # type: ignore[misc]
    except (OSError, ValueError, AttributeError, TypeError):
        return {}


def save_timestamps(path: Path | None, stamps: dict[Stream, int]) -> None:
    """Merge `stamps` into the file (the newest per stream wins), atomically."""
    if path is None or not stamps:
        return
    merged = load_timestamps(path)
    for stream, ts in stamps.items():
        merged[stream] = max(ts, merged.get(stream, ts))
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({",".join(map(str, k)): v for k, v in sorted(merged.items())}))
        os.replace(tmp, path)
    except OSError:
        pass   # a read-only state directory costs replay protection across runs, not the run


class TimestampStore:
    """Keeps one link's accepted signing timestamps on disk: loaded at start, saved now and then."""

    def __init__(self, path: Path | None, state: Any) -> None:
        self.path, self.state = path, state
        self.saved_at = time.monotonic()
        saved = load_timestamps(path)
        state.stream_timestamps.update(saved)
        state.timestamp = max([state.timestamp, *saved.values()])

    def maybe_save(self) -> None:
        if self.path is not None and time.monotonic() - self.saved_at >= SAVE_PERIOD_S:
            self.save()

    def save(self) -> None:
        self.saved_at = time.monotonic()
        save_timestamps(self.path, dict(self.state.stream_timestamps))


def command_line_signing(key: bytes | None) -> Signing | None:
    """The command line's signing for `key` (None: unsigned), timestamps kept in `default_timestamps_path()`."""
    return Signing(key, timestamps_path=default_timestamps_path()) if key is not None else None
