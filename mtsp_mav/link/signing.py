"""MAVLink 2 message signing: where keys come from and how a link uses them.

The key is 32 bytes shared out of band. It never comes from the scenario file (which gets
shared); it comes from a key file or an environment variable, as 32 raw bytes or 64 hex
characters.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

ENV_VAR = "MTSP_MAV_SIGNING_KEY"


class SigningKeyError(ValueError):
    """A key that cannot be used: one line naming its source."""


@dataclass(frozen=True)
class Signing:
    """How a link signs: the key, and whether unsigned packets are still accepted."""

    key: bytes
    accept_unsigned: bool = False
    link_id: int = 0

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
