"""Mission upload benchmark: a 200-item mission to a mock ArduPilot over loopback UDP, clean and lossy.

    .venv/bin/python bench/bench_upload.py [--repeats 7] [--items 200] [--loss 0.2] [--no-write]

Each run is one `mission_client.upload` (COUNT ... ACK) timed by the client itself; every run's
result is checked against the vehicle's stored mission (MockFleet ground truth). Loss is applied
to both directions of the vehicle's link (`MockFleet.set_link_faults`). Medians and worst cases
go into bench/RESULTS.md under "Mission upload".
"""
from __future__ import annotations

import argparse
import asyncio
import dataclasses
import math
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from mtsp_mav.adapters.link.connection import mavlink  # noqa: E402
from mtsp_mav.adapters.link.mission_client import same_items, upload  # noqa: E402
from mtsp_mav.adapters.link.station import GroundStation  # noqa: E402
from mtsp_mav.core.scenario import scenario_from_dict  # noqa: E402
from sitl_mocks.fleet import MockFleet  # noqa: E402

from results import machine_line, replace_section  # noqa: E402

SCENARIO = scenario_from_dict({
    "name": "bench-upload", "origin": {"lat": 47.397742, "lon": 8.545594, "alt": 488.0},
    "vehicles": [{"id": "ap", "sysid": 1, "speed": 10.0, "autopilot": "ardupilot"}],
    "targets": [{"id": "T", "position": [100.0, 0.0]}],
    "sim": {"vehicles": {"ap": {"max_items": 1000}}},
})


def items(n: int) -> list[dict]:
    lat0, lon0 = 473977420, 85455940
    out = [dict(command=mavlink.MAV_CMD_NAV_WAYPOINT, x=lat0, y=lon0, z=0.0),
           dict(command=mavlink.MAV_CMD_NAV_TAKEOFF, x=0, y=0, z=30.0)]
    out += [dict(command=mavlink.MAV_CMD_NAV_WAYPOINT, x=lat0 + int((200 + 3 * i) * math.cos(i)),
                 y=lon0 + int((200 + 3 * i) * math.sin(i)), z=30.0 + i % 7) for i in range(n - 2)]
    return [dict(seq=s, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, current=0, autocontinue=1,
                 param1=0.0, param2=0.0, param3=0.0, param4=0.0, mission_type=0, **it) for s, it in enumerate(out)]


async def runs(fleet: MockFleet, mission: list[dict], repeats: int, loss: float) -> list:
    out = []
    async with GroundStation([fleet.endpoints["ap"].url]) as gs:
        await gs.wait_vehicle(1, 10)
        for _ in range(repeats):
            fleet.set_link_faults("ap", loss=loss)
            report = await upload(gs, 1, mission, vehicle="ap")
            fleet.clear_faults("ap")
            stored = [dataclasses.asdict(i) for i in fleet.stored_items("ap")]
            if not same_items(mission, stored, "ardupilot"):
                raise SystemExit("bench: the vehicle's stored mission differs from the one uploaded")
            out.append(report)
            await asyncio.sleep(0.3)   # let late duplicates drain before the next run
    return out


def summary(label: str, reports: list) -> str:
    secs = [r.seconds for r in reports]
    res = [r.resends for r in reports]
    verified = sum(r.verified_by_download for r in reports)
    return (f"| {label} | {statistics.median(secs):.3f} | {max(secs):.3f} | {statistics.median(res):.0f} | "
            f"{max(res)} | {verified} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--items", type=int, default=200)
    ap.add_argument("--loss", type=float, default=0.2)
    ap.add_argument("--no-write", action="store_true")
    a = ap.parse_args()
    mission = items(a.items)
    with MockFleet(SCENARIO, speedup=1.0, seed=11) as fleet:
        clean = asyncio.run(runs(fleet, mission, a.repeats, 0.0))
        lossy = asyncio.run(runs(fleet, mission, a.repeats, a.loss))
    rows = [summary("clean", clean), summary(f"{a.loss:.0%} loss both ways", lossy)]
    for label, rs in (("clean", clean), ("lossy", lossy)):
        print(label, " ".join(f"{r.seconds:.3f}s/{r.resends}" for r in rs))
    cmd = "`.venv/bin/python bench/bench_upload.py" + (f" --repeats {a.repeats}" if a.repeats != 7 else "") + \
          (f" --items {a.items}" if a.items != 200 else "") + (f" --loss {a.loss:g}" if a.loss != 0.2 else "") + "`"
    body = "\n".join([
        machine_line(), "", f"Command: {cmd}", "",
        f"One {a.items}-item mission uploaded (MISSION_COUNT to final MISSION_ACK) to a mock ArduPilot on 127.0.0.1 "
        f"UDP, {a.repeats} runs each; every run checked against the vehicle's stored mission. Seconds and resends: "
        f"median / worst. Aim: clean under 0.2 s, 20% loss under 3 s.", "",
        "| link | median s | worst s | median resends | worst resends | runs settled by download |",
        "|---|---|---|---|---|---|", *rows, "",
        "A run \"settled by download\" lost its final MISSION_ACK (20% of the time at 20% loss): ArduPilot answers "
        "the resent last item with ERROR, so the client downloads the whole mission (under the same loss) to "
        "check it; that download is where such a run's extra seconds go. Client pacing: resends after a few "
        "measured round trips (20 ms floor), no back-off while the vehicle is heard, and each unanswered "
        "round offers one more item beyond the last request (the mock's own re-request timer, 0.25 s of "
        "silence, never fires while we resend)."])
    print(body)
    if not a.no_write:
        replace_section("Mission upload", body)


if __name__ == "__main__":
    main()
