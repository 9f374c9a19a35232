"""Issue 17, files and arguments: every hostile file or argument ends in one line and exit 2.

Each test is one case of the attack (a non-UTF-8 file, `[` x 100000, a position of 1e300, ...)
fed to the command an operator would run; the truth is the CLI contract: exit status 2,
exactly one line on stderr naming the file or field, no traceback, nothing written.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from mtsp_mav.app.cli import main
from sitl_mocks.__main__ import main as mocks_main

DEEP = "[" * 100_000
SCENARIO = Path("configs/paper_two_uav.yaml")


def one_line_exit_2(capsys, code: int, *words: str) -> str:
    """The CLI contract for bad input; returns the line."""
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def _upload(path: Path) -> list[str]:
    return ["upload", str(path), "--connect", "udpout:127.0.0.1:9", "--sysid", "1", "--timeout", "0.1"]


# -- non-UTF-8 files --------------------------------------------------------------------------

def test_non_utf8_yaml_scenario_for_plan(tmp_path, capsys):
    f = tmp_path / "l.yaml"
    f.write_bytes(b"name: caf\xe9\n")
    one_line_exit_2(capsys, main(["plan", str(f)]), str(f), "UTF-8")


def test_non_utf8_plan_json_for_export(tmp_path, capsys):
    f = tmp_path / "p.json"
    f.write_bytes(b'{"routes": [], "scenario": "caf\xe9"}')
    one_line_exit_2(capsys, main(["export", str(f), "--scenario", str(SCENARIO), "--out", str(tmp_path / "o")]),
                    str(f), "UTF-8")
    assert not (tmp_path / "o").exists()


def test_non_utf8_mission_file_for_upload(tmp_path, capsys):
    f = tmp_path / "m.plan"
    f.write_bytes(b'{"fileType": "Plan\xff"}')
    one_line_exit_2(capsys, main(_upload(f)), str(f), "UTF-8")


def test_non_utf8_mock_config(tmp_path, capsys):
    f = tmp_path / "mock.yaml"
    f.write_bytes(SCENARIO.read_bytes() + b"# caf\xe9\n")
    one_line_exit_2(capsys, mocks_main(["--scenario", str(f), "--duration", "1"]), str(f), "UTF-8")


# -- deep nesting ------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix,text", [(".json", DEEP), (".yaml", "name: " + DEEP), (".json", '{"a":' * 100_000)])
def test_deeply_nested_scenario_for_plan(tmp_path, capsys, suffix, text):
    f = tmp_path / f"deep{suffix}"
    f.write_text(text)
    one_line_exit_2(capsys, main(["plan", str(f)]), str(f), "nested")


def test_deeply_nested_plan_json_for_export(tmp_path, capsys):
    f = tmp_path / "plan.json"
    f.write_text('{"routes": ' + DEEP)
    one_line_exit_2(capsys, main(["export", str(f), "--scenario", str(SCENARIO), "--out", str(tmp_path / "o")]),
                    str(f), "nested")
    assert not (tmp_path / "o").exists()


def test_deeply_nested_mission_file_for_upload(tmp_path, capsys):
    f = tmp_path / "m.plan"
    f.write_text('{"fileType": "Plan", "mission": ' + DEEP)
    one_line_exit_2(capsys, main(_upload(f)), str(f), "nested")


def test_deeply_nested_journal_line_for_report(tmp_path, capsys):
    f = tmp_path / "run.jsonl"
    f.write_text(json.dumps({"event": "start", "t": 0}) + "\n" + '{"event": "x", "a": ' + DEEP + "\n"
                 + json.dumps({"event": "end", "t": 1}) + "\n")
    one_line_exit_2(capsys, main(["report", str(f)]), str(f), "line 2", "nested")
    assert not (tmp_path / "run.png").exists()


def test_deeply_nested_mock_config(tmp_path, capsys):
    f = tmp_path / "mock.yaml"
    f.write_text(SCENARIO.read_text() + "sim: " + DEEP + "\n")
    one_line_exit_2(capsys, mocks_main(["--scenario", str(f), "--duration", "1"]), str(f), "nested")


def _laughs(levels: int) -> str:
    """A "billion laughs" block: level i is ten aliases of level i - 1, 10**levels strings in all."""
    lines = ["  l0: &l0 [ha, ha, ha, ha, ha, ha, ha, ha, ha, ha]"]
    lines += [f"  l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def test_billion_laughs_in_a_scenario_is_read_in_its_size_not_expanded(tmp_path, capsys, monkeypatch):
    """Aliases share one object; the depth check walked every path (1e9 here) and plan never ended.
    It now plans at once, as the same scenario without the block (the aliases sit in `sim`, which
    only the mock fleet reads: so with no fleet installed). With the mocks installed, plan checks
    the section as demo does, and that too is one line at once (l0 is no key of theirs)."""
    import time

    import mtsp_mav.adapters.fleets as fleets
    plain = tmp_path / "plain.yaml"
    plain.write_text(SCENARIO.read_text())
    laughs = tmp_path / "laughs.yaml"
    laughs.write_text(SCENARIO.read_text() + "sim:\n" + _laughs(9))
    start = time.monotonic()
    one_line_exit_2(capsys, main(["plan", str(laughs), "--json"]), "sim.l0", "unknown key")
    assert time.monotonic() - start < 20
    monkeypatch.setattr(fleets, "entry_points", lambda **kw: [])
    assert main(["plan", str(plain), "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    start = time.monotonic()
    assert main(["plan", str(laughs), "--json"]) == 0
    assert time.monotonic() - start < 20
    got = json.loads(capsys.readouterr().out)
    assert [r["visits"] for r in got["routes"]] == [r["visits"] for r in want["routes"]]


@pytest.mark.parametrize("text, deep", [
    ("a: &a [*a]\n", True),                                               # contains itself
    ("x: &x " + "[" * 40 + "]" * 40 + "\ny: " + "[" * 30 + "*x" + "]" * 30 + "\n", True),   # 1 + 30 + 40 levels
    ("x: &x " + "[" * 40 + "]" * 40 + "\ny: " + "[" * 20 + "*x" + "]" * 20 + "\n", False),  # 1 + 20 + 40 = 61
])
def test_depth_through_an_alias_counts_the_path_it_is_reached_by(tmp_path, capsys, text, deep):
    """The deepest path decides, also when it runs through an anchor first met on a shallower one."""
    from mtsp_mav.core.text import InputFileError, parse_yaml
    if deep:
        with pytest.raises(InputFileError, match="nested deeper than 64"):
            parse_yaml(text, "s.yaml")
    else:
        assert parse_yaml(text, "s.yaml")["y"][0][0] is not None


# -- byte order marks (Windows editors and Excel's "CSV UTF-8" write one) ------------------------

BOM = b"\xef\xbb\xbf"


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_scenario_with_a_byte_order_mark_plans_as_without(tmp_path, capsys, suffix):
    import yaml
    doc = yaml.safe_load(SCENARIO.read_text())
    text = json.dumps(doc) if suffix == ".json" else SCENARIO.read_text()
    plans = []
    for name, data in (("plain", text.encode()), ("bom", BOM + text.encode())):
        f = tmp_path / f"{name}{suffix}"
        f.write_bytes(data)
        assert main(["plan", str(f), "--json"]) == 0, capsys.readouterr().err
        plan = json.loads(capsys.readouterr().out)
        del plan["solve_seconds"]   # (a wall time)
        plans.append(plan)
    assert plans[0] == plans[1] and plans[0]["status"] == "optimal"


def test_track_csv_with_a_byte_order_mark_reads_as_without(tmp_path):
    from mtsp_mav.adapters.track_files import read_tracks_csv
    text = "time,target,east,north\n0,A,1,2\n0.5,B,3,4\n"
    plain, marked = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text(text)
    marked.write_bytes(BOM + text.encode())
    reports = read_tracks_csv(marked)
    assert reports == read_tracks_csv(plain)
    assert [(r.target, r.t_s, r.east_m, r.north_m) for r in reports] == [("A", 0.0, 1.0, 2.0), ("B", 0.5, 3.0, 4.0)]


# -- extreme numbers ---------------------------------------------------------------------------

def _scenario_file(tmp_path: Path, edit) -> Path:
    import yaml
    doc = yaml.safe_load(SCENARIO.read_text())
    edit(doc)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f


@pytest.mark.parametrize("edit,field,bound", [
    (lambda d: d["targets"][0].update(position=[1e300, 0]), "targets[0].position[0]", "1000000"),
    (lambda d: d["vehicles"][0].update(start=[0, -1e300]), "vehicles[0].start[1]", "-1000000"),
    (lambda d: d["vehicles"][0].update(speed=1e-300), "vehicles[0].speed", "0.1"),
    (lambda d: d["vehicles"][0].update(start_time=1e300), "vehicles[0].start_time", "1000000"),
    (lambda d: d["vehicles"][0].update(altitude=1.0e308), "vehicles[0].altitude", "10000"),
    (lambda d: d["targets"][1].update(velocity=[700.0, 0]), "targets[1].velocity[0]", "300"),
    (lambda d: d.update(planner={"time_limit": 1e300}), "planner.time_limit", "1000000"),
])
def test_extreme_number_in_scenario_names_the_bound(tmp_path, capsys, edit, field, bound):
    f = _scenario_file(tmp_path, edit)
    one_line_exit_2(capsys, main(["plan", str(f)]), field, bound)


def test_extreme_east_in_replay_csv(tmp_path, capsys):
    f = tmp_path / "t.csv"
    f.write_text("time,target,east,north\n0,A,1e300,0\n")
    one_line_exit_2(capsys, main(["replay", str(f), "--scenario", str(SCENARIO), "--journal",
                                  str(tmp_path / "r.jsonl"), "--quiet"]), str(f), "'east'", "1e+06")
    assert not (tmp_path / "r.jsonl").exists()


# -- names and ids -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["/tmp/evil", "../../evil", "..", ".hidden", "a\\b"])
def test_scenario_name_that_is_a_path(tmp_path, capsys, name):
    f = _scenario_file(tmp_path, lambda d: d.update(name=name))
    one_line_exit_2(capsys, main(["plan", str(f)]), "name", "plain name")


@pytest.mark.parametrize("vid", ["uav\nwrote /etc/passwd", "uav\r", "uav\x1b[2J"])
def test_vehicle_id_with_a_control_character(tmp_path, capsys, vid):
    f = _scenario_file(tmp_path, lambda d: d["vehicles"][1].update(id=vid))
    one_line_exit_2(capsys, main(["export", str(f), "--out", str(tmp_path / "o")]), "vehicles[1].id",
                    "control character")
    assert not (tmp_path / "o").exists()


def test_export_second_vehicle_id_too_long_for_a_file_name(tmp_path, capsys):
    """Ids are bounded at the scenario, and the file name check is before anything is written."""
    f = _scenario_file(tmp_path, lambda d: d["vehicles"][1].update(id="u" * 280))
    one_line_exit_2(capsys, main(["export", str(f), "--out", str(tmp_path / "o")]), "vehicles[1].id")
    assert not (tmp_path / "o").exists()


def test_export_writes_every_file_or_none(tmp_path):
    """A name the file system refuses among the files: nothing of the others is left behind."""
    from mtsp_mav.adapters.files import write_files
    out = tmp_path / "o"
    out.mkdir()
    with pytest.raises(OSError):
        write_files(out, {"a-uav1.plan": "{}\n", "a-" + "u" * 300 + ".plan": "{}\n"})
    assert list(out.iterdir()) == []
    (out / "a-uav1.plan").write_text("old\n")
    with pytest.raises(OSError):
        write_files(out, {"a-uav1.plan": "new\n", "a-" + "u" * 300 + ".plan": "{}\n"})
    assert [p.name for p in out.iterdir()] == ["a-uav1.plan"] and (out / "a-uav1.plan").read_text() == "old\n"


def test_file_stem_too_long_for_a_file_name():
    from mtsp_mav.core.export import file_stem
    from mtsp_mav.core.mission import InvalidMissionError
    assert file_stem("s", "u" * 200) == "s-" + "u" * 200
    with pytest.raises(InvalidMissionError, match="longer than the 255"):
        file_stem("s", "u" * 250)


# -- upload of values a vehicle must not get or MAVLink cannot carry --------------------------

@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("exported")
    assert main(["export", str(SCENARIO), "--out", str(out)]) == 0
    return out


def _wpl_edit(src: Path, dst: Path, row: int, column: int, value: str) -> Path:
    lines = src.read_text().splitlines()
    fields = lines[row + 1].split("\t")
    fields[column] = value
    lines[row + 1] = "\t".join(fields)
    dst.write_text("\n".join(lines) + "\n")
    return dst


@pytest.mark.parametrize("column,value,words", [
    (8, "91", ["item 3", "latitude 91"]),
    (8, "300", ["item 3", "latitude 300"]),
    (9, "200", ["item 3", "longitude 200"]),
    (10, "nan", ["item 3", "altitude is nan"]),
    (10, "-500", ["item 3", "altitude -500"]),
    (10, "1e39", ["item 3", "z_alt_m 1e+39", "float32"]),
    (1, "5", ["item 3", "current and autocontinue must be 0 or 1"]),
    (11, "-1", ["item 3", "current and autocontinue must be 0 or 1"]),
    (3, "70000", ["item 3", "command 70000", "uint16"]),
    (2, "300", ["item 3", "frame 300", "uint8"]),
    (4, "1e39", ["item 3", "param1 1e+39", "float32"]),
])
def test_upload_of_a_mission_file_with_values_a_vehicle_must_not_get(exported, tmp_path, capsys, column, value, words):
    src = next(exported.glob("*uav1.waypoints"))
    f = _wpl_edit(src, tmp_path / "m.waypoints", 3, column, value)     # a NAV_WAYPOINT
    one_line_exit_2(capsys, main(_upload(f)), str(f), *words)


def test_upload_of_a_plan_file_with_latitude_300(exported, tmp_path, capsys):
    doc = json.loads(next(exported.glob("*uav1.plan")).read_text())
    doc["mission"]["items"][1]["params"][4] = 300.0
    f = tmp_path / "m.plan"
    f.write_text(json.dumps(doc))
    one_line_exit_2(capsys, main(_upload(f)), str(f), "latitude 300")


def test_upload_of_more_items_than_mavlink_can_count(exported, tmp_path, capsys):
    lines = next(exported.glob("*uav1.waypoints")).read_text().splitlines()
    row = lines[2].split("\t")
    rows = [lines[0], lines[1]] + ["\t".join([str(i)] + row[1:]) for i in range(1, 65537)]
    f = tmp_path / "m.waypoints"
    f.write_text("\n".join(rows) + "\n")
    one_line_exit_2(capsys, main(_upload(f)), str(f), "65537 items", "65535")


# -- report on valid JSON of the wrong shape ----------------------------------------------------

WRONG_SHAPES = [
    ('{"event": "catch", "t": 1}', "target"),
    ('{"event": "catch", "target": 5, "t": 1}', "target"),
    ('{"event": "catch", "target": "t1", "t": "x"}', "t"),
    ('{"event": "report", "target": ["a"], "east": 1, "north": 2}', "target"),
    ('{"event": "report", "target": "t1", "east": "1", "north": 2}', "east"),
    ('{"event": "vehicle", "vehicle": {"a": 1}, "east": 1, "north": 2}', "vehicle"),
    ('{"event": "home", "vehicle": "v1"}', "t"),
    ('{"event": "plan", "routes": [{"vehicle": "v1", "path": [[0, 0]]}]}', "routes[0].path[0]"),
    ('{"event": "plan", "routes": [{"path": [[0, 0, 0], [1, 1, 1]]}]}', "routes[0].vehicle"),
    ('{"event": "plan", "routes": "abc"}', "routes"),
    ('{"event": "start", "vehicles": [{"home": [0, 0]}]}', "vehicles[0].id"),
    ('{"event": "start", "obstacles": [{"id": "z", "polygon": []}]}', "obstacles[0].polygon"),
    ('{"event": "replan", "t": 1, "reasons": [1]}', "reasons[0]"),
    ('{"event": "summary", "targets": [{"caught_by": "v1"}], "vehicles": []}', "targets[0].id"),
    ('{"event": "summary", "targets": "x", "vehicles": []}', "targets"),
    ('{"event": "link_lost", "vehicle": ["v2"]}', "vehicle"),
    ('{"event": "summary", "targets": [], "vehicles": [], "makespan_planned": 1e309}', "makespan_planned"),
    # a probability is one: the summary prints it and sums 1 - p
    ('{"event": "catch", "target": "t1", "t": 1, "vehicle": "v1", "probability": 1.5}', "probability"),
    ('{"event": "catch_confirmed", "target": "t1", "vehicle": "v1", "probability": "high"}', "probability"),
    ('{"event": "summary", "targets": [{"id": "t1", "probability": -0.1}], "vehicles": []}', "targets[0].probability"),
]


@pytest.mark.parametrize("line,field", WRONG_SHAPES)
@pytest.mark.parametrize("as_json", [False, True])
def test_report_on_a_journal_record_of_the_wrong_shape(tmp_path, capsys, line, field, as_json):
    from test_runreport import _write_run
    f = _write_run(tmp_path / "run.jsonl", finished=False)
    count = len(f.read_text().splitlines())
    with open(f, "a") as fh:
        fh.write(line + "\n")
    png = tmp_path / "run.png"
    code = main(["report", str(f), "--png", str(png)] + (["--json"] if as_json else []))
    event = json.loads(line)["event"]
    one_line_exit_2(capsys, code, str(f), f"record {count + 1} ({event})", f"{field}:")
    assert not png.exists()


def test_report_on_a_well_formed_journal_still_works(tmp_path, capsys):
    from test_runreport import _write_run
    f = _write_run(tmp_path / "run.jsonl")
    assert main(["report", str(f), "--json", "--png", str(tmp_path / "run.png")]) == 0
    assert json.loads(capsys.readouterr().out)["makespan_realised"] == 22.5


# -- python -m sitl_mocks arguments and configs -------------------------------------------------

@pytest.mark.parametrize("argv,words", [
    (["--base-port", "65534"], ["--base-port", "65538", "past 65535"]),
    (["--speedup", "1e9"], ["--speedup", "at most 1000"]),
    (["--speedup", "inf"], ["--speedup", "at most 1000"]),
    (["--duration", "nan"], ["--duration"]),
    (["--duration", "inf"], ["--duration"]),
])
def test_mock_arguments_that_overflow_or_never_end(capsys, argv, words):
    one_line_exit_2(capsys, mocks_main(["--scenario", str(SCENARIO)] + argv), *words)


@pytest.mark.parametrize("sim,words", [
    ("{physics_dt: 1.0e-9}", ["sim.physics_dt", "0.001"]),
    ("{targets: {A: {legs: [{t: 0, velocity: [700.0, 0.0]}]}}}", ["sim.targets.A.legs[0].velocity[0]", "300"]),
    ("{targets: {A: {track: [{t: 0, pos: [0, 0]}, {t: 1, pos: [700, 0]}]}}}", ["sim.targets.A", "track[1]",
                                                                                "700 m/s", "300"]),
])
def test_mock_config_that_hangs_or_overflows_adsb(tmp_path, capsys, sim, words):
    f = tmp_path / "mock.yaml"
    f.write_text(SCENARIO.read_text() + f"sim: {sim}\n")
    one_line_exit_2(capsys, mocks_main(["--scenario", str(f), "--duration", "1"]), *words)
    one_line_exit_2(capsys, main(["demo", "--scenario", str(f), "--journal", str(tmp_path / "d.jsonl"), "--quiet"]),
                    *words)
    assert not (tmp_path / "d.jsonl").exists()
