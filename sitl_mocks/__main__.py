"""``python -m sitl_mocks --scenario FILE [--speedup 20] [--base-port 14550] [--gcs udp:HOST:PORT]``.

Starts every vehicle and target of a scenario, prints one line per endpoint
(``uav1 sysid=1 udp:127.0.0.1:14550``) and runs until Ctrl-C or SIGTERM. Bad input
gives one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import asyncio
import signal
import sys

from mtsp_mav.core.scenario import MAX_TIME_S, ScenarioError
from mtsp_mav.adapters.files import load_scenario

from .fleet import MockFleet, parse_udp_address

MAX_SPEEDUP = 1000.0     # as sim.speedup: beyond it the loop cannot keep up and never yields to Ctrl-C


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sitl_mocks", description=__doc__.splitlines()[0])
    p.add_argument("--scenario", required=True, help="scenario file (YAML or JSON)")
    p.add_argument("--speedup", type=float, default=None, help="simulation speed-up (default: sim.speedup or 1)")
    p.add_argument("--base-port", type=int, default=14550, help="first UDP port (vehicles first, then targets)")
    p.add_argument("--gcs", default=None, help="also push everything to this ground station, udp:HOST:PORT")
    p.add_argument("--seed", type=int, default=None, help="seed for noise and faults (default: sim.seed)")
    p.add_argument("--duration", type=float, default=None, help="stop after this many simulation seconds")
    return p


async def _run(fleet: MockFleet, duration: float | None) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with fleet:
        for ep in fleet.endpoints.values():
            print(ep.line(), flush=True)
        if duration is not None:
            fleet.clock.call_at(duration, stop.set)
        await stop.wait()


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.speedup is not None and not 0 < args.speedup <= MAX_SPEEDUP:
            raise ScenarioError(f"--speedup: must be above 0 and at most {MAX_SPEEDUP:g} (got {args.speedup:g})")
        if args.duration is not None and not 0 < args.duration <= MAX_TIME_S:
            raise ScenarioError(f"--duration: must be above 0 and at most {MAX_TIME_S:g} simulation seconds "
                                f"(got {args.duration:g})")
        if not 0 <= args.base_port < 65536:
            raise ScenarioError("--base-port: must be a UDP port number")
        gcs = None
        if args.gcs is not None:
            try:
                gcs = parse_udp_address(args.gcs)
            except ValueError as exc:
                raise ScenarioError(f"--{exc}") from None
        scenario = load_scenario(args.scenario)
        last = args.base_port + len(scenario.vehicles) + len(scenario.targets) - 1
        if args.base_port and last > 65535:
            raise ScenarioError(f"--base-port: {args.base_port} + {last - args.base_port} endpoints ends at port {last}, "
                                f"past 65535")
        fleet = MockFleet(scenario, speedup=args.speedup, seed=args.seed, base_port=args.base_port, gcs=gcs,
                          base_dir=__import__("pathlib").Path(args.scenario).parent)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        asyncio.run(_run(fleet, args.duration))
    except OSError as exc:
        print(f"error: cannot open UDP port: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
