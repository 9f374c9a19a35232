"""A target's `sim.targets.<id>.file:` (the recorded track a mock target replays) is relative to the
scenario file, as the README says, for every command that reads the sim: section, from any working
directory: demo and replay built the fleet without the scenario's folder, so the file was looked up
from the working directory, and plan/export/run (which check the section as demo does) followed.
The runs themselves (demo, replay on the mocks) are in test_supervisor.py: they need UDP."""
import json
from pathlib import Path

import pytest

from mtsp_mav.app.cli import main

from helpers import BAD_SIMS, demo_refusal, with_sim, with_track_file

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """An empty working directory that is not the scenario's."""
    d = tmp_path / "elsewhere"
    d.mkdir()
    monkeypatch.chdir(d)
    return d


def _plan_json(tmp_path, capsys) -> Path:
    """A plan document of paper_two_uav (its sim: section is not the planner's business)."""
    assert main(["plan", str(REPO / "configs/paper_two_uav.yaml"), "--json"]) == 0
    f = tmp_path / "plan.json"
    f.write_text(capsys.readouterr().out)
    return f


# every command that reads a scenario, but demo (whose run needs sockets), as argv for (scenario, tmp_path)
COMMANDS = {
    "plan": lambda f, tmp: ["plan", str(f), "--json"],
    "export": lambda f, tmp: ["export", str(f), "--format", "wpl", "--out", str(tmp / "out")],
    "export plan": lambda f, tmp: ["export", str(tmp / "plan.json"), "--scenario", str(f), "--format", "wpl",
                                   "--out", str(tmp / "out")],
    "run": lambda f, tmp: ["run", str(f), "--journal", str(tmp / "run.jsonl")],
    "replay": lambda f, tmp: ["replay", "tracks/a.csv", "--scenario", str(f), "--journal", str(tmp / "run.jsonl"),
                              "--quiet"],
    "replay --vehicle": lambda f, tmp: ["replay", "tracks/a.csv", "--scenario", str(f), "--vehicle",
                                        "1=udpout:127.0.0.1:9", "--vehicle", "2=udpout:127.0.0.1:9",
                                        "--journal", str(tmp / "run.jsonl"), "--quiet"],
}


@pytest.mark.parametrize("command", COMMANDS)
def test_track_file_found_only_from_the_working_directory_is_refused_as_demo_refuses_it(
        tmp_path, capsys, elsewhere, command):
    """tracks/a.csv sits in the working directory, not beside the scenario: the README's rule says
    there is no such file, and every command says so with demo's one line (naming the field and the
    path looked for), exit 2, before any file is written or any vehicle is asked for. (The replay's
    own TRACKS argument is a command-line path: from the working directory, as before.)"""
    f = with_track_file(tmp_path / "scenario", tracks_in=elsewhere)
    assert (elsewhere / "tracks" / "a.csv").is_file() and not (f.parent / "tracks").exists()
    _plan_json(tmp_path, capsys)
    code = main(COMMANDS[command](f, tmp_path))
    err = capsys.readouterr().err
    assert code == 2, err
    assert err == demo_refusal(f, tmp_path, capsys)
    assert err == (f"mtsp-mav: error: paper-two-uav: sim.targets.A.file: no such file "
                   f"{str(f.parent / 'tracks' / 'a.csv')!r}\n")
    assert not (tmp_path / "out").exists() and not (tmp_path / "run.jsonl").exists()


def test_track_file_beside_the_scenario_is_accepted_from_another_working_directory(tmp_path, capsys, elsewhere):
    """The file beside the scenario, the working directory elsewhere: plan and export accept the
    scenario as they accept it without the file, and run gets past the sim: section to its own next
    question (which endpoints: the scenario gives none)."""
    f = with_track_file(tmp_path / "scenario")
    assert not (elsewhere / "tracks").exists()
    assert main(["plan", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "paper-two-uav"
    assert main(["export", str(f), "--format", "wpl", "--out", str(tmp_path / "out")]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["paper-two-uav-uav1.waypoints",
                                                                    "paper-two-uav-uav2.waypoints"]
    capsys.readouterr()
    assert main(["run", str(f), "--journal", str(tmp_path / "run.jsonl")]) == 2
    assert capsys.readouterr().err == ("mtsp-mav: error: run: no endpoint for vehicle uav1 "
                                       "(give --vehicle SYSID=URL or vehicles[].connect)\n")


def test_absolute_track_file_is_read_where_it_says(tmp_path, capsys, elsewhere):
    """An absolute path is no business of the scenario's folder: found there, accepted; gone, refused."""
    from helpers import with_sim
    track = with_track_file(tmp_path / "recorded").parent / "tracks" / "a.csv"
    f = with_sim(tmp_path / "recorded", f"{{targets: {{A: {{file: {str(track)!r}}}}}}}", name="abs.yaml")
    assert main(["plan", str(f), "--json"]) == 0
    capsys.readouterr()
    track.unlink()
    assert main(["plan", str(f), "--json"]) == 2
    assert capsys.readouterr().err == f"mtsp-mav: error: paper-two-uav: sim.targets.A.file: no such file {str(track)!r}\n"


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_demo_on_sitl_refuses_a_bad_sim_section_before_it_starts_a_copter(sim, tmp_path, capsys):
    """`demo --sitl` starts its copters before the target mocks read the sim: section; the section is
    checked first, so a bad one is demo's one line and no launcher ever runs (a stand-in launcher
    that leaves a mark if it is started)."""
    mark = tmp_path / "launched"
    launcher = tmp_path / "fake-sitl"
    launcher.write_text(f"#!/bin/sh\ntouch {mark}\nexit 1\n")
    launcher.chmod(0o755)
    f = with_sim(tmp_path, sim)
    line = demo_refusal(f, tmp_path, capsys)
    journal = tmp_path / "sitl.jsonl"
    assert main(["demo", "--scenario", str(f), "--sitl", str(launcher), "--journal", str(journal), "--quiet"]) == 2
    assert capsys.readouterr().err == line
    assert not mark.exists() and not journal.exists()
