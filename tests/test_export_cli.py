"""`mtsp-mav export`: files per vehicle from a scenario or a plan JSON; bad input is one line, exit 2, no files."""
import json

import pytest
import yaml
from pymavlink import mavwp

from mtsp_mav.app.cli import main
from mtsp_mav.core.export import plan_loads, wpl_loads

from helpers import BAD_SIMS, demo_refusal, spy_fleet_check, with_sim

TWO = "configs/paper_two_uav.yaml"


def test_export_scenario_writes_both_formats(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", TWO, "--format", "both", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["paper-two-uav-uav1.plan", "paper-two-uav-uav1.waypoints",
                     "paper-two-uav-uav2.plan", "paper-two-uav-uav2.waypoints"]
    printed = capsys.readouterr().out.splitlines()
    assert sorted(printed) == sorted(f"wrote {out / n}" for n in names)
    plan = plan_loads((out / "paper-two-uav-uav1.plan").read_text())
    wpl = wpl_loads((out / "paper-two-uav-uav1.waypoints").read_text())
    assert [it.command for it in plan.items] == [it.command for it in wpl.items]
    assert [(it.x_lat_e7, it.y_lon_e7) for it in plan.items] == [(it.x_lat_e7, it.y_lon_e7) for it in wpl.items]
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out / "paper-two-uav-uav2.waypoints")) == len(wpl_loads(
        (out / "paper-two-uav-uav2.waypoints").read_text()).items)


def test_export_plan_json_with_scenario(tmp_path, capsys):
    assert main(["plan", TWO, "--json"]) == 0
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(capsys.readouterr().out)
    assert main(["export", str(plan_file), "--scenario", TWO, "--format", "wpl", "--out", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.waypoints")) == ["paper-two-uav-uav1.waypoints",
                                                                    "paper-two-uav-uav2.waypoints"]
    assert not list(tmp_path.glob("*.plan"))


def _one_line_error(capsys):
    err = capsys.readouterr().err
    assert err.startswith("mtsp-mav: error: ") and err.count("\n") == 1
    return err


def test_plan_json_without_scenario_is_refused(tmp_path, capsys):
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps({"scenario": "x", "routes": []}))
    out = tmp_path / "out"
    assert main(["export", str(plan_file), "--out", str(out)]) == 2
    assert "--scenario" in _one_line_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("origin"), "no origin"),
    (lambda d: d["mission"].update(max_items=4), "vehicle uav1: mission has 8 items, more than mission.max_items 4"),   # home, takeoff, speed, (intercept, run-out) x 2, RTL
])
def test_bad_scenario_exits_2_and_writes_nothing(tmp_path, capsys, edit, message):
    doc = yaml.safe_load(open(TWO))
    edit(doc)
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    assert main(["export", str(scen), "--out", str(out)]) == 2
    assert message in _one_line_error(capsys)
    assert not out.exists()


def test_one_bad_vehicle_blocks_every_file(tmp_path, capsys):
    """uav2's mission (5 items) fits, uav1's (6) does not: no file is written for either."""
    doc = yaml.safe_load(open(TWO))
    doc["mission"]["max_items"] = 5            # uav2 needs 5 items, uav1 needs 6
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump(doc))
    assert main(["export", str(scen), "--out", str(tmp_path)]) == 2
    assert "vehicle uav1" in _one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_bad_arguments(tmp_path, capsys):
    assert main(["export", TWO, "--format", "kml", "--out", str(tmp_path)]) == 2
    _one_line_error(capsys)
    assert main(["export", TWO, "--scenario", TWO, "--out", str(tmp_path)]) == 2
    assert "only for a plan JSON" in _one_line_error(capsys)
    f = tmp_path / "file"
    f.write_text("")
    assert main(["export", TWO, "--out", str(f)]) == 2
    assert "not a directory" in _one_line_error(capsys)
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    assert main(["export", str(broken), "--out", str(tmp_path)]) == 2
    assert "not valid JSON" in _one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.json", "file"]


def test_plan_of_another_scenario_is_refused(tmp_path, capsys):
    assert main(["plan", "configs/paper_single_uav.yaml", "--json"]) == 0
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(capsys.readouterr().out)
    assert main(["export", str(plan_file), "--scenario", TWO, "--out", str(tmp_path / "o")]) == 2
    assert "made for scenario 'paper-single-uav'" in _one_line_error(capsys)
    assert not (tmp_path / "o").exists()


def _plan_of_two(tmp_path, capsys):
    assert main(["plan", TWO, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    return doc, tmp_path / "plan.json"


def _edited_two(tmp_path, edit):
    doc = yaml.safe_load(open(TWO))
    edit(doc)
    scen = tmp_path / "edited.yaml"
    scen.write_text(yaml.safe_dump(doc))
    return scen, doc


@pytest.mark.parametrize("edit", [
    lambda d: d["vehicles"][0].update(start=[100, 100], home=[0, 0]),   # moved: the intercepts are not where it flies
    lambda d: d["vehicles"][0].update(speed=5.0),                       # slower: DO_CHANGE_SPEED and times disagree
    lambda d: d["targets"][0].update(velocity=[4.0, 4.0]),              # the target goes elsewhere
], ids=["vehicle moved", "vehicle slower", "target velocity"])
def test_plan_of_the_scenario_before_an_edit_is_refused(tmp_path, capsys, edit):
    """The plan names the scenario, but its vehicles or targets changed since: the missions would fly to
    where the targets were planned to be. Refused naming the vehicle and catch, with the catch time the
    scenario now gives, computed here in closed form."""
    from helpers import scalar_catch
    plan, plan_file = _plan_of_two(tmp_path, capsys)
    plan_file.write_text(json.dumps(plan))
    scen, doc = _edited_two(tmp_path, lambda d: (edit(d), d["mission"].update(finish="land")))   # land: a moved
    # start is not its home, and rtl would be refused for that alone
    out = tmp_path / "out"
    assert main(["export", str(plan_file), "--scenario", str(scen), "--out", str(out)]) == 2
    line = _one_line_error(capsys)
    assert not out.exists()
    route = plan["routes"][0]              # uav1's first catch, now
    v = doc["vehicles"][0]
    first = next(t for t in doc["targets"] if t["id"] == route["visits"][0]["target"])
    t_now = scalar_catch(tuple(v["start"]), 0.0, tuple(first["position"]), tuple(first.get("velocity", (0, 0))),
                         v["speed"])
    if abs(t_now - route["visits"][0]["time"]) > 1e-6:
        assert f"vehicle uav1 catches {first['id']} at {route['visits'][0]['time']:.6g} s in the plan but at " \
               f"{t_now:.6g} s" in line, line
    else:   # uav1's first catch is unchanged: a later one is named
        assert "vehicle uav1 catches" in line and "in the plan but at" in line, line


@pytest.mark.parametrize("edit, words", [
    (lambda p: p["routes"].append(json.loads(json.dumps(p["routes"][0]))), "two routes for vehicle uav1"),
    (lambda p: p["routes"][1]["visits"].append(p["routes"][0]["visits"][0]), "caught twice"),
    (lambda p: p["routes"][0]["visits"].pop(), "caught by no route"),
    (lambda p: p["routes"][0].update(vehicle=["uav1"]), "routes[0].vehicle is list, not a string id"),
    (lambda p: p["routes"][0]["visits"][0].update(target={"id": "A"}), "routes[0].visits[0].target is dict"),
], ids=["route twice", "target twice", "target left out", "vehicle not a string", "target not a string"])
def test_plan_that_does_not_cover_its_scenario_is_refused(tmp_path, capsys, edit, words):
    """A route silently replaced the other, a target left out, or an id that is no string (a traceback)."""
    plan, plan_file = _plan_of_two(tmp_path, capsys)
    edit(plan)
    plan_file.write_text(json.dumps(plan))
    out = tmp_path / "out"
    assert main(["export", str(plan_file), "--scenario", TWO, "--out", str(out)]) == 2
    assert words in _one_line_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_sim_section_demo_refuses_is_refused_before_planning_and_writes_nothing(tmp_path, capsys, sim):
    """export of a scenario accepted a sim: section demo refuses; now it is demo's line, exit 2, no files."""
    f = with_sim(tmp_path, sim)
    out = tmp_path / "out"
    assert main(["export", str(f), "--out", str(out)]) == 2
    assert _one_line_error(capsys) == demo_refusal(f, tmp_path, capsys)
    assert not out.exists()


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_sim_section_demo_refuses_is_refused_with_a_plan_too(tmp_path, capsys, sim):
    """export PLAN.json --scenario FILE loaded the scenario without asking the fleet, so it wrote
    missions for a file plan, run and demo refuse; now it is demo's line too, and no files."""
    assert main(["plan", TWO, "--json"]) == 0
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(capsys.readouterr().out)
    f = with_sim(tmp_path, sim)
    out = tmp_path / "out"
    assert main(["export", str(plan_file), "--scenario", str(f), "--out", str(out)]) == 2
    assert _one_line_error(capsys) == demo_refusal(f, tmp_path, capsys)
    assert not out.exists()


def test_good_sim_section_is_checked_by_the_fleet_and_exports(tmp_path, capsys, monkeypatch):
    checked = spy_fleet_check(monkeypatch)
    out = tmp_path / "out"
    assert main(["export", str(with_sim(tmp_path, "{seed: 3, targets: {A: {noise_m: 1.0}}}")), "--format", "wpl",
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["paper-two-uav-uav1.waypoints", "paper-two-uav-uav2.waypoints"]
    assert checked == ["paper-two-uav"]
