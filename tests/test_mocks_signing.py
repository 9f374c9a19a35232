"""The mock vehicle's own signature check against frames signed by pymavlink's signer (an
independent implementation): authentic fresh frames pass; a flipped bit, a replay on the same
stream and a new stream from more than a minute ago do not."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_mocks.signing import verifier

KEY = bytes(range(32))


def _signer(timestamp: int, link_id: int = 1) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
    mav.signing.link_id, mav.signing.timestamp = link_id, timestamp
    return mav


def _receiver(now: int) -> tuple[M.MAVLink, dict]:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key, mav.signing.timestamp = KEY, now
    mav.signing.allow_unsigned_callback = lambda _mav, _msgid: False
    stamps: dict = {}
    verifier(mav, stamps)
    return mav, stamps


def _frame(sender: M.MAVLink) -> bytes:
    return bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(sender))


def _accepted(receiver: M.MAVLink, frame: bytes) -> bool:
    return receiver.check_signature(frame, 255, 190)


def test_fresh_frames_pass_and_their_stream_is_remembered() -> None:
    receiver, stamps = _receiver(now=10_000_000)
    sender = _signer(timestamp=10_000_000)
    first, second = _frame(sender), _frame(sender)
    assert _accepted(receiver, first) and _accepted(receiver, second)
    assert stamps == {(1, 255, 190): sender.signing.timestamp - 1}


def test_a_flipped_bit_fails() -> None:
    receiver, _ = _receiver(now=10_000_000)
    frame = bytearray(_frame(_signer(timestamp=10_000_000)))
    frame[12] ^= 0x01
    assert not _accepted(receiver, bytes(frame))


def test_a_replay_on_the_same_stream_fails() -> None:
    receiver, _ = _receiver(now=10_000_000)
    frame = _frame(_signer(timestamp=10_000_000))
    assert _accepted(receiver, frame)
    assert not _accepted(receiver, frame)


def test_a_new_stream_older_than_a_minute_fails_and_a_recent_one_passes() -> None:
    receiver, _ = _receiver(now=100 * 60 * 100_000)
    stale = _frame(_signer(timestamp=100 * 60 * 100_000 - 61 * 100_000, link_id=2))
    recent = _frame(_signer(timestamp=100 * 60 * 100_000 - 59 * 100_000, link_id=3))
    assert not _accepted(receiver, stale)
    assert _accepted(receiver, recent)
