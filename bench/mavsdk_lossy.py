"""Upload + check by download to MAVSDK's MissionRawServer through a lossy relay (issue 12).

Usage: .venv/bin/python bench/mavsdk_lossy.py [TRIALS] [ITEMS]
Relay: 20% loss each way, 10% duplicates, up to 20 ms jitter, seeded per trial. Prints, per trial,
the upload's outcome and seconds, then the download's, and a tally.
"""
from __future__ import annotations

import asyncio
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from link_helpers import free_udp_port, sample_items  # noqa: E402
from lossy_relay import LossyRelay  # noqa: E402
from mavsdk_helpers import mavsdk_vehicle  # noqa: E402
from mtsp_mav.adapters.link.mission_client import MissionError, download, same_items, upload  # noqa: E402
from mtsp_mav.adapters.link.station import GroundStation  # noqa: E402


async def trial(seed: int, n_items: int) -> tuple[str, float, str, float]:
    port = free_udp_port()
    with mavsdk_vehicle(port):
        relay = LossyRelay(("127.0.0.1", port), seed=seed)
        rport = await relay.start()
        items = sample_items(n_items)
        try:
            async with GroundStation([f"udpout:127.0.0.1:{rport}"]) as gs:
                await gs.wait_for(lambda: bool(gs.vehicles), 20.0)
                (sysid,) = list(gs.vehicles)
                t0 = time.monotonic()
                up = await _outcome(upload(gs, sysid, items, vehicle="mavsdk"))
                t1 = time.monotonic()
                try:
                    got = await download(gs, sysid, vehicle="mavsdk")
                    down = "ok" if same_items(items, got) else f"DIFFERS ({len(got)} items)"
                except MissionError as exc:
                    down = f"FAIL {exc}"
                return up, t1 - t0, down, time.monotonic() - t1
        finally:
            relay.close()


async def _outcome(transfer) -> str:
    try:
        await transfer
        return "ok"
    except MissionError as exc:
        return f"FAIL {exc}"


def main() -> None:
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    n_items = int(sys.argv[2]) if len(sys.argv) > 2 else 25
    ok = 0
    for seed in range(trials):
        up, tu, down, td = asyncio.run(trial(seed, n_items))
        ok += up == "ok" and down == "ok"
        print(f"seed {seed}: upload {up} {tu:.1f} s; download {down} {td:.1f} s", flush=True)
    print(f"{ok}/{trials} trials with upload and download both ok ({n_items} items)")


if __name__ == "__main__":
    main()
