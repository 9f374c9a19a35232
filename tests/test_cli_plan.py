"""`mtsp-mav plan`: the JSON document, the table and the plot."""
import json
import math

import pytest
from PIL import Image

from mtsp_mav.app.cli import main
from mtsp_mav.core.plan import plan_from_dict, plan_to_dict

from helpers import BAD_SIMS, brute_force, demo_refusal, spy_fleet_check, with_sim
from mtsp_mav.adapters.files import load_scenario


def test_plan_json_document(capsys):
    assert main(["plan", "configs/paper_single_uav.yaml", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"] == "paper-single-uav" and doc["objective"] == "makespan"
    assert doc["status"] == "optimal" and doc["method"] == "exact"
    assert math.isclose(doc["value"], brute_force(load_scenario("configs/paper_single_uav.yaml"))[0], rel_tol=1e-12)
    assert doc["lower_bound"] == doc["value"]
    (route,) = doc["routes"]
    assert [v["target"] for v in route["visits"]] == ["B", "C", "A"]
    assert route["path"][0] == [0.0, 0.0, 0.0] and route["path"][-1][:2] == [0.0, 0.0]
    assert route["path"][-1][2] == route["return_time"] == doc["value"]
    assert [p[2] for p in route["path"][1:-1]] == [v["time"] for v in route["visits"]]
    # the document reads back to the same plan
    assert plan_to_dict(plan_from_dict(doc)) == doc


def test_plan_table_and_plot(tmp_path, capsys):
    png = tmp_path / "two.png"
    assert main(["plan", "configs/paper_two_uav.yaml", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "O - C - A - O" in out and "O - B - O" in out and "optimal" in out
    with Image.open(png) as im:
        assert im.size[0] > 300 and im.size[1] > 300


def test_plot_bad_path_is_refused_before_planning(tmp_path, capsys):
    assert main(["plan", "configs/paper_two_uav.yaml", "--plot", str(tmp_path / "nodir" / "x.png")]) == 2
    assert "--plot" in capsys.readouterr().err


def test_plot_path_that_is_a_directory_is_refused_before_planning(tmp_path, capsys):
    d = tmp_path / "picture.png"
    d.mkdir()
    assert main(["plan", "configs/paper_two_uav.yaml", "--plot", str(d)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "--plot" in err and "is a directory" in err
    assert list(d.iterdir()) == []


def test_plot_that_cannot_be_written_is_one_line_and_nothing_printed(tmp_path, capsys, monkeypatch):
    """The write fails for real after the checks (another process takes the name as a directory):
    one line naming --plot, exit 2, no plan half printed, no staged file left behind."""
    import mtsp_mav.app.plot as plot
    png = tmp_path / "two.png"
    drawn = plot.plot_plan

    def draw_then_lose_the_name(scenario, plan):
        data = drawn(scenario, plan)
        png.mkdir()
        return data
    monkeypatch.setattr(plot, "plot_plan", draw_then_lose_the_name)
    for extra in ([], ["--json"]):
        if png.exists():
            png.rmdir()
        assert main(["plan", "configs/paper_two_uav.yaml", "--plot", str(png), *extra]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.startswith("mtsp-mav: error: --plot: cannot write") and err.count("\n") == 1, err
        assert [p.name for p in tmp_path.iterdir()] == ["two.png"] and list(png.iterdir()) == []


def test_negative_seed_is_refused_naming_the_flag(capsys):
    # numpy's default_rng(-1) raises "expected non-negative integer": that was the whole line
    assert main(["plan", "configs/paper_two_uav.yaml", "--method", "heuristic", "--seed", "-1"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "--seed" in err and "0 or more" in err
    assert main(["plan", "configs/paper_two_uav.yaml", "--method", "heuristic", "--seed", str(2**70), "--json",
                 "--time-limit", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert math.isclose(doc["value"], brute_force(load_scenario("configs/paper_two_uav.yaml"))[0], rel_tol=1e-9)


@pytest.mark.parametrize("sim", BAD_SIMS)
def test_sim_section_demo_refuses_is_refused_by_plan_with_the_same_line(tmp_path, capsys, sim):
    """The sim: section is the mocks', but `plan` is how an operator checks a file: a section `demo`
    refuses was accepted silently. Now plan refuses it first, before planning (nothing printed, no
    picture), with demo's very line; and that line is the mocks' own reader's, called here directly
    (relative track files from the scenario file's folder, as demo's fleet reads them)."""
    from mtsp_mav.core.errors import ScenarioError
    from sitl_mocks.config import sim_config
    f = with_sim(tmp_path, sim)
    png = tmp_path / "plan.png"
    for extra in ([], ["--json"]):
        assert main(["plan", str(f), "--plot", str(png), *extra]) == 2
        out, err = capsys.readouterr()
        assert out == "" and not png.exists()
        assert err == demo_refusal(f, tmp_path, capsys)
    scenario = load_scenario(f)
    with pytest.raises(ScenarioError) as exc:
        sim_config(scenario, source=scenario.name, base_dir=f.parent)
    assert err == f"mtsp-mav: error: {exc.value}\n"


def test_good_sim_section_is_checked_by_the_fleet_and_plans(tmp_path, capsys, monkeypatch):
    """A good section is judged by the fleet (not skipped) and the scenario plans as before."""
    checked = spy_fleet_check(monkeypatch)
    assert main(["plan", str(with_sim(tmp_path, "{seed: 3, targets: {A: {noise_m: 1.0}}}")), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "paper-two-uav"
    assert checked == ["paper-two-uav"]
    assert main(["plan", "configs/paper_two_uav.yaml", "--json"]) == 0     # no sim: section, nothing to check
    capsys.readouterr()
    assert checked == ["paper-two-uav"]


class _FleetWithoutCheck:
    """An installed fleet's entry point, whose fleet class offers no `check`."""

    @staticmethod
    def load() -> type:
        return type("Fleet", (), {})


@pytest.mark.parametrize("installed", [[], [_FleetWithoutCheck()]], ids=["no fleet", "fleet without check"])
def test_sim_section_is_the_fleets_to_judge(tmp_path, capsys, monkeypatch, installed):
    """On a machine without the mocks (or with a fleet that cannot check) the section is nobody's
    business: the file the mock fleet refuses plans."""
    import mtsp_mav.adapters.fleets as fleets
    f = with_sim(tmp_path, BAD_SIMS[0])
    assert main(["plan", str(f)]) == 2
    capsys.readouterr()
    monkeypatch.setattr(fleets, "entry_points", lambda **kw: installed)
    assert main(["plan", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "paper-two-uav"
