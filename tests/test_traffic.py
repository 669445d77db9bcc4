"""Traffic, timed events, re-planning and holding: each shipped traffic scenario adapts as intended."""
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from autoberth.api import simulate
from autoberth.control.mpc import MpcConfig
from autoberth.outputs.metrics import compute_metrics
from autoberth.scenario import ScenarioError, load_scenario, parse_scenario
from autoberth.sim.world import World

TRAFFIC = Path(__file__).resolve().parents[1] / "scenarios" / "traffic"
NAMES = ["crossing-ferry", "overtaking", "leaving-berth", "stops-in-channel", "obstacle-appears",
         "boxed-in", "outnumbered"]


@cache
def scenario(name):
    return load_scenario(TRAFFIC / f"{name}.toml")


@cache
def result(name):
    run = simulate(scenario(name))
    return run, compute_metrics(run)


@cache
def without_traffic(name):
    sc = replace(scenario(name), traffic=(), events=())
    run = simulate(sc)
    return compute_metrics(run)


@pytest.mark.parametrize("name", NAMES)
def test_docks_without_contact(name):
    run, m = result(name)
    sc = scenario(name)
    assert m["docked"], m["reason"]
    assert not m["collision"] and m["min_clearance_m"] > 0
    assert all(c > 0 for c in m["min_clearance_per_vessel_m"])
    assert m["final_position_error_m"] <= sc.goal.position_tolerance
    assert np.all(np.isfinite(run.nu)) and np.all(run.nu[:-1] <= sc.vessel.nu_max + 1e-9)



@pytest.mark.parametrize("name", NAMES)
def test_after_a_hard_dodge_the_boat_turns_back_instead_of_running_astern(name):
    run, _ = result(name)
    astern = float(np.sum(np.maximum(-run.nu[:-1, 0], 0.0)) * run.dt)
    # without turning back: up to 130 m; outnumbered backs 10.0 m away from the ferry and the
    # overtaker since the MPC keeps harbor.traffic_margin (3 m) from them (7.3 m at 0.5 m)
    assert astern < 12.0, f"{astern:.1f} m astern"
    kinds = [e["event"] for e in run.events]
    assert kinds.count("turn_back") == kinds.count("turned_back")
    for i, kind in enumerate(kinds):
        if kind == "turn_back":
            assert "turned_back" in kinds[i + 1:]

def test_crossing_ferry_is_given_way_to():
    run, m = result("crossing-ferry")
    # the ferry would hit a boat that ignored it: the free run passes its track while it is there
    free = without_traffic("crossing-ferry")
    assert m["time_to_dock_s"] > free["time_to_dock_s"]  # we yielded, it cost time
    assert m["min_clearance_per_vessel_m"][0] < 5.0  # and it really was in the way


def test_vessel_stopping_on_the_path_triggers_one_replan_around_it():
    run, m = result("stops-in-channel")
    replans = [e for e in run.events if e["event"] == "replan"]
    assert len(replans) == 1 and "blocked by stopper" in replans[0]["detail"]
    assert replans[0]["t"] >= 20.0  # not before it stopped
    assert m["replans"] == 1


def test_new_obstacle_replans_when_it_appears_not_before():
    run, m = result("obstacle-appears")
    replans = [e for e in run.events if e["event"] == "replan"]
    assert [e["t"] for e in replans] == [30.0]
    # the new path keeps clear of the barge, and so does the hull
    barge = run.harbor_at(len(run.t) - 1).obstacles[-1]
    assert len(run.harbor_at(0).obstacles) == 3 and len(run.harbor_at(len(run.t) - 1).obstacles) == 4
    from shapely.geometry import LineString, Polygon

    assert not LineString(run.path).intersects(Polygon(barge))


def test_boxed_in_stops_holds_then_resumes_and_docks():
    run, m = result("boxed-in")
    kinds = [e["event"] for e in run.events]
    assert "hold" in kinds and "resume" in kinds and kinds.index("hold") < kinds.index("resume")
    t_hold = next(e["t"] for e in run.events if e["event"] == "hold")
    t_resume = next(e["t"] for e in run.events if e["event"] == "resume")
    assert t_resume >= 80.0  # only once the tow moved off
    k0, k1 = int(t_hold / run.dt), int(t_resume / run.dt)
    du = np.abs(np.diff(run.nu[k0:k1, 0])) / run.dt
    assert du.max() <= MpcConfig().stop_decel[0] + 1e-9  # a controlled stop
    speed = np.hypot(run.nu[k0:k1, 0], run.nu[k0:k1, 1])
    assert speed[-20:].max() < 0.05  # holding still before the way cleared
    assert m["time_held_s"] > 20 and m["docked"]


def test_outnumbered_traffic_is_still_contact_free():
    run, m = result("outnumbered")
    assert len(scenario("outnumbered").traffic) > MpcConfig().sizes.n_moving
    assert not m["collision"] and min(m["min_clearance_per_vessel_m"]) > 0


def test_world_moves_vessels_piecewise_and_applies_events_when_due():
    sc = scenario("stops-in-channel")
    w = World(sc)
    assert w.advance(10.0) == []
    assert np.allclose(w.traffic(10.0)[0].center, (133.0, 55.0))
    fired = w.advance(20.0)
    assert [e["event"] for e in fired] == ["traffic"]
    assert np.allclose(w.traffic(50.0)[0].center, (141.0, 55.0))  # stopped at 20 s


BASE = """name = "e"
[harbor]
boundary = [[0, 0], [100, 0], [100, 100], [0, 100]]
obstacles = [{ name = "pier", vertices = [[40, 40], [60, 40], [60, 60], [40, 60]] }]
[start]
pose = [10, 10, 0]
[goal]
pose = [90, 90, 0]
[[traffic]]
name = "ferry"
center = [20, 80]
semi_axes = [5, 2]
"""


@pytest.mark.parametrize("events, expect", [
    ('[[events]]\nat = 5\nvessel = "nobody"\nvelocity = [0, 0]\n', "no traffic vessel named 'nobody'"),
    ('[[events]]\nat = 5\nremove_obstacle = "dock"\n', "no obstacle named 'dock'"),
    ('[[events]]\nat = 5\nremove_obstacle = "pier"\nvessel = 0\n', "exactly one of"),
    ('[[events]]\nat = -1\nvessel = 0\nvelocity = [0, 0]\n', "must be >= 0"),
    ('[[events]]\nat = 5\nvessel = 0\n', "velocity and/or heading"),
    ('[[events]]\nat = 5\nadd_obstacle = [[1, 1], [2, 2], [3, 3]]\n', "add_obstacle"),
])
def test_bad_events_get_one_clear_line(events, expect):
    import tomllib

    with pytest.raises(ScenarioError, match="events") as err:
        parse_scenario(tomllib.loads(BASE + events), "e.toml")
    assert expect in str(err.value) and "\n" not in str(err.value)
