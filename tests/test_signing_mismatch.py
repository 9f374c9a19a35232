"""A run and its vehicles that disagree about signing are told so in one line, at once (issue 17:
a signed run against unsigned vehicles retried until its deadline without mentioning the key).
Mock vehicles over UDP; the three ways to disagree."""
from __future__ import annotations

import pytest

from mtsp_mav.app.cli import main
from sitl_mocks.fleet import MockFleet

from test_supervisor import scenario

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

KEY_A, KEY_B = bytes(range(32)), bytes(range(1, 33))


@pytest.mark.parametrize("vehicle_key,run_key,says", [
    (None, KEY_A, "sends unsigned packets, which this signed run refuses"),
    (KEY_B, KEY_A, "signs its packets with another key"),
    (KEY_A, None, "signs its packets, but this run has no signing key"),
])
def test_a_signing_mismatch_is_one_line_naming_the_key(tmp_path, monkeypatch, capsys, vehicle_key, run_key, says):
    monkeypatch.setenv("MTSP_MAV_STATE_DIR", str(tmp_path / "state"))
    monkeypatch.delenv("MTSP_MAV_SIGNING_KEY", raising=False)
    scn = scenario(**{"supervisor.ready_timeout": 60.0})
    f = tmp_path / "s.json"
    f.write_text(scn.model_dump_json(by_alias=True, exclude_none=True))
    args = ["run", str(f), "--journal", str(tmp_path / "run.jsonl"), "--quiet"]
    if run_key is not None:
        (tmp_path / "key").write_bytes(run_key)
        args += ["--signing-key", str(tmp_path / "key")]
    keys = {v.id: vehicle_key for v in scn.vehicles} if vehicle_key is not None else None
    with MockFleet(scn, speedup=1.0, seed=1, signing_keys=keys) as fleet:
        for v in scn.vehicles:
            args += ["--vehicle", f"{fleet.endpoints[v.id].sysid}={fleet.endpoints[v.id].url}"]
        status = main(args)
        modes = {v.id: fleet.vehicle(v.id).mode for v in scn.vehicles}
        armed = [fleet.vehicle(v.id).armed for v in scn.vehicles]
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert says in err[0] and "signing key" in err[0] and "vehicle sysid" in err[0]
    assert not any(armed), modes   # nothing was started
