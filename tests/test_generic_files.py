"""Generic vehicles (neither ArduPilot nor PX4: here MAVSDK's MissionRawServer, a real third-party
vehicle side) get the same items from a mission's `.plan` and its `.waypoints`: the mission
protocol's plain list, seq 0 the first mission item, no home item (README, "Upload and download")."""
import threading

import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

pytest.importorskip("mavsdk")

from mtsp_mav.app.cli import main  # noqa: E402
from mtsp_mav.core.export import plan_dumps, wpl_dumps  # noqa: E402
from mtsp_mav.core.mission import build_missions  # noqa: E402

from link_helpers import free_udp_port  # noqa: E402
from mavsdk_helpers import mavsdk_vehicle  # noqa: E402
from test_mission import hand_plan, scenario  # noqa: E402

KEYS = ("seq", "command", "x", "y", "param1", "param2")


def received_by_mavsdk(path) -> list[tuple]:
    """Upload `path` with `mtsp-mav upload` to a fresh MAVSDK vehicle; the items it received."""
    port = free_udp_port()
    got: list = []
    arrived = threading.Event()
    with mavsdk_vehicle(port, lambda result, plan, _ud: (got.append(plan), arrived.set())):
        assert main(["upload", str(path), "--connect", f"udpout:127.0.0.1:{port}", "--sysid", "1",
                     "--no-verify"]) == 0
        assert arrived.wait(10), "MAVSDK never reported the mission"
    return [tuple(getattr(it, k) for k in KEYS) for it in got[-1].mission_items]


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_plan_and_waypoints_put_the_same_items_on_a_generic_vehicle(autopilot, tmp_path, capsys):
    m = build_missions(scenario(autopilot), hand_plan())["a"]
    plan, wpl = tmp_path / "m.plan", tmp_path / "m.waypoints"
    plan.write_text(plan_dumps(m))
    wpl.write_text(wpl_dumps(m))
    from_plan, from_wpl = received_by_mavsdk(plan), received_by_mavsdk(wpl)
    assert "(generic)" in capsys.readouterr().out
    # independent expectation: the mission's own items, without ArduPilot's seq 0 home item
    body = m.items[1:] if autopilot == "ardupilot" else m.items
    want = [(i, it.command, it.x_lat_e7, it.y_lon_e7) for i, it in enumerate(body)]
    assert [g[:4] for g in from_plan] == want
    assert from_wpl == from_plan


def test_a_do_jump_goes_to_the_same_item_on_a_generic_vehicle(tmp_path, capsys):
    """An ArduPilot mission's DO_JUMP names its target by ArduPilot's seq (home at 0); a generic vehicle
    gets the list without the home item, so the target's seq there is one less (QGC's PlanManager
    subtracts 1 from a DO_JUMP's param1 for a vehicle without a home item). Checked on what MAVSDK got."""
    import dataclasses
    from mtsp_mav.core.mission import MissionItem
    m = build_missions(scenario("ardupilot"), hand_plan())["a"]
    target = next(it for it in m.items if it.command == 16 and it.seq > 1)
    jump = MissionItem(len(m.items), 2, 177, 0, 1, float(target.seq), 2.0, 0.0, 0.0, 0, 0, 0.0)
    m = dataclasses.replace(m, items=(*m.items, jump))
    plan, wpl = tmp_path / "j.plan", tmp_path / "j.waypoints"
    plan.write_text(plan_dumps(m))
    wpl.write_text(wpl_dumps(m))
    for path in (plan, wpl):
        got = received_by_mavsdk(path)
        (j,) = [g for g in got if g[1] == 177]
        (t,) = [g for g in got if g[0] == int(j[4])]
        assert (t[1], t[2], t[3]) == (target.command, target.x_lat_e7, target.y_lon_e7), path.name
    capsys.readouterr()
