"""Start a scenario's vehicles and targets as mock MAVLink systems; in-process API.

Synchronous use (the fleet runs its own event loop in a background thread)::

    with MockFleet(scenario, speedup=20, seed=0) as fleet:
        url = fleet.endpoints["uav1"].url          # "udpout:127.0.0.1:PORT"
        fleet.vehicle("uav1").position             # true state snapshot
        fleet.set_link_faults("uav1", loss=0.3)

Async use (runs on the caller's loop, e.g. the supervisor)::

    async with MockFleet(scenario, stepped=True) as fleet:
        fleet.clock.advance(0.1)

Ports: ``base_port=0`` (default) binds each endpoint to a free port; otherwise vehicle
i gets ``base_port + i`` and target j ``base_port + len(vehicles) + j``.
"""
from __future__ import annotations

import asyncio
import threading
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, TypeVar

from mtsp_mav.core.geodesy import Origin
from mtsp_mav.core.scenario import Scenario
from mtsp_mav.adapters.files import load_scenario

from .clock import SimClock
from .config import SimConfig, sim_config, target_sysid_of
from .endpoint import MockTarget, MockVehicle, UdpLink
from .faults import LinkFaults
from .mission_server import Item
from .targets import ConstantVelocity, Legs, Motion, Track, TargetSim, read_track_csv
from .vehicle import VehicleParams, VehicleSim, VehicleSnapshot

T = TypeVar("T")
DEFAULT_ORIGIN = Origin(47.397742, 8.545594, 488.0)


@dataclass(frozen=True)
class Endpoint:
    """Where a ground station reaches one mock: ``url`` is for pymavlink (``udpout:``)."""

    id: str
    kind: Literal["vehicle", "target"]
    sysid: int
    compid: int
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"udpout:{self.host}:{self.port}"

    @property
    def mavsdk_url(self) -> str:
        return f"udpout://{self.host}:{self.port}"

    def line(self) -> str:
        return f"{self.id} sysid={self.sysid} udp:{self.host}:{self.port}"


def parse_udp_address(text: str) -> tuple[str, int]:
    """``udp:HOST:PORT`` / ``udpout:HOST:PORT`` / ``HOST:PORT`` -> (host, port)."""
    body = text.split("://", 1)[-1]
    for prefix in ("udpout:", "udpin:", "udp:"):
        if body.startswith(prefix):
            body = body[len(prefix):]
    host, _, port = body.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"gcs: expected udp:HOST:PORT, got {text!r}")
    return ("127.0.0.1" if host == "localhost" else host, int(port))


def _entity_seed(seed: int, name: str) -> int:
    return (seed * 1_000_003 + zlib.crc32(name.encode())) & 0xFFFFFFFF


class MockFleet:
    """Every vehicle and target of a scenario as MAVLink systems on 127.0.0.1 UDP ports."""

    def __init__(self, scenario: Scenario | str | Path, *, speedup: float | None = None, stepped: bool = False,
                 seed: int | None = None, base_port: int = 0, gcs: str | tuple[str, int] | None = None,
                 host: str = "127.0.0.1", base_dir: str | Path | None = None,
                 signing_keys: dict[str, bytes] | None = None, physics_dt: float | None = None) -> None:
        source: str | None = None      # check's default: the scenario's name
        if isinstance(scenario, (str, Path)):
            base_dir = base_dir if base_dir is not None else Path(scenario).parent
            source = str(scenario)
            scenario = load_scenario(scenario)
        self.scenario = scenario
        self.config: SimConfig = self.check(scenario, source=source, base_dir=base_dir)
        self.seed = self.config.seed if seed is None else seed
        self.speedup = self.config.speedup if speedup is None else speedup
        self.physics_dt = physics_dt or self.config.physics_dt
        self.clock = SimClock(self.speedup, stepped=stepped)
        self.origin = scenario.anchor or DEFAULT_ORIGIN
        self.host, self.base_port = host, base_port
        self.gcs = parse_udp_address(gcs) if isinstance(gcs, str) else gcs
        self.signing_keys = dict(signing_keys or {})
        self.endpoints: dict[str, Endpoint] = {}
        self.vehicles: dict[str, MockVehicle] = {}
        self.targets: dict[str, MockTarget] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._build()

    @staticmethod
    def check(scenario: Scenario, *, source: str | None = None, base_dir: str | Path | None = None) -> SimConfig:
        """The scenario's ``sim:`` section as this fleet reads it, validated without a socket or a
        thread: the product's ``plan``/``export``/``run``/``replay`` call this (through the entry point)
        so a bad section is refused there with the very line ``demo`` would give. ``source`` names the scenario
        in the message (default: its name, as for a fleet built from a Scenario); relative
        ``file:`` paths are taken from ``base_dir`` (default: the working directory)."""
        return sim_config(scenario, source=scenario.name if source is None else source, base_dir=base_dir)

    # -- construction -----------------------------------------------------------------
    def _build(self) -> None:
        s, cfg = self.scenario, self.config
        for v in s.vehicles:
            vc = cfg.vehicle(v.id)
            params = VehicleParams(vc.max_speed, vc.climb_rate, vc.descent_rate, vc.acceptance_radius,
                                   vc.rtl_altitude, vc.takeoff_altitude, vc.max_items, vc.telemetry_hz,
                                   boot_s=vc.boot_s, armable_after=vc.armable_after,
                                   disarm_delay=vc.disarm_delay, start_rejections=vc.start_rejections)
            assert v.sysid is not None
            sim = VehicleSim(v.id, v.sysid, v.autopilot, self.origin, tuple(v.home_point), tuple(v.start),
                             v.speed_mps, v.altitude_m, v.airborne, params)
            f = vc.faults
            key = self.signing_keys.get(v.id, vc.key_bytes)
            link = UdpLink(v.id, v.sysid, 1, self.clock, seed=_entity_seed(self.seed, "link:" + v.id), gcs=self.gcs,
                           faults=LinkFaults(f.loss, f.duplicate, f.reorder, f.latency, f.jitter), signing_key=key)
            link.link_lost_at = f.link_lost_at
            mock = MockVehicle(sim, link, self.clock, self.physics_dt)
            mock.heartbeat_stop_at = f.heartbeat_stop_at
            sim.mission.reject_next = f.reject_result
            self.vehicles[v.id] = mock
        sysids = target_sysid_of(s)
        for t in s.targets:
            tc = cfg.target(t.id)
            motion: Motion
            if tc.track is not None:
                motion = Track(tuple((p.t, p.pos[0], p.pos[1]) for p in tc.track))
            elif tc.legs is not None:
                motion = Legs(tuple(t.position), tuple((leg.t, leg.velocity) for leg in tc.legs))
            elif tc.file is not None:
                motion = read_track_csv(Path(tc.file), t.id, self.origin)
            else:
                motion = ConstantVelocity(tuple(t.position), tuple(t.velocity))
            sim_t = TargetSim(t.id, sysids[t.id], motion, self.origin, tc.altitude, tc.noise_m, tuple(tc.reports),
                              seed=_entity_seed(self.seed, "target:" + t.id))
            f = tc.faults
            link = UdpLink(t.id, sim_t.sysid, sim_t.compid, self.clock, seed=_entity_seed(self.seed, "link:" + t.id),
                           gcs=self.gcs, faults=LinkFaults(f.loss, f.duplicate, f.reorder, f.latency, f.jitter))
            self.targets[t.id] = MockTarget(sim_t, link, self.clock, tc.rate_hz, tc.heartbeat, tc.silent_at)

    def _links(self) -> list[tuple[str, str, UdpLink]]:
        return ([(i, "vehicle", m.link) for i, m in self.vehicles.items()]
                + [(i, "target", m.link) for i, m in self.targets.items()])

    # -- lifecycle ----------------------------------------------------------------------
    async def start_async(self) -> "MockFleet":
        """Open every socket and start the mocks on the running loop."""
        self._loop = asyncio.get_running_loop()
        try:
            for index, (ident, kind, link) in enumerate(self._links()):
                port = await link.open(self.host, self.base_port + index if self.base_port else 0)
                self.endpoints[ident] = Endpoint(ident, kind, link.sysid, link.compid, self.host, port)  # type: ignore[arg-type]
        except OSError:
            for _, _, link in self._links():
                link.close()
            raise
        self.clock.attach(self._loop)
        for mock in (*self.vehicles.values(), *self.targets.values()):
            mock.start()
        return self

    async def stop_async(self) -> None:
        for mock in (*self.vehicles.values(), *self.targets.values()):
            mock.stop()
        await self.clock.close()
        for _, _, link in self._links():
            link.close()
        await asyncio.sleep(0)

    async def __aenter__(self) -> "MockFleet":
        return await self.start_async()

    async def __aexit__(self, *exc: Any) -> None:
        await self.stop_async()

    def start(self) -> "MockFleet":
        """Run the fleet on its own event loop in a daemon thread; returns once the sockets are open."""
        ready = threading.Event()
        box: list[BaseException] = []
        loop = asyncio.new_event_loop()

        def run() -> None:
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self.start_async())
            except BaseException as exc:
                box.append(exc)
                ready.set()
                loop.close()
                return
            ready.set()
            loop.run_forever()
            loop.run_until_complete(self.stop_async())
            loop.close()

        self._thread = threading.Thread(target=run, name="mock-fleet", daemon=True)
        self._thread.start()
        if not ready.wait(30.0):
            raise TimeoutError("MockFleet: the fleet did not start within 30 s")
        if box:
            raise box[0]
        return self

    def stop(self) -> None:
        if self._thread is not None and self._loop is not None:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(10.0)
            self._thread = None

    def __enter__(self) -> "MockFleet":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # -- calls into the loop -------------------------------------------------------------
    def _call(self, fn: Callable[[], T]) -> T:
        loop = self._loop
        if loop is None or not loop.is_running():
            return fn()
        try:
            if asyncio.get_running_loop() is loop:
                return fn()
        except RuntimeError:
            pass

        async def wrapped() -> T:
            return fn()

        return asyncio.run_coroutine_threadsafe(wrapped(), loop).result(10.0)

    # -- ground truth ------------------------------------------------------------------------
    @property
    def urls(self) -> dict[str, str]:
        return {k: e.url for k, e in self.endpoints.items()}

    @property
    def sysids(self) -> dict[str, int]:
        return {k: e.sysid for k, e in self.endpoints.items()}

    def now(self) -> float:
        return self.clock.now()

    def advance(self, dt: float) -> float:
        """Stepped mode: move simulation time forward by dt (see SimClock.advance)."""
        return self.clock.advance(dt)

    def vehicle(self, vehicle_id: str) -> VehicleSnapshot:
        """Snapshot of a vehicle's true state (position in local metres e, n, up)."""
        return self._call(self.vehicles[vehicle_id].sim.snapshot)

    def stored_items(self, vehicle_id: str, mission_type: int = 0) -> tuple[Item, ...]:
        """The uploaded mission as the vehicle stores it (ArduPilot: home at 0); () if none.

        A download still reports ArduPilot's home-only mission (count 1) when this is ().
        """
        return self._call(lambda: self.vehicles[vehicle_id].sim.mission.stored(mission_type))

    def target_position(self, target_id: str, t: float | None = None) -> tuple[float, float]:
        """True (noise-free) local position of a target at sim time t (default now)."""
        mock = self.targets[target_id]
        return mock.sim.true_position(self.clock.now() if t is None else t)

    def target_sysid(self, target_id: str) -> int:
        return self.targets[target_id].sim.sysid

    # -- fault injection ------------------------------------------------------------------------
    def _link(self, ident: str) -> UdpLink:
        if ident in self.vehicles:
            return self.vehicles[ident].link
        if ident in self.targets:
            return self.targets[ident].link
        raise KeyError(f"no vehicle or target {ident!r}")

    def set_link_faults(self, ident: str, *, loss: float | None = None, duplicate: float | None = None,
                        reorder: float | None = None, latency: float | None = None,
                        jitter: float | None = None) -> LinkFaults:
        """Change a link's faults (unnamed ones keep their value); returns the new setting."""
        link = self._link(ident)
        changes = {k: v for k, v in (("loss", loss), ("duplicate", duplicate), ("reorder", reorder),
                                     ("latency_s", latency), ("jitter_s", jitter)) if v is not None}

        def apply() -> LinkFaults:
            new = link.faults.updated(**changes)
            link.set_faults(new)
            return new

        return self._call(apply)

    def clear_faults(self, ident: str) -> None:
        link = self._link(ident)
        self._call(lambda: link.set_faults(LinkFaults()))

    def reject_next_upload(self, vehicle_id: str, result: int = 4) -> None:
        """The next MISSION_COUNT is answered with MISSION_ACK(result) (4 NO_SPACE, 14 DENIED, ...)."""
        server = self.vehicles[vehicle_id].sim.mission
        self._call(lambda: setattr(server, "reject_next", result))

    def answer_stale_downloads(self, vehicle_id: str, downloads: int = 1) -> None:
        """After its next mission upload, the vehicle answers `downloads` downloads with the mission
        that upload replaced (as PX4 SITL once did, right after accepting an upload)."""
        server = self.vehicles[vehicle_id].sim.mission
        self._call(lambda: setattr(server, "stale_downloads", downloads))

    def stop_heartbeat_at(self, vehicle_id: str, t: float | None = None) -> None:
        """Stop the vehicle's HEARTBEATs from sim time t (default now); other traffic goes on."""
        mock = self.vehicles[vehicle_id]
        self._call(lambda: setattr(mock, "heartbeat_stop_at", self.clock.now() if t is None else t))

    def kill_link_at(self, ident: str, t: float | None = None) -> None:
        """Lose the link entirely (both ways) from sim time t (default now)."""
        link = self._link(ident)
        self._call(lambda: setattr(link, "link_lost_at", self.clock.now() if t is None else t))

    def restore_link(self, ident: str) -> None:
        link = self._link(ident)
        self._call(lambda: setattr(link, "link_lost_at", None))

    def silence_target(self, target_id: str, at: float | None = None) -> None:
        """The target stops reporting from sim time ``at`` (default now)."""
        mock = self.targets[target_id]
        self._call(lambda: setattr(mock, "silent_at", self.clock.now() if at is None else at))
