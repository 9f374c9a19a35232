"""SITL instance numbers stay claimed while any process of a vehicle lives, even when the run that
started it died without stopping it (as a cancelled CI job leaves PX4 running): the next run must
skip that instance, not start a second firmware on its ports. Checked with a fake launcher that,
like PX4's, leaves the firmware running in a child of its own, against the kernel's own flock."""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

from mtsp_mav.adapters import sitl


def _fake_launcher(root: Path) -> Path:
    """A launcher whose 'firmware' (a sleep) outlives it, writing the firmware's pid to its workdir."""
    launcher = root / "fake-sitl"
    launcher.write_text('#!/bin/sh\nsleep 60 &\necho $! > "$2/firmware.pid"\nwait\n')
    launcher.chmod(0o755)
    return launcher


def _firmware_pid(workdir: Path, deadline_s: float = 10.0) -> int:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        text = (workdir / "firmware.pid").read_text().strip() if (workdir / "firmware.pid").exists() else ""
        if text:
            return int(text)
        time.sleep(0.01)
    raise AssertionError("the fake launcher never started its firmware")


def _claim_when_free(n: int, deadline_s: float = 10.0):
    end = time.monotonic() + deadline_s
    while True:
        try:
            return sitl.claim_instance([n])
        except sitl.SitlError:
            if time.monotonic() > end:
                raise
            time.sleep(0.01)


def test_an_orphaned_firmware_keeps_its_instance_claimed(tmp_path, monkeypatch):
    monkeypatch.setattr(sitl, "LOCK_DIR", tmp_path)
    n, lock = sitl.claim_instance([7])
    workdir = tmp_path / "v1"
    workdir.mkdir()
    vehicle = sitl.SitlVehicle(_fake_launcher(tmp_path), sitl.SitlSpec(1, 47.0, 8.0, 400.0), n, lock,
                               speedup=1.0, udp_port=9, workdir=workdir)
    firmware = _firmware_pid(workdir)
    try:
        # the run dies without stop(): its own copy of the lock goes, and so does the launcher
        vehicle._lock.close()
        vehicle._lock = None
        vehicle.proc.kill()
        vehicle.proc.wait(timeout=10)
        os.kill(firmware, 0)   # the firmware still runs, orphaned
        with pytest.raises(sitl.SitlError, match="no free SITL instance"):
            sitl.claim_instance([7])
    finally:
        os.kill(firmware, signal.SIGKILL)
    m, again = _claim_when_free(7)   # the instance is free once its last process is gone
    assert m == 7
    again.close()


def test_a_stopped_vehicle_frees_its_instance(tmp_path, monkeypatch):
    monkeypatch.setattr(sitl, "LOCK_DIR", tmp_path)
    n, lock = sitl.claim_instance([3])
    workdir = tmp_path / "v1"
    workdir.mkdir()
    launcher = tmp_path / "quiet-sitl"
    launcher.write_text("#!/bin/sh\nexec sleep 60\n")   # (a launcher that execs its firmware, as ArduCopter's)
    launcher.chmod(0o755)
    vehicle = sitl.SitlVehicle(launcher, sitl.SitlSpec(1, 47.0, 8.0, 400.0), n, lock, speedup=1.0, udp_port=9,
                               workdir=workdir)
    with pytest.raises(sitl.SitlError):
        sitl.claim_instance([3])
    vehicle.stop()
    m, again = _claim_when_free(3)
    assert m == 3
    again.close()
