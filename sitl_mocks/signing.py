"""The vehicle side's own MAVLink 2 signature check (the mock does not borrow the ground station's).

As the MAVLink signing spec and ArduPilot's `GCS_Signing.cpp` have it: a signed frame ends in
link id (1 byte), a 48-bit timestamp in 10 us units since 2015-01-01 and the first 6 bytes of
SHA-256(key + every byte of the frame before those 6). A frame is accepted when its signature is
right and its timestamp is newer than the last one accepted on its stream (link id, sysid,
compid); a stream not seen before may start at most a minute behind the vehicle's own clock.
pymavlink's stock check accepts an unseen stream at any age, which lets a recording be replayed.
"""
from __future__ import annotations

import hashlib
from typing import Any

SIGNATURE_LEN = 13            # link id + 6-byte timestamp + 6-byte signature
NEW_STREAM_SLACK = 60 * 100_000


def _fields(frame: bytes) -> tuple[int, int, bytes]:
    block = frame[-SIGNATURE_LEN:]
    return block[0], int.from_bytes(block[1:7], "little"), block[7:]


def verifier(mav: Any, stream_timestamps: dict[tuple[int, int, int], int]) -> None:
    """Make `mav` (a pymavlink `MAVLink` with `signing.secret_key` set) accept only authentic,
    fresh frames, remembering per-stream timestamps in `stream_timestamps` (shared between
    parsers, so bytes accepted from one peer are old from every other)."""
    state = mav.signing

    def check(frame: bytes, src_system: int, src_component: int) -> bool:
        frame = bytes(frame)
        link_id, stamp, signature = _fields(frame)
        if hashlib.sha256(state.secret_key + frame[:-6]).digest()[:6] != signature:
            return False
        stream = (link_id, src_system, src_component)
        last = stream_timestamps.get(stream)
        if (stamp <= last) if last is not None else (stamp + NEW_STREAM_SLACK < state.timestamp):
            return False
        stream_timestamps[stream] = stamp
        state.timestamp = max(state.timestamp, stamp)
        return True

    mav.check_signature = check
