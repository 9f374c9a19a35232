"""Real autopilot SITL vehicles as child processes (for `mtsp-mav demo --sitl` and the SITL tests):
ArduCopter (`ardupilot-sitl`) and PX4 with its built-in SIH quadrotor (`px4-sitl`).

The launcher (`ardupilot-sitl`, see ../shared/sitl/README.md) runs the unmodified firmware
headless; each vehicle needs its own instance number N (TCP 5760 + 10 N and the simulator's
own ports), so instances are claimed with an exclusive lock file, which keeps parallel test
workers and other users of the machine apart. The ArduCopter process quits when its parent
exits, so it is started in its own session from the process that stays alive, and stopped with
SIGTERM (SIGKILL if it lingers). PX4 was seen to outlive a run killed without stopping it, so
the vehicle's processes inherit the lock: such an instance stays claimed until its firmware ends.

The two launchers differ only in their arguments and in who dials whom: ArduCopter sends to a
UDP port the ground station listens on (`udpin`); PX4 instance N listens on 18570 + N and answers
whoever talks to it (`udpout`). PX4 runs in real time and also uses /tmp/px4-sock-N and
/tmp/px4_lock-N, so its instance numbers (40-59 here) are locked with the same lock files.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Iterable

from ..core.errors import OperationError

ENV_VAR = "MTSP_ARDUPILOT_SITL"
PX4_ENV_VAR = "MTSP_PX4_SITL"
PX4_INSTANCES = range(40, 60)
LOCK_DIR = Path(tempfile.gettempdir())


def px4_install_problem(launcher: Path) -> str | None:
    """Why a PX4 launcher cannot start PX4, in one line (None if it looks whole): PX4's startup
    script runs its `px4-*` helper commands, which must be links to (or copies of) the binary;
    a copy that turned those links into plain files boots to "no autostart file found"."""
    helper = Path(launcher).parent / "px4" / "bin" / "px4-param"
    if not os.access(helper, os.X_OK):
        return (f"{helper} is not executable (the install lost its symlinks to px4); point "
                f"{PX4_ENV_VAR} at a launcher whose px4/bin/px4-* link to px4")
    return None


def px4_relinked(launcher: Path, cache_dir: Path = LOCK_DIR) -> Path:
    """A PX4 launcher that can start PX4: `launcher` itself when its install is whole; else, when
    its `px4-*` helpers are plain files naming their link target (a copy that flattened the
    symlinks), a private launcher under `cache_dir` whose helpers are real links again and whose
    binary, ROMFS and shim are links to the original. Built once, in a temporary directory
    renamed into place, so parallel test workers share it safely."""
    if px4_install_problem(launcher) is None:
        return launcher
    bin_dir = Path(launcher).parent / "px4" / "bin"
    targets = _flattened_links(bin_dir)
    if not targets:
        return launcher
    key = hashlib.sha256(str(Path(launcher).resolve()).encode()).hexdigest()[:12]
    final = cache_dir / f"mtsp-px4-relinked-{os.getuid()}-{key}"
    if not (final / "px4-sitl").is_file():
        _build_relinked(Path(launcher), targets, final)
    return final / "px4-sitl"


def _flattened_links(bin_dir: Path) -> dict[str, str]:
    """Each helper in `bin_dir` that is a small plain file holding the name of another file there
    (what a flattened symlink looks like) mapped to that name; empty if any helper is otherwise."""
    targets: dict[str, str] = {}
    for helper in sorted(bin_dir.glob("px4-*")):
        if helper.is_symlink() or helper.suffix == ".sh" or os.access(helper, os.X_OK):
            continue
        if helper.stat().st_size > 64:
            return {}
        name = helper.read_text(errors="replace").strip()
        if "/" in name or not (bin_dir / name).is_file():
            return {}
        targets[helper.name] = name
    return targets


def _build_relinked(launcher: Path, targets: dict[str, str], final: Path) -> None:
    """Lay out the relinked copy in a fresh directory and rename it to `final` (a racing builder's
    identical copy wins when it got there first)."""
    source = launcher.parent / "px4"
    staging = Path(tempfile.mkdtemp(prefix=final.name + ".", dir=final.parent))
    (staging / "px4" / "bin").mkdir(parents=True)
    shutil.copy2(launcher, staging / "px4-sitl")
    for entry in source.iterdir():
        if entry.name != "bin":
            (staging / "px4" / entry.name).symlink_to(entry.resolve())
    for entry in (source / "bin").iterdir():
        link = staging / "px4" / "bin" / entry.name
        if entry.name in targets:
            link.symlink_to(targets[entry.name])
        else:
            link.symlink_to(entry.resolve())
    try:
        staging.rename(final)
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        if not (final / "px4-sitl").is_file():
            raise


class SitlError(OperationError, RuntimeError):
    """No SITL binary, or no free instance: one line saying which."""


def find_launcher(explicit: str | os.PathLike | None = None, repo_root: Path | None = None, *,
                  env_var: str = ENV_VAR, name: str = "ardupilot-sitl") -> Path | None:
    """The ArduPilot SITL launcher: `explicit`, else $MTSP_ARDUPILOT_SITL, else ../shared/sitl/ardupilot-sitl
    beside the project; None if none of them exists. (`env_var`/`name` pick another launcher.)"""
    root = repo_root or Path(__file__).resolve().parents[2]
    for candidate in (explicit, os.environ.get(env_var), root.parent / "shared" / "sitl" / name):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return Path(candidate)
    return None


def find_px4_launcher(explicit: str | os.PathLike | None = None, repo_root: Path | None = None) -> Path | None:
    """The PX4 SITL launcher: `explicit`, else $MTSP_PX4_SITL, else ../shared/sitl/px4-sitl; None if
    absent. An install whose helper links were flattened is relinked privately (`px4_relinked`)."""
    found = find_launcher(explicit, repo_root, env_var=PX4_ENV_VAR, name="px4-sitl")
    return px4_relinked(found) if found else None


@dataclass(frozen=True)
class SitlSpec:
    """One vehicle: its home (lat, lon, alt AMSL, heading) and sysid."""

    sysid: int
    lat: float
    lon: float
    alt_m: float
    heading_deg: float = 0.0


class SitlVehicle:
    """One running ArduCopter SITL process streaming MAVLink to `udp_port` (connect with `url`)."""

    def __init__(self, launcher: Path, spec: SitlSpec, instance: int, lock: IO, *, speedup: float,
                 udp_port: int, workdir: Path) -> None:
        self.spec, self.instance, self.udp_port, self.workdir = spec, instance, udp_port, workdir
        self._lock = lock
        self.log_path = workdir / "sitl.log"
        self._spawn(self.launch_args(launcher, speedup))

    def launch_args(self, launcher: Path, speedup: float) -> list[str]:
        """The launcher's command line for this vehicle."""
        spec = self.spec
        return [str(launcher), "--workdir", str(self.workdir), "--instance", str(self.instance),
                "--sysid", str(spec.sysid), "--home", f"{spec.lat!r},{spec.lon!r},{spec.alt_m!r},{spec.heading_deg!r}",
                "--out", f"udp:127.0.0.1:{self.udp_port}", "--speedup", f"{speedup:g}"]

    def _spawn(self, args: list[str]) -> None:
        """Start the launcher holding the instance's lock too: the lock is then held while any process
        of the vehicle lives, so a run killed without stopping it (a SIGKILL, a CI job cancelled) leaves
        an instance that the next run skips instead of one it collides with."""
        keep = () if self._lock is None else (self._lock.fileno(),)
        with open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True, pass_fds=keep)

    @property
    def url(self) -> str:
        """Where the ground station listens for this vehicle."""
        return f"udpin:127.0.0.1:{self.udp_port}"

    @property
    def tcp_url(self) -> str:
        """The vehicle's other MAVLink port (SERIAL0), for an independent observer."""
        return f"tcp:127.0.0.1:{5760 + 10 * self.instance}"

    @property
    def observer_url(self) -> str:
        """A MAVLink port of the vehicle other than the ground station's, for an independent observer."""
        return self.tcp_url

    def alive(self) -> bool:
        return self.proc.poll() is None

    def kill(self) -> None:
        """Stop the vehicle at once (a vehicle lost mid-mission)."""
        if self.alive():
            self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.alive():
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        if self._lock is not None:
            self._lock.close()
            self._lock = None


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def claim_instance(candidates: Iterable[int]) -> tuple[int, IO]:
    """The first instance number whose lock file we can lock exclusively (kept until closed)."""
    for n in candidates:
        f = open(LOCK_DIR / f"mtsp-sitl-instance-{n}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return n, f
        except OSError:
            f.close()
    raise SitlError("no free SITL instance number (all lock files are held)")


class SitlFleet:
    """Several SITL copters started together; a context manager that always stops them."""

    vehicle_class: type[SitlVehicle] = SitlVehicle
    port_base = 15000          # ArduCopter: the ground station's UDP port is port_base + instance

    def __init__(self, specs: Iterable[SitlSpec], *, launcher: Path, speedup: float = 1.0,
                 instances: Iterable[int] = range(0, 20), workdir: Path | None = None) -> None:
        self.specs = list(specs)
        self.launcher, self.speedup, self.instances = launcher, speedup, list(instances)
        self._own_dir = workdir is None
        self.workdir = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="mtsp-sitl-"))
        self.vehicles: list[SitlVehicle] = []

    def __enter__(self) -> "SitlFleet":
        try:
            for spec in self.specs:
                n, lock = claim_instance(i for i in self.instances if i not in {v.instance for v in self.vehicles})
                wd = self.workdir / f"v{spec.sysid}"
                wd.mkdir(parents=True, exist_ok=True)
                self.vehicles.append(self.vehicle_class(self.launcher, spec, n, lock, speedup=self.speedup,
                                                        udp_port=self.port_base + n, workdir=wd))
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for v in self.vehicles:
            v.stop()
        if self._own_dir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def by_sysid(self, sysid: int) -> SitlVehicle:
        return next(v for v in self.vehicles if v.spec.sysid == sysid)


class Px4Vehicle(SitlVehicle):
    """One running PX4 SITL (SIH) process; it listens on UDP 18570 + instance (connect with `url`).
    PX4 runs in real time: `speedup` must be 1."""

    def launch_args(self, launcher: Path, speedup: float) -> list[str]:
        if speedup != 1.0:
            raise SitlError(f"PX4 SITL runs in real time only (speedup {speedup:g} asked)")
        spec = self.spec
        return [str(launcher), "--workdir", str(self.workdir), "--instance", str(self.instance),
                "--sysid", str(spec.sysid), "--home", f"{spec.lat!r},{spec.lon!r},{spec.alt_m!r}"]

    @property
    def url(self) -> str:
        """The ground station sends to the vehicle's port; PX4 answers to where it hears from."""
        return f"udpout:127.0.0.1:{self.udp_port}"

    @property
    def tcp_url(self) -> str:
        raise SitlError("PX4 SITL has no TCP MAVLink port")

    @property
    def observer_url(self) -> str:
        """PX4's API/offboard MAVLink instance (UDP 14580 + instance, px4-rc.mavlink): it answers whoever
        sends to it, whatever the ground-station link (which answers only the first address it hears) does."""
        return f"udpout:127.0.0.1:{14580 + self.instance}"


def px4_gcs_port(vehicle: "Px4Vehicle", timeout_s: float = 60.0) -> int:
    """A local UDP port PX4's ground-station link now sends to, for `udpin:127.0.0.1:PORT`.

    PX4's UDP link answers only the first address it hears from, for as long as it runs, so a second
    ground-station process (a second `mtsp-mav run`) cannot reach it with `udpout:`. Introduced from a
    port of our choosing (a GCS heartbeat from it until PX4 answers there), PX4 keeps streaming to that
    port, and every process that listens on it in turn is its ground station."""
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    hb = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    packet = hb.heartbeat_encode(mav2.MAV_TYPE_GCS, mav2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(hb)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            sock.sendto(packet, ("127.0.0.1", vehicle.udp_port))
            try:
                _, peer = sock.recvfrom(4096)
            except (socket.timeout, ConnectionRefusedError):
                continue
            if peer == ("127.0.0.1", vehicle.udp_port):
                return sock.getsockname()[1]
    raise SitlError(f"PX4 instance {vehicle.instance} did not answer on UDP {vehicle.udp_port} in {timeout_s:g} s")


class Px4Fleet(SitlFleet):
    """Several PX4 SITL copters (instances 40-59), started and always stopped together."""

    vehicle_class = Px4Vehicle
    port_base = 18570

    def __init__(self, specs: Iterable[SitlSpec], *, launcher: Path, instances: Iterable[int] = PX4_INSTANCES,
                 workdir: Path | None = None) -> None:
        super().__init__(specs, launcher=launcher, speedup=1.0, instances=instances, workdir=workdir)
