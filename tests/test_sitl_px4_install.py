"""The PX4 launcher lookup repairs an install whose helper symlinks were flattened into plain files
(as ../shared/sitl/px4 arrives on some machines) and leaves whole or otherwise broken installs be.
Checked on a fake install laid out like the real one, against the filesystem's own link resolution."""
from __future__ import annotations

import os
from pathlib import Path

from mtsp_mav.adapters.sitl import px4_install_problem, px4_relinked


def _fake_install(root: Path, *, flattened: bool, helper_text: str = "px4") -> Path:
    bin_dir = root / "px4" / "bin"
    bin_dir.mkdir(parents=True)
    (root / "px4" / "etc").mkdir()
    (root / "px4" / "bind_loopback.so").write_bytes(b"\0")
    binary = bin_dir / "px4"
    binary.write_text("#!/bin/sh\necho px4\n")
    binary.chmod(0o755)
    (bin_dir / "px4-alias.sh").write_text("# aliases\n")
    for name in ("px4-param", "px4-commander"):
        if flattened:
            (bin_dir / name).write_text(helper_text)
        else:
            (bin_dir / name).symlink_to("px4")
    launcher = root / "px4-sitl"
    launcher.write_text("#!/bin/sh\n")
    launcher.chmod(0o755)
    return launcher


def test_whole_install_is_used_as_it_is(tmp_path: Path) -> None:
    launcher = _fake_install(tmp_path / "shared", flattened=False)
    assert px4_relinked(launcher, cache_dir=tmp_path) == launcher


def test_flattened_helpers_are_relinked_to_the_binary(tmp_path: Path) -> None:
    launcher = _fake_install(tmp_path / "shared", flattened=True)
    assert px4_install_problem(launcher) is not None
    fixed = px4_relinked(launcher, cache_dir=tmp_path)
    assert fixed != launcher and px4_install_problem(fixed) is None
    binary = os.path.realpath(tmp_path / "shared" / "px4" / "bin" / "px4")
    for name in ("px4", "px4-param", "px4-commander"):
        assert os.path.realpath(fixed.parent / "px4" / "bin" / name) == binary
    assert os.path.realpath(fixed.parent / "px4" / "etc") == os.path.realpath(tmp_path / "shared" / "px4" / "etc")
    assert px4_relinked(launcher, cache_dir=tmp_path) == fixed, "built once, then reused"


def test_helpers_that_are_not_flattened_links_are_not_guessed_at(tmp_path: Path) -> None:
    launcher = _fake_install(tmp_path / "shared", flattened=True, helper_text="../../etc/passwd")
    assert px4_relinked(launcher, cache_dir=tmp_path) == launcher
    assert px4_install_problem(launcher) is not None
