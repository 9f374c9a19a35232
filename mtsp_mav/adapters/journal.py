"""The run journal: one JSON object per line, written as events happen.

Each line is `{"event": ..., "t": ..., <fields in the order given>}` with `t` in
simulation/mission seconds. Lines are flushed as written (and fsync'ed if asked), so a
killed run loses at most the line being written; `read_journal` drops such a truncated
last line, and reopening a journal cuts it off before appending. Numbers are written as
they are (nothing rounded); NaN and infinities become null. The journal adds no fields of
its own (no wall-clock times), so identical runs give identical files.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from ..core.errors import InputError
from ..core.text import MAX_DEPTH, InputFileError, check_depth


class JournalError(InputError, ValueError):
    """A journal that cannot be read: one line naming the file and line."""


def jsonable(value: Any) -> Any:
    """`value` as plain JSON data: tuples -> lists, numpy scalars/arrays -> Python, NaN/inf -> None."""
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):   # numpy scalars and arrays, without importing numpy
        return jsonable(value.tolist())
    raise TypeError(f"journal: cannot write a {type(value).__name__} ({value!r})")


def encode(event: str, t: float, fields: dict[str, Any]) -> str:
    """One journal line (without the newline)."""
    record = {"event": event, "t": jsonable(t)}
    for key, value in fields.items():
        if key in record:
            raise ValueError(f"journal: field {key!r} is reserved")
        record[key] = jsonable(value)
    return json.dumps(record, allow_nan=False, separators=(",", ":"))


def _cut_partial_line(path: Path) -> None:
    """Drop a truncated last line left by a killed writer, so appends start on a fresh line."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return
    if size == 0:
        return
    with open(path, "rb+") as fh:
        fh.seek(-1, os.SEEK_END)
        if fh.read(1) == b"\n":
            return
        pos, chunk = size, 4096
        while pos > 0:
            start = max(0, pos - chunk)
            fh.seek(start)
            block = fh.read(pos - start)
            i = block.rfind(b"\n")
            if i >= 0:
                fh.truncate(start + i + 1)
                return
            pos = start
        fh.truncate(0)


class Journal:
    """Append-only JSON-lines writer; use as a context manager or call close()."""

    def __init__(self, path: str | Path, *, fsync: bool = False) -> None:
        self.path = Path(path)
        self.fsync = fsync
        _cut_partial_line(self.path)
        self._fh = open(self.path, "a", encoding="utf-8", newline="\n")

    def write(self, event: str, t: float, /, **fields: Any) -> None:
        """Write one event line now (flushed; fsync'ed if the journal was opened with fsync=True)."""
        if self._fh.closed:
            raise ValueError(f"journal {self.path} is closed")
        self._fh.write(encode(event, t, fields) + "\n")
        self._fh.flush()
        if self.fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    @property
    def closed(self) -> bool:
        return self._fh.closed

    def __enter__(self) -> "Journal":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_journal(path: str | Path) -> list[dict[str, Any]]:
    """Every record of a journal, in order; a truncated last line (killed writer) is dropped."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise JournalError(f"{p}: cannot read journal ({exc.strerror})") from None
    lines = text.split("\n")
    records: list[dict[str, Any]] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        last = number == len(lines)       # no newline after it: possibly cut off mid-write
        try:
            record = check_depth(json.loads(line), f"{p}: line {number}")
        except json.JSONDecodeError as exc:
            if last:
                break
            raise JournalError(f"{p}: line {number}: not JSON ({exc.msg})") from None
        except (RecursionError, InputFileError):
            raise JournalError(f"{p}: line {number}: nested deeper than {MAX_DEPTH} levels; "
                               f"not a journal record") from None
        if not isinstance(record, dict) or not isinstance(record.get("event"), str):
            if last:
                break
            raise JournalError(f"{p}: line {number}: not a journal record (needs an \"event\" string)")
        records.append(record)
    return records
