"""Files on disk: operator files read as UTF-8 text, scenario files loaded, and files written
atomically (all or none, never half a file), for the CLI, the mocks and the benches."""
from __future__ import annotations

import errno
import os
import secrets
from pathlib import Path

from ..core.export import NAME_MAX
from ..core.scenario import Scenario, ScenarioError, scenario_from_dict
from ..core.text import InputFileError, parse_json, parse_yaml


def read_text(path: str | Path, what: str = "file") -> str:
    """The file's text as UTF-8 (a leading byte order mark, as Windows editors write, dropped);
    unreadable or non-UTF-8 files raise InputFileError."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputFileError(f"{p}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{p}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} "
                             f"at offset {exc.start})") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a YAML or JSON scenario file."""
    p = Path(path)
    try:
        text = read_text(p, "scenario file")
        data = parse_json(text, str(p)) if p.suffix.lower() == ".json" else parse_yaml(text, str(p))
    except InputFileError as exc:
        raise ScenarioError(str(exc)) from None
    return scenario_from_dict(data, str(p))


def _temporary_beside(path: Path) -> tuple[int, str]:
    """A new file beside `path`, open for writing, with the mode open() gives new files (0o666 less
    the umask): mkstemp's 0o600 stayed on the file once renamed, and a mission file downloaded or
    exported for a ground station that runs as another user could not be read by it."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = str(path.parent / f".mtsp-{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary file name", str(path.parent))


def _staged(path: Path, text: str | bytes) -> str:
    """`text` (or bytes) written and synced to a temporary file beside `path`; returns the temporary's name."""
    fd, tmp = _temporary_beside(path)
    try:
        with os.fdopen(fd, "wb") as fh:      # text as UTF-8 bytes: "\n" stays "\n" on every platform
            fh.write(text.encode("utf-8") if isinstance(text, str) else text)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        _unlink(tmp)
        raise
    return tmp


def _unlink(path: str | Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def write_atomic(path: str | Path, text: str | bytes) -> Path:
    """Write via a temporary file in the same directory and rename, so no half file is ever seen."""
    return write_all({Path(path): text})[0]


def write_all(files: dict[Path, str | bytes]) -> list[Path]:
    """Write every file or none: all are staged to temporary files first (a name the file system
    refuses, a full disk), and only when every one is staged are they renamed into place."""
    for p in files:
        if len(p.name.encode()) > NAME_MAX:
            raise OSError(errno.ENAMETOOLONG, os.strerror(errno.ENAMETOOLONG), str(p))
    staged: dict[Path, str] = {}
    try:
        for p, text in files.items():
            staged[p] = _staged(p, text)
        for p, tmp in staged.items():
            os.replace(tmp, p)
    except BaseException:
        for tmp in staged.values():
            _unlink(tmp)
        raise
    return list(files)


def write_files(out_dir: str | Path, files: dict[str, str]) -> list[Path]:
    """Write rendered files atomically into out_dir (created if missing); returns the paths."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    return write_all({d / name: text for name, text in files.items()})
