"""Issue 13's failure chain and issue 17's supervisor faults, each against the mocks (sitl_mocks)
with the project's default mission and supervisor settings; the fault is injected into the mock
vehicle at a fixed mission time, and the truth is the mocks' own positions."""
import math

from mtsp_mav.core.scenario import scenario_from_dict
from test_supervisor import run as run_supervised
import pytest

pytestmark = pytest.mark.udp   # real MAVLink over loopback UDP

ORIGIN = {"lat": 47.397742, "lon": 8.545594, "alt": 488.0}


def scenario(vehicles=None, targets=None, targets_sim=None, mission=None, **sim):
    vehicles = vehicles or [{"id": "a", "sysid": 1, "speed": 10.0, "start": [0, 0], "autopilot": "ardupilot"}]
    targets = targets or [{"id": "T1", "sysid": 101, "position": [150, 0], "velocity": [0.0, 0.5]},
                          {"id": "T2", "sysid": 102, "position": [120, 60], "velocity": [-0.5, 0.0]}]
    return scenario_from_dict({
        "name": "loop-regression", "origin": ORIGIN, "vehicles": vehicles, "targets": targets,
        "supervisor": {"max_duration": 200.0}, "mission": mission or {},
        "sim": {"seed": 5, "vehicles": {v["id"]: {"climb_rate": 3.0} for v in vehicles},
                "targets": {t["id"]: targets_sim or {"rate_hz": 2, "noise_m": 1.0} for t in targets}, **sim}})


def run(scn, tmp_path, at_s=None, inject=None, prepare=None):
    """Run the loop (test_supervisor.run); at mission time `at_s` call inject(supervisor, mock vehicle sims) once."""
    done = []

    def then(sup, fleet):
        if inject is not None and sup.t >= at_s and not done:
            done.append(sup.t)
            inject(sup, {v: fleet.vehicles[v].sim for v in fleet.vehicles})
    return run_supervised(scn, tmp_path, prepare=prepare, then=then)


def true_pass(truth, fleet, vehicle, target, t, window=0.4):
    """Least true distance, vehicle to target, over the ticks within `window` s of t, interpolated
    linearly between ticks (50 points a step) against the target's true position."""
    ticks = sorted(k for k in truth if abs(k - t) <= window + 1e-9)
    best = math.inf
    for t0, t1 in zip(ticks, ticks[1:]):
        (e0, n0), (e1, n1) = truth[t0][vehicle], truth[t1][vehicle]
        for i in range(51):
            f = i / 50
            te, tn = fleet.target_position(target, t0 + f * (t1 - t0))
            best = min(best, math.hypot(e0 + f * (e1 - e0) - te, n0 + f * (n1 - n0) - tn))
    return best


def assert_all_caught_for_real(summary, records, truth, fleet, slack=1.5):
    assert all(t["caught_by"] for t in summary["targets"]), summary["targets"]
    radius = 2.0   # the default capture radius
    for rec in (r for r in records if r["event"] == "catch"):
        assert true_pass(truth, fleet, rec["vehicle"], rec["target"], rec["t"]) <= radius + slack, rec


def test_a_vehicle_set_past_its_intercept_is_sent_back_without_landing(tmp_path):
    """Issue 13 step 2: the re-plan after a miss changed nothing, so nothing was uploaded, the vehicle
    (already past the item) flew its RTL and landed. Here it is set to its finish item at 16 s."""
    scn = scenario()

    def skip(sup, sims):
        sims["a"].set_current(sup.fly["a"].mission.finish_seq)
    summary, records, truth, fleet = run(scn, tmp_path, 16.0, skip)
    after = [r for r in records if r["t"] >= 16.0]
    assert not [r for r in after if r["event"] == "landed"]
    first_upload = next(r for r in after if r["event"] == "upload")
    assert first_upload["vehicle"] == "a" and first_upload["ok"] and first_upload["t"] < 20.0
    assert_all_caught_for_real(summary, records, truth, fleet)
    assert all(v["home_time"] is not None for v in summary["vehicles"])


def test_a_vehicle_that_landed_with_targets_left_is_started_again(tmp_path):
    """Issue 13 step 3: a started vehicle that landed and disarmed was never started again."""
    scn = scenario()

    def land(sup, sims):
        sims["a"].body.u = 0.0
        sims["a"]._landed_disarm()
    summary, records, truth, fleet = run(scn, tmp_path, 16.0, land)
    landed = [r for r in records if r["event"] == "landed"]
    assert landed and {r["vehicle"] for r in landed} == {"a"} and landed[0]["t"] >= 16.0
    starts = [r for r in records if r["event"] == "command" and r["command"] == "mission start" and r["ok"]]
    assert starts[0]["t"] < 16.0 and starts[-1]["t"] > 16.0
    assert_all_caught_for_real(summary, records, truth, fleet)


def test_a_vehicle_in_rtl_with_targets_left_is_planned_from_the_air(tmp_path):
    """Issue 13: a vehicle descending in RTL was planned as a ground vehicle and its mission refused
    ("finish rtl returns to where it armed"); the plan counting on it was never uploaded."""
    scn = scenario(vehicles=[{"id": "a", "sysid": 1, "speed": 10.0, "start": [20, 0], "autopilot": "ardupilot"}])

    def rtl(sup, sims):
        sims["a"].set_mode("RTL")
    summary, records, truth, fleet = run(scn, tmp_path, 16.0, rtl)
    refused = [r for r in records if r["event"] == "upload" and not r["ok"]]
    assert refused == []
    assert not [r for r in records if r["event"] == "landed"]
    assert_all_caught_for_real(summary, records, truth, fleet)


def test_a_real_pass_through_a_turn_at_the_acceptance_radius_is_a_catch(tmp_path):
    """Issue 13 step 1: the vehicle turns at its waypoint acceptance radius (2 m, the capture radius
    too) before the intercept point; the fixes fall before and after the turn, so the straight line
    between them ran further from the target than the vehicle really passed: a false miss. The
    targets report with 0.3 m of noise, so that what decides is the sweep through the turn, not the
    estimate: the true pass is 1.9-2.0 m, on the capture radius, and with 1 m of noise the estimate's
    error decided it (a miss with the fixes at one phase, a catch at another). Without the sweep
    allowance (`catch.sweep_allowance` 0) this run has three misses of T2."""
    scn = scenario(targets=[{"id": "T1", "sysid": 101, "position": [101.1, 0], "velocity": [0.0, 0.0]},
                            {"id": "T2", "sysid": 102, "position": [40, 40], "velocity": [0.0, 0.0]}],
                   targets_sim={"rate_hz": 2, "noise_m": 0.3})
    scn = scn.model_copy(update={"mission": scn.mission.model_copy(update={"run_out_m": 0.0}),
                                 "supervisor": scn.supervisor.model_copy(update={"pursuit_range_m": 0.0})})
    summary, records, truth, fleet = run(scn, tmp_path)
    assert not [r for r in records if r["event"] == "miss"]
    assert_all_caught_for_real(summary, records, truth, fleet)


TWO = [{"id": "a", "sysid": 1, "speed": 10.0, "start": [0, 0], "autopilot": "ardupilot"},
       {"id": "b", "sysid": 2, "speed": 10.0, "start": [10, 0], "autopilot": "ardupilot"}]


def test_a_vehicle_that_refuses_every_mission_is_set_aside_and_its_targets_go_to_the_other(tmp_path):
    """Issue 17: a vehicle whose uploads are refused kept its targets ("retry failed upload" re-plans
    until the deadline) while a healthy vehicle idled."""
    scn = scenario(vehicles=TWO, targets=[{"id": "T1", "sysid": 101, "position": [150, 0], "velocity": [0, 0.5]},
                                          {"id": "T2", "sysid": 102, "position": [-120, 60], "velocity": [0.5, 0]}])
    scn = scn.model_copy(update={"sim": {**scn.sim, "vehicles": {**scn.sim["vehicles"],
                                                                 "b": {"climb_rate": 3.0, "max_items": 3}}}})
    summary, records, truth, fleet = run(scn, tmp_path)
    vehicles = {v["id"]: v for v in summary["vehicles"]}
    assert "NO_SPACE" in vehicles["b"]["unusable"] and "unusable" not in vehicles["a"]
    assert {t["caught_by"] for t in summary["targets"]} == {"a"}
    retries = [r for rp in summary["replans"] for r in rp["reasons"] if r == "retry failed upload"]
    assert len(retries) <= 3
    assert_all_caught_for_real(summary, records, truth, fleet)
    assert vehicles["a"]["home_time"] is not None and summary["makespan_realised"] < 120.0


def test_targets_silent_from_the_start_are_never_caught_on_prediction_and_time_out(tmp_path):
    """Issue 17: with every target silent from t = 0, all were "caught" against predicted positions."""
    scn = scenario()
    scn = scn.model_copy(update={"sim": {**scn.sim, "targets": {t: {"silent_at": 0.0} for t in ("T1", "T2")}}})
    summary, records, truth, fleet = run(scn, tmp_path)
    assert not [r for r in records if r["event"] == "catch"]
    assert [t["why"] for t in summary["targets"]] == ["dropped: never heard"] * 2
    assert all(t["dropped_at"] <= scn.supervisor.target_timeout_s + 2.0 for t in summary["targets"])


def test_catches_say_whether_a_report_or_only_the_prediction_confirmed_them(tmp_path):
    summary, records, truth, fleet = run(scenario(), tmp_path)
    assert all(t["evidence"] in ("report", "prediction") for t in summary["targets"])
    # a catch made on prediction becomes one confirmed by report when a report near the path follows
    by_report = {r["target"] for r in records if (r["event"] == "catch" and r["evidence"] == "report")
                 or r["event"] == "catch_confirmed"}
    assert {t["id"] for t in summary["targets"] if t["evidence"] == "report"} == by_report
    assert_all_caught_for_real(summary, records, truth, fleet)


def test_a_vehicle_3_m_from_its_scenario_start_is_planned_from_where_it_is(tmp_path):
    """Issue 17: with its scenario start 3 m from where the vehicle really is, every mission for it was
    refused in translation, silently."""
    scn = scenario()

    def offset(fleet):
        sim = fleet.vehicles["a"].sim
        sim.body.e += 3.0
        sim.home_en = (sim.home_en[0] + 3.0, sim.home_en[1])
    summary, records, truth, fleet = run(scn, tmp_path, prepare=offset)
    assert not [r for r in records if r["event"] == "upload" and not r["ok"]]
    assert [r["vehicle"] for r in records if r["event"] == "vehicle_offset"] == ["a"]
    assert_all_caught_for_real(summary, records, truth, fleet)
    assert summary["vehicles"][0]["home_time"] is not None


def test_a_replan_during_a_pursuit_leaves_the_vehicle_pursuing(tmp_path):
    """A re-plan that uploads a new mission while the vehicle pursues its next target pointed the
    vehicle at the mission (AUTO) and the pursuit took it back (GUIDED) a tick later, at every
    upload (the stress bench: every second of a 4 s pursuit). Here T1, the target after T2, turns
    at 21 s while the vehicle closes on T2: the new missions go up and the vehicle stays on T2,
    in GUIDED, until its pass of T2 releases it (the catch is confirmed after)."""
    scn = scenario()   # the vehicle goes for T2, then T1
    doc = scn.model_dump(by_alias=True, exclude_none=True)
    doc["sim"]["targets"]["T1"]["legs"] = [{"t": 0, "velocity": [0.0, 0.5]}, {"t": 21, "velocity": [3.0, 0.0]}]
    scn = scenario_from_dict(doc)
    summary, records, truth, fleet = run(scn, tmp_path)
    begin = next(i for i, r in enumerate(records) if r["event"] == "pursuit" and r["begin"] and r["target"] == "T2")
    end = next(i for i, r in enumerate(records) if r["event"] == "pursuit" and not r["begin"] and r["target"] == "T2")
    assert any(r["event"] == "pass" and r["target"] == "T2" and r["t"] == records[end]["t"] for r in records)
    during = [r for r in records[begin + 1:end] if r.get("vehicle") == "a"]   # (the journal's order)
    assert [r for r in during if r["event"] == "upload" and r["ok"]], "no upload during the pursuit: nothing tested"
    assert not [r for r in during if r["event"] == "command" and r["command"].startswith("mode")], during
    assert not [r for r in during if r["event"] == "pursuit"], during
    assert_all_caught_for_real(summary, records, truth, fleet)


def _closest(truth, fleet, vehicle, target):
    """The tick of the vehicle's least true distance to the target."""
    return min(truth, key=lambda k: math.dist(truth[k][vehicle], fleet.target_position(target, k)))


def test_a_pursuing_vehicle_leaves_its_target_at_the_pass(tmp_path):
    """Issue 13: a pursuing copter stayed on its target, at the target's speed, from the pass until
    reports 0.5 s after it had confirmed the catch (0.5-1 s a catch, 6 s over a stress run). The
    pass now releases it to its next item at once; the catch is still confirmed by those reports."""
    summary, records, truth, fleet = run(scenario(), tmp_path)
    for tid in ("T2", "T1"):   # (T2 first, then T1, then home)
        tp = _closest(truth, fleet, "a", tid)
        t_next = min(truth, key=lambda k: abs(k - (tp + 0.6)))
        assert math.dist(truth[tp]["a"], truth[t_next]["a"]) >= 4.0, (tid, tp)   # 6 m at its 10 m/s
    assert {r["target"] for r in records if r["event"] == "pass"} == {"T1", "T2"}
    assert {r["target"]: r["evidence"] for r in records if r["event"] == "catch"} == {"T1": "report", "T2": "report"}
    assert_all_caught_for_real(summary, records, truth, fleet)


class _Jumped:
    """A target's motion displaced by `offset` from `t_s` on: the pass its vehicle made was not a catch."""

    def __init__(self, motion, t_s, offset):
        self.motion, self.t_s, self.offset = motion, t_s, offset

    def position(self, t):
        e, n = self.motion.position(t)
        return (e + self.offset[0], n + self.offset[1]) if t >= self.t_s else (e, n)

    def velocity(self, t):
        return self.motion.velocity(t)


def test_a_pass_the_reports_after_it_do_not_confirm_is_a_miss_and_the_target_is_flown_at_again(tmp_path):
    """Released at the pass, the vehicle is not credited with the catch until reports after the pass
    confirm it. Here T2 is 8 m further north from the moment the pass released the vehicle: the
    reports after it do not put the pass within the radius, so it is a miss, T2 goes back into the
    plan and is caught for real later."""
    jumped = []

    def jump(sup, fleet):
        if "T2" in sup.passed and not jumped:
            jumped.append(sup.t)
            sim = fleet.targets["T2"].sim
            sim.motion = _Jumped(sim.motion, sup.t, (0.0, 8.0))
    summary, records, truth, fleet = run_supervised(scenario(), tmp_path, then=jump)
    assert jumped, "T2 was never passed: nothing tested"
    misses = [r for r in records if r["event"] == "miss" and r["target"] == "T2"]
    assert misses and misses[0]["why"] == "pass not confirmed"
    assert misses[0]["t"] == pytest.approx(jumped[0] + 2.0, abs=0.21)   # PASS_CONFIRM_S, to the tick
    catch = next(r for r in records if r["event"] == "catch" and r["target"] == "T2")
    assert catch["t"] > misses[0]["t"]
    assert_all_caught_for_real(summary, records, truth, fleet)


def test_a_confirm_probability_the_operator_raises_holds_for_every_pass_and_catch(tmp_path):
    """`mission.confirm_probability` is the catch rule's probability everywhere the loop judges a
    pass: with 1.5 m report noise the default 0.8 credits catches the evidence puts within the
    radius with under 0.95; asked for 0.95, every pass that releases a pursuit and every catch is at
    least that likely, and every target is still caught, for real."""
    noisy = {"rate_hz": 2, "noise_m": 1.5}
    _s, default, _t, _f = run_supervised(scenario(targets_sim=noisy), tmp_path, name="default")
    assert min(r["probability"] for r in default if r["event"] == "catch") < 0.95   # (else nothing is tested)
    summary, records, truth, fleet = run_supervised(scenario(targets_sim=noisy, mission={"confirm_probability": 0.95}),
                                                    tmp_path, name="strict")
    judged = [r for r in records if r["event"] in ("catch", "pass", "catch_confirmed")]
    assert {r["target"] for r in judged if r["event"] == "catch"} == {"T1", "T2"}
    assert all(r["probability"] >= 0.95 for r in judged), judged
    assert_all_caught_for_real(summary, records, truth, fleet)
    # the summary says how sure each catch is (its latest evidence's) and what the run's claims expect
    latest = {r["target"]: r["probability"] for r in judged if r["event"] != "pass"}
    assert {t["id"]: t["probability"] for t in summary["targets"]} == latest
    assert summary["expected_false_catches"] == pytest.approx(sum(1 - p for p in latest.values()))


def test_the_live_view_shows_a_released_vehicle_on_its_next_target_and_the_pass_being_confirmed(tmp_path):
    """The live view (`run` on real vehicles) follows the loop: once a pass releases the vehicle, its
    next target is the one after (it is flying there), the pass shows as being confirmed, and each
    catch shows how sure it is."""
    import io
    from rich.console import Console
    from mtsp_mav.app.liveview import render
    frames = {}

    def look(sup, _fleet):
        if "T2" in sup.passed and "passed" not in frames:
            frames["passed"] = _text(render(sup))
        if len(sup.out.caught) == 2 and "caught" not in frames:
            frames["caught"] = (_text(render(sup)), dict(sup.out.probability))

    def _text(group):
        out = io.StringIO()
        Console(file=out, width=240).print(group)
        return out.getvalue()
    run_supervised(scenario(), tmp_path, then=look)
    row = next(line for line in frames["passed"].splitlines() if line.strip("│ ").startswith("a "))
    assert " T1 " in row and " T2 " not in row, row   # (T2, then T1: the route)
    assert "confirming: T2 (passed by a at" in frames["passed"]
    text, probability = frames["caught"]
    for tid, p in probability.items():
        assert f"{tid} by a at" in text and f"(P {p:.2f})" in text


def test_a_target_whose_reports_cannot_confirm_a_catch_is_named_with_the_reason(tmp_path):
    """Reports scattering 3 m per axis cannot confirm a 2 m catch at P 0.95: the loop says so while
    it flies (journalled `unprovable`, with the scatter it measured) and the run ends with the
    target not caught for that reason, naming the settings that would allow it; at the default 0.8
    the same reports do confirm both catches."""
    noisy = {"rate_hz": 2, "noise_m": 3.0}
    summary, records, truth, fleet = run_supervised(
        scenario(targets_sim=noisy, mission={"confirm_probability": 0.95}), tmp_path, name="strict")
    weak = {r["target"]: r for r in records if r["event"] == "unprovable"}
    assert set(weak) == {"T1", "T2"} and all(2.0 < r["scatter_m"] < 4.5 and r["best_probability"] < 0.95
                                               for r in weak.values()), weak
    missed = [t for t in summary["targets"] if t["caught_by"] is None]
    assert missed and summary["stopped"] == "deadline"
    for t in missed:
        assert "scatter" in t["why"] and "mission.confirm_probability" in t["why"], t
    summary, records, truth, fleet = run_supervised(scenario(targets_sim=noisy), tmp_path, name="default")
    assert all(t["caught_by"] for t in summary["targets"])
    assert_all_caught_for_real(summary, records, truth, fleet)


def test_targets_reported_every_2_s_are_caught_with_the_default_settings(tmp_path):
    """A slow but accurate feed (0.5 Hz, 0.1 m) never holds 4 reports in a 4 s fit window, and one
    report judged alone carries the assumed 3 m noise: no catch could be confirmed, and the run
    chased both targets to its deadline. The fit now takes such a feed's last 4 reports."""
    summary, records, truth, fleet = run(scenario(targets_sim={"rate_hz": 0.5, "noise_m": 0.1}), tmp_path)
    assert_all_caught_for_real(summary, records, truth, fleet)
    assert all(t["evidence"] == "report" for t in summary["targets"])
    assert not [r for r in records if r["event"] in ("miss", "unprovable")]
