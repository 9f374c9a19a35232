"""STATUSTEXT reassembly: a text longer than one message arrives as 50-byte chunks.

Pure. MAVLink 2 gives each long text an `id` and numbers its chunks with `chunk_seq`; a chunk
that fills all 50 bytes (no NUL) is followed by another. PX4 numbers its texts from 0, so id 0
does not mean "not chunked" (measured on PX4 SITL: "Arming denied: Resolve system health
failures firs" + "t\\t", both id 0, chunk_seq 0 and 1). A text whose next chunk never comes is
released as it is when the next text starts, so nothing is held back for long. PX4 ends texts
with a tab; surrounding whitespace is dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

CHUNK_BYTES = 50


@dataclass(frozen=True)
class Pending:
    """The chunks so far of one unfinished text."""

    text_id: int
    parts: tuple[str, ...]


def text_of(raw: str | bytes) -> tuple[str, bool]:
    """The chunk's text and whether it fills the whole field (so more follow)."""
    data = raw.encode("utf-8", "replace") if isinstance(raw, str) else bytes(raw)
    full = len(data) >= CHUNK_BYTES and b"\x00" not in data
    return data.split(b"\x00", 1)[0].decode("utf-8", "replace"), full


def reassemble(pending: Pending | None, text_id: int, chunk_seq: int,
               raw: str | bytes) -> tuple[Pending | None, list[str]]:
    """Feed one STATUSTEXT: (what is still pending, the texts completed by it, oldest first)."""
    text, full = text_of(raw)
    done: list[str] = []
    if pending is not None:
        if chunk_seq > 0 and text_id == pending.text_id:
            parts = (*pending.parts, text)
            return (Pending(text_id, parts), []) if full else (None, ["".join(parts).strip()])
        done.append("".join(pending.parts).strip())      # its continuation never came
    if full:
        return Pending(text_id, (text,)), done
    return None, [*done, text.strip()]
