"""Wiring for `mtsp-mav demo | replay | run`: ground station, vehicles (mock or real), journal, supervisor.

With mock vehicles (`demo`, and `replay` by default) the fleet runs in this process on a
stepped simulation clock that the supervisor advances, so a run is as fast as the machine
allows and the same inputs give the same journal. With real endpoints (`run`, or `replay
--vehicle`), mission time is wall time since the start.
"""
from __future__ import annotations

import asyncio
import contextlib
import signal
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence

from ..adapters.clocks import LiveDriver, SteppedDriver
from ..adapters.fleets import fleet_class
from ..adapters.journal import Journal
from ..adapters.link.signing import Signing
from ..adapters.link.station import GroundStation
from ..adapters.link.telemetry import StreamKeeper, rates_for_step
from ..adapters.link.vehicle_clock import VehicleClock
from ..adapters.link.waiting import cancelled
from ..adapters.report_sources import LiveReports, RecordedReports
from ..core.scenario import Scenario
from ..core.target_report import TargetReport
from .supervisor import Supervisor, SupervisorError


@dataclass(frozen=True)
class RunOptions:
    """What to run against and where to write."""

    mode: str                                        # demo | replay | run
    journal_path: Path
    vehicle_urls: dict[int, str] = field(default_factory=dict)   # sysid -> URL (real endpoints)
    target_urls: Sequence[str] = ()                  # further links that carry target reports
    recorded: Sequence[TargetReport] | None = None   # replay: the recorded target reports
    base_dir: Path | None = None                     # scenario file's folder, for the mocks' relative sim file: paths
    signing: Signing | None = None
    seed: int | None = None
    quiet: bool = False
    on_tick: Callable[[Supervisor], None] | None = None   # called at the start and after every tick (tests, live view)


def _log(opts: RunOptions):
    if opts.quiet:
        return lambda _msg: None
    return lambda msg: print(msg, file=sys.stderr, flush=True)


async def run_with_mocks(scenario: Scenario, opts: RunOptions, *, prepare=None) -> dict[str, Any]:
    """The supervisor against an in-process mock fleet on a stepped clock (demo, replay)."""
    MockFleet = fleet_class("mock")

    async with MockFleet(scenario, stepped=True, seed=opts.seed, base_dir=opts.base_dir) as fleet:
        if prepare is not None:
            prepare(fleet)
        vehicle_ids = [v.id for v in scenario.vehicles]
        target_ids = [t.id for t in scenario.targets]
        urls = [fleet.endpoints[v].url for v in vehicle_ids]
        live_targets = opts.recorded is None
        if live_targets:
            urls += [fleet.endpoints[t].url for t in target_ids]
        target_sysids = {fleet.target_sysid(t): t for t in target_ids} if live_targets else {}
        gs = GroundStation(urls, origin=scenario.anchor or fleet.origin, target_sysids=target_sysids,
                           link_timeout_s=scenario.supervisor.link_timeout_s, clock=fleet.clock.now,
                           signing=opts.signing)
        async with gs, StreamKeeper(gs, rates_for_step(scenario.supervisor.step_s), log=_log(opts)) as keeper:
            sysids = {v: fleet.endpoints[v].sysid for v in vehicle_ids}
            driver = SteppedDriver(fleet.clock, gs, list(sysids.values()), scenario.supervisor.step_s)
            # let heartbeats and first reports through before planning
            await _warm_up(driver, gs, keeper, list(sysids.values()))
            reports = LiveReports(gs) if live_targets else RecordedReports(opts.recorded or [])
            with Journal(opts.journal_path) as journal:
                sup = Supervisor(scenario, gs, driver, reports, journal, mode=opts.mode, sysids=sysids,
                                 log=_log(opts), on_tick=opts.on_tick)
                return await supervise(sup)


async def run_with_sitl(scenario: Scenario, opts: RunOptions, *, launcher: Path, speedup: float) -> dict[str, Any]:
    """The demo on real ArduCopter SITL copters (one per scenario vehicle, homed at its start) with
    the scenario's mock targets reporting over UDP: the loop runs as `run` does, on vehicle time."""
    MockFleet = fleet_class("mock")

    from ..adapters.sitl import SitlFleet, SitlSpec, free_udp_port
    origin = scenario.anchor
    specs = []
    for v in scenario.vehicles:
        lat, lon, _ = origin.to_geodetic(float(v.start[0]), float(v.start[1]), 0.0)
        specs.append(SitlSpec(v.sysid, lat, lon, origin.alt))
    copters = scenario.model_copy(update={"vehicles": [v.model_copy(update={"autopilot": "ardupilot"})
                                                       for v in scenario.vehicles]})
    # the target emitters' own scenario: the same targets, one idle mock vehicle on a sysid nobody uses
    emitters = scenario.model_copy(update={
        "vehicles": [scenario.vehicles[0].model_copy(update={"id": "idle", "sysid": 250})],
        "sim": {k: v for k, v in (scenario.sim or {}).items() if k != "vehicles"}})
    gcs_port = free_udp_port()
    with SitlFleet(specs, launcher=launcher, speedup=speedup) as sitl, \
            MockFleet(emitters, stepped=True, gcs=("127.0.0.1", gcs_port), seed=opts.seed, physics_dt=1.0,
                      base_dir=opts.base_dir) as targets:
        live = replace(opts, vehicle_urls={v.spec.sysid: v.url for v in sitl.vehicles},
                       target_urls=(f"udpin:127.0.0.1:{gcs_port}",), on_tick=targets_follow(targets, opts.on_tick))
        return await run_live(copters, live)


FOLLOW_S = 0.05   # wall seconds between steps of the mock targets' clock onto mission time


def targets_follow(targets: Any, then: Callable[[Supervisor], None] | None = None) -> Callable[[Supervisor], None]:
    """An on_tick that keeps stepped mock targets on mission time. SITL's --speedup is a ceiling
    (a busy machine runs it slower), so targets on their own clock would outrun the vehicles. The
    clock is stepped by a task of its own, not only at ticks: a tick held up (an upload waiting
    out a vehicle that died) must not freeze the targets while the copters fly on, and then jump
    them ahead all at once."""
    follower: list[asyncio.Task] = []

    def step(t: float) -> None:
        if t > targets.clock.now():
            targets.clock.advance_to(t)

    async def follow(sup: Supervisor) -> None:
        while True:
            step(sup.driver.now())
            await asyncio.sleep(FOLLOW_S)

    def tick(sup: Supervisor) -> None:
        if not follower:
            follower.append(asyncio.get_running_loop().create_task(follow(sup)))
        step(sup.t)
        if then is not None:
            then(sup)
    return tick


WARM_UP_STEPS = 50     # clock steps at most for the heartbeats, and again for the first positions
WARM_UP_WAIT_S = 5.0   # wall seconds the warm-up waits for each thing it needs (a busy machine is slow, not wrong)


async def _warm_up(driver: SteppedDriver, gs: GroundStation, keeper: StreamKeeper, sysids: Sequence[int]) -> None:
    """Before the first plan: every vehicle heard, its stream request answered, then its first
    position. Each step waits (bounded in wall time) for what it must bring instead of stepping on
    while the machine is busy: stepping on gave the first plan up to 10 s of mission time later on a
    loaded machine (the streams are asked for in wall time), so a run's result depended on the load."""
    for _ in range(WARM_UP_STEPS):
        if await gs.wait_for(lambda: all(s in gs.vehicles for s in sysids), WARM_UP_WAIT_S):
            break
        await driver.tick()
    await keeper.settled(sysids, WARM_UP_WAIT_S)
    for _ in range(WARM_UP_STEPS):
        if all(s in gs.vehicles and gs.vehicles[s].east_m is not None for s in sysids):
            return
        driver.expect(sysids)   # each step waits for the positions, even of a vehicle that sent none yet
        await driver.tick()


async def _wait_telemetry(gs: GroundStation, keeper: StreamKeeper, sysids: Sequence[int], timeout_s: float) -> None:
    """Every vehicle heard and sending positions with a fix, or a one-line error naming the first that is
    not; a vehicle that disagrees with the run about signing is named at once (it would never answer)."""
    def signing() -> str | None:
        return next((p for p in map(gs.signing_problem, sysids) if p is not None), None)
    if not await gs.wait_for(lambda: signing() is not None or (all(
            keeper.streaming(s) and gs.vehicles[s].east_m is not None for s in sysids if s in gs.vehicles)
            and all(s in gs.vehicles for s in sysids)), timeout_s) or signing() is not None:
        if signing() is not None:
            raise SupervisorError(signing())
        for s in sysids:
            if s not in gs.vehicles:
                raise SupervisorError(f"vehicle sysid {s}: no heartbeat within {timeout_s:g} s")
        for s in sysids:
            why = keeper.problem(s)
            if why is not None:
                raise SupervisorError(f"{why} within {timeout_s:g} s")
        for s in sysids:
            if gs.vehicles[s].east_m is None:
                raise SupervisorError(f"vehicle sysid {s}: no GPS fix within {timeout_s:g} s (positions are (0, 0))")


async def run_live(scenario: Scenario, opts: RunOptions) -> dict[str, Any]:
    """The supervisor against real endpoints, with wall-clock mission time."""
    urls = sorted(set(opts.vehicle_urls.values()) | set(opts.target_urls))
    target_sysids = {t.sysid: t.id for t in scenario.targets if t.sysid is not None}
    clock = VehicleClock(sysids=[v.sysid for v in scenario.vehicles])
    driver = LiveDriver(scenario.supervisor.step_s, clock)
    gs = GroundStation(urls, origin=scenario.anchor, target_sysids=target_sysids if opts.recorded is None else {},
                       link_timeout_s=scenario.supervisor.link_timeout_s, vehicle_clock=clock, signing=opts.signing)
    async with gs, StreamKeeper(gs, rates_for_step(scenario.supervisor.step_s), log=_log(opts)) as keeper:
        await _wait_telemetry(gs, keeper, [v.sysid for v in scenario.vehicles], scenario.supervisor.ready_timeout_s)
        reports = LiveReports(gs) if opts.recorded is None else RecordedReports(opts.recorded)
        with Journal(opts.journal_path) as journal:
            sup = Supervisor(scenario, gs, driver, reports, journal, mode=opts.mode, log=_log(opts),
                             on_tick=opts.on_tick)
            return await supervise(sup)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


async def supervise(sup: Supervisor) -> dict[str, Any]:
    """Run the loop to its end; every other way out goes through `Supervisor.finish` too, so the
    vehicles it flew are sent home and the summary is written: SIGINT or SIGTERM (the loop is
    cancelled, then RTL), or a fatal error once a vehicle flew (RTL, and the error in the summary;
    before any vehicle flew the error is raised as it is)."""
    task = asyncio.create_task(sup.run())
    stop = asyncio.Event()
    caught: list[str] = []
    loop = asyncio.get_running_loop()

    def on_signal(sig: signal.Signals) -> None:
        caught.append(sig.name)
        stop.set()
    installed = []
    for sig in STOP_SIGNALS:
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
            loop.add_signal_handler(sig, on_signal, sig)
            installed.append(sig)
    stopper = asyncio.create_task(stop.wait())
    try:
        done, _ = await asyncio.wait({task, stopper}, return_when=asyncio.FIRST_COMPLETED)
        if task not in done:
            await cancelled(task)
            with contextlib.suppress(asyncio.CancelledError):
                task.result()
            print(f"interrupted ({caught[0]}): commanding RTL for every vehicle", file=sys.stderr)
            return await sup.finish(caught[0])
        exc = task.exception()
        if exc is None:
            return task.result()
        if not any(sup.flown(f) for f in sup.fly.values()):
            raise exc
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"mtsp-mav: run failed: {why}: commanding RTL for every vehicle", file=sys.stderr)
        try:
            return await sup.finish(f"error: {why}")
        except Exception:
            raise exc from None   # (the way home failed too: the first error is the one to report)
    finally:
        stopper.cancel()
        for sig in installed:
            loop.remove_signal_handler(sig)
