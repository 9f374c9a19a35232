"""Bad input: one clear line naming the field and the problem, exit status 2, never a traceback."""
import copy
import json
import subprocess
import sys

import pytest
import yaml

from mtsp_mav.app.cli import main
from mtsp_mav.adapters.files import load_scenario

BASE = {
    "name": "t", "objective": "makespan",
    "vehicles": [{"id": "uav1", "sysid": 1, "speed": 10.0, "start": [0, 0]},
                 {"id": "uav2", "sysid": 2, "speed": 12.0, "start": [5, 0]}],
    "targets": [{"id": "A", "position": [35, 12], "velocity": [-0.8, -4.5]},
                {"id": "B", "position": [-30, 20], "velocity": [1, 2.4]}],
}


def _mutate(path, value):
    doc = copy.deepcopy(BASE)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


BAD = [
    ("unknown top key", _mutate(["colour"], "red"), ["colour", "unknown key"]),
    ("unknown vehicle key", _mutate(["vehicles", 0, "sped"], 3.0), ["vehicles[0].sped", "unknown key"]),
    ("missing speed", _mutate(["vehicles", 1, "speed"], KeyError), ["vehicles[1].speed", "missing"]),
    ("missing targets", _mutate(["targets"], KeyError), ["targets", "missing"]),
    ("missing position", _mutate(["targets", 1, "position"], KeyError), ["targets[1].position", "missing"]),
    ("speed is a string", _mutate(["vehicles", 0, "speed"], "fast"), ["vehicles[0].speed", "number", "fast"]),
    ("position wrong shape", _mutate(["targets", 0, "position"], [1, 2, 3]), ["targets[0].position"]),
    ("position of strings", _mutate(["targets", 0, "position"], ["a", 2]), ["targets[0].position[0]", "number"]),
    ("objective unknown", _mutate(["objective"], "fastest"), ["objective", "makespan", "total"]),
    ("duplicate vehicle id", _mutate(["vehicles", 1, "id"], "uav1"), ["vehicles[1].id", "duplicate", "uav1"]),
    ("duplicate target id", _mutate(["targets", 1, "id"], "A"), ["targets[1].id", "duplicate", "'A'"]),
    ("duplicate sysid", _mutate(["vehicles", 1, "sysid"], 1), ["vehicles[1].sysid", "sysid 1", "uav1"]),
    ("zero speed", _mutate(["vehicles", 0, "speed"], 0.0), ["vehicles[0].speed", "greater than or equal to 0.1"]),
    ("negative speed", _mutate(["vehicles", 1, "speed"], -3.0), ["vehicles[1].speed", "greater than or equal to 0.1"]),
    ("target too fast", _mutate(["targets", 1, "velocity"], [10.0, 0.0]),
     ["targets[1].velocity", "B", "uav1", "never catch"]),
    ("target as fast as vehicle", _mutate(["targets", 0, "velocity"], [6.0, 8.0]), ["targets[0].velocity", "A", "uav1"]),
    ("empty targets", _mutate(["targets"], []), ["targets", "at least one target"]),
    ("empty vehicles", _mutate(["vehicles"], []), ["vehicles", "at least one vehicle"]),
    ("nan speed", _mutate(["vehicles", 0, "speed"], float("nan")), ["vehicles[0].speed", "finite"]),
    ("inf position", _mutate(["targets", 0, "position"], [float("inf"), 0.0]), ["targets[0].position[0]", "finite"]),
    ("negative start time", _mutate(["vehicles", 0, "start_time"], -1.0), ["vehicles[0].start_time"]),
    ("bool as speed", _mutate(["vehicles", 0, "speed"], True), ["vehicles[0].speed", "number"]),
    ("bad planner method", _mutate(["planner"], {"method": "magic"}), ["planner.method"]),
    ("bad time limit", _mutate(["planner"], {"time_limit": -1.0}), ["planner.time_limit"]),
    ("origin latitude", _mutate(["origin"], {"lat": 95.0, "lon": 8.0}), ["origin.lat"]),
    # numpy's generators refuse it: only the methods that run the heuristic failed, with a line naming no field
    ("negative seed", _mutate(["planner"], {"seed": -1}), ["planner.seed", "greater than or equal to 0"]),
    # a probability at 1 only exact evidence reaches; under 0.5 a pass more likely outside would count
    ("confirm probability 1", _mutate(["mission"], {"confirm_probability": 1.0}),
     ["mission.confirm_probability", "less than 1"]),
    ("confirm probability 0.3", _mutate(["mission"], {"confirm_probability": 0.3}),
     ["mission.confirm_probability", "greater than or equal to 0.5"]),
    ("confirm probability percent", _mutate(["mission"], {"confirm_probability": "95%"}),
     ["mission.confirm_probability", "number"]),
]


def _run(tmp_path, doc, capsys, suffix=".yaml"):
    f = tmp_path / f"s{suffix}"
    f.write_text(json.dumps(doc) if suffix == ".json" else yaml.safe_dump(doc))
    code = main(["plan", str(f)])
    return code, capsys.readouterr()


@pytest.mark.parametrize("label,doc,needles", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_exit_2(tmp_path, capsys, label, doc, needles):
    code, out = _run(tmp_path, doc, capsys)
    assert code == 2
    assert out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_json_scenarios_are_accepted_and_checked(tmp_path, capsys):
    code, out = _run(tmp_path, BASE, capsys, suffix=".json")
    assert code == 0 and "uav1" in out.out
    code, out = _run(tmp_path, _mutate(["vehicles", 0, "speed"], -1.0), capsys, suffix=".json")
    assert code == 2 and "vehicles[0].speed" in out.err


def test_defaults_home_start_time_and_sysids(tmp_path):
    doc = copy.deepcopy(BASE)
    del doc["vehicles"][1]["sysid"]
    doc["targets"][0]["sysid"] = 2
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    s = load_scenario(f)
    assert s.vehicles[0].home_point == (0.0, 0.0) and s.vehicles[1].home_point == (5.0, 0.0)
    assert s.vehicles[0].start_time_s == 0.0
    assert s.vehicles[1].sysid == 3   # lowest sysid not taken by a vehicle or target


@pytest.mark.parametrize("number", ["1e3", "3.5e1", "2E-3", "-1e+2", "1.0e+300", "0.5e1", "1e-7", "30", "30.5"])
def test_yaml_reads_scientific_notation_as_json_does(number):
    # PyYAML's YAML 1.1 floats need a dot and a signed exponent; an operator writes 1e3 (yaml/pyyaml#173)
    from mtsp_mav.core.text import parse_yaml
    assert parse_yaml(f"x: {number}\ny: [{number}]\n", "s.yaml") == json.loads(f'{{"x": {number}, "y": [{number}]}}')


@pytest.mark.parametrize("text", ["1e", "e3", "1e3x", "1.2.3e4", "'1e3'"])
def test_yaml_strings_that_only_look_like_numbers_stay_strings(text):
    from mtsp_mav.core.text import parse_yaml
    assert parse_yaml(f"x: {text}", "s.yaml")["x"] == yaml.safe_load(f"x: {text}")["x"]


def test_a_scenario_in_scientific_notation_plans_as_the_same_scenario_in_decimals(tmp_path, capsys):
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump(BASE))
    sci = tmp_path / "sci.yaml"
    sci.write_text(plain.read_text().replace("speed: 10.0", "speed: 1e1").replace("- 35", "- 3.5e1")
                   .replace("-0.8", "-8e-1"))
    assert sci.read_text().count("e1") == 2 and "-8e-1" in sci.read_text()
    plans = []
    for f in (plain, sci):
        assert main(["plan", str(f), "--json"]) == 0
        plans.append(json.loads(capsys.readouterr().out))
        del plans[-1]["solve_seconds"]   # (a wall time)
    assert plans[0] == plans[1]


@pytest.mark.parametrize("text,needle", [("vehicles: [\n  - {id: a", "not valid YAML"), ("- 1\n- 2\n", "mapping")])
def test_unparsable_files(tmp_path, capsys, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    assert main(["plan", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


@pytest.mark.subprocess
def test_subprocess_no_traceback(tmp_path):
    """The installed entry point, end to end: exit 2, one line, no traceback, nothing on stdout."""
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_mutate(["targets", 0, "velocity"], [20.0, 0.0])))
    proc = subprocess.run([sys.executable, "-m", "mtsp_mav", "plan", str(f)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = subprocess.run([sys.executable, "-m", "mtsp_mav", "plan", str(f), "--time-limit", "-3"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--time-limit" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def _fleet(n_vehicles, target_sysids=(), vehicle_sysids=None):
    doc = copy.deepcopy(BASE)
    doc["vehicles"] = [{"id": f"v{i}", "speed": 10.0, "start": [i, 0]} for i in range(n_vehicles)]
    for i, sysid in (vehicle_sysids or {}).items():
        doc["vehicles"][i]["sysid"] = sysid
    for t, sysid in zip(doc["targets"], target_sysids):
        t["sysid"] = sysid
    return doc


@pytest.mark.parametrize("n, target_sysids, vehicle_sysids", [
    (254, (), None),                    # exactly MAVLink's 254: every one used
    (253, (7,), None),                  # one taken by a target
    (252, (1, 254), {100: 9}),          # taken at both ends and by a vehicle in the middle
])
def test_a_fleet_that_fits_in_254_sysids_gets_distinct_free_ones(n, target_sysids, vehicle_sysids):
    from mtsp_mav.core.scenario import scenario_from_dict
    s = scenario_from_dict(_fleet(n, target_sysids, vehicle_sysids))
    got = [v.sysid for v in s.vehicles]
    # the truth, counted here: vehicles without a sysid take the lowest free ones in order
    taken = set(target_sysids) | set((vehicle_sysids or {}).values())
    free = iter(x for x in range(1, 255) if x not in taken)
    want = [(vehicle_sysids or {}).get(i) or next(free) for i in range(n)]
    assert got == want and len(set(got) | set(target_sysids)) == n + len(target_sysids)


@pytest.mark.parametrize("n, target_sysids, index", [(255, (), 254), (254, (200,), 253), (300, (3, 4), 252)])
def test_more_vehicles_than_free_sysids_is_one_line_naming_the_first_left_without(tmp_path, capsys, n,
                                                                                     target_sysids, index):
    code, out = _run(tmp_path, _fleet(n, target_sysids), capsys)
    assert code == 2 and out.out == "" and "Traceback" not in out.err   # it was StopIteration
    (line,) = out.err.strip().splitlines()
    assert f"vehicles[{index}].sysid" in line and f"v{index}" in line and "254" in line


@pytest.mark.parametrize("suffix, text, words", [
    (".yaml", "name: t\nvehicles: [{id: u1, speed: 10}]\ntargets: [{id: A, position: [1, 2]}]\n"
              "vehicles: [{id: u2, speed: 12}]\n", ["line 4", "'vehicles' given twice", "line 2"]),
    (".yaml", "name: t\nvehicles:\n  - id: u1\n    speed: 10\n    speed: 1\ntargets: [{id: A, position: [1, 2]}]\n",
     ["line 5", "'speed' given twice"]),
    (".yaml", "name: t\nvehicles: [{id: u1, speed: 10}]\ntargets: [{id: A, position: [1, 2]}]\n"
              "planner: {method: exact, method: heuristic}\n", ["line 4", "'method' given twice"]),
    (".json", '{"name": "t", "vehicles": [{"id": "u1", "speed": 10}], "targets": [{"id": "A", "position": [1, 2]}],'
              ' "targets": [{"id": "B", "position": [5, 5]}]}', ["'targets' given twice"]),
    (".json", '{"name": "t", "vehicles": [{"id": "u1", "speed": 10, "speed": 1}],'
              ' "targets": [{"id": "A", "position": [1, 2]}]}', ["'speed' given twice"]),
], ids=["yaml top", "yaml vehicle", "yaml flow", "json top", "json vehicle"])
def test_a_key_given_twice_is_refused_in_yaml_and_json(tmp_path, capsys, suffix, text, words):
    """PyYAML and json.loads keep the last of two keys silently: a second `targets:` dropped the first
    list and the plan left those targets out."""
    f = tmp_path / f"s{suffix}"
    f.write_text(text)
    assert main(["plan", str(f)]) == 2
    out = capsys.readouterr()
    (line,) = out.err.strip().splitlines()
    assert out.out == "" and str(f) in line, line
    for w in words:
        assert w in line, line


def test_yaml_merge_keys_may_still_be_overridden(tmp_path):
    """`<<: *base` then a key of its own is YAML's override, not a key given twice."""
    f = tmp_path / "s.yaml"
    f.write_text("name: t\nvehicles:\n  - &base {id: u1, speed: 10, altitude: 40, start: [1, 2]}\n"
                 "  - {<<: *base, id: u2, speed: 12}\n  - {<<: [*base], id: u3}\n"
                 "targets: [{id: A, position: [1, 2]}]\n")
    s = load_scenario(f)
    got = [(v.id, v.speed_mps, v.altitude_m, v.start) for v in s.vehicles]
    assert got == [("u1", 10.0, 40.0, (1.0, 2.0)), ("u2", 12.0, 40.0, (1.0, 2.0)), ("u3", 10.0, 40.0, (1.0, 2.0))]


@pytest.mark.parametrize("written", ["NO", "no", "On", "yes", "off"])
def test_an_id_yaml_reads_as_a_boolean_says_to_quote_it(tmp_path, capsys, written):
    """A target named for Norway (`NO`) or a switch (`on`) is a boolean to YAML 1.1, and the line said only
    'input should be a valid string (got False)'. Quoted, the same id is taken as written."""
    f = tmp_path / "s.yaml"
    text = "name: t\nvehicles: [{id: u1, speed: 10}]\ntargets: [{id: %s, position: [1, 2]}]\n"
    f.write_text(text % written)
    assert main(["plan", str(f)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "targets[0].id" in line and "quote it" in line, line
    f.write_text(text % f'"{written}"')
    assert load_scenario(f).targets[0].id == written
