"""Unit tests of the supervisor's parts: its thresholds, the owner of the harbor in force and the
per-step Situation, each rule (speed caps, progress, turn back, re-plan policy, give way, keep
clear) and the pure per-mode target functions."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autoberth import geometry
from autoberth.control.config import SupervisorConfig
from autoberth.control.mpc import MpcConfig, plan_route
from autoberth.control.problem import build_map
from autoberth.control.route import Route
from autoberth.control.rules import Progress, ReplanPolicy, SpeedCaps, TurnBack, braking, drift
from autoberth.control.situation import Situation, Waters
from autoberth.control.targets import Reach, hold_aim, path_aim, remaining, turn_aim
from autoberth.control.traffic import GiveWay, KeepClear, stop_short
from autoberth.planning import planner
from autoberth.scenario import Traffic, load_scenario
from autoberth.sim.world import Snapshot

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def small():
    return load_scenario(SCENARIOS / "small.toml")


@pytest.fixture(scope="module")
def direct(small):
    """The small scenario's direct route (no approach leg)."""
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2], small.goal.pose[:2])
    return Route.from_path(path, small)


class Events:
    def __init__(self):
        self.log = []

    def __call__(self, t, event, detail):
        self.log.append((t, event, detail))

    def kinds(self):
        return [e for _, e, _ in self.log]


def snap(t=0.0, eta=(12.0, 15.0, 0.0), nu=(0.0, 0.0, 0.0), traffic=(), harbor=None):
    return Snapshot(t=t, eta=np.asarray(eta, float), nu=np.asarray(nu, float), traffic=traffic, harbor=harbor)


def with_obstacle(harbor, polygon, name="added"):
    names = harbor.obstacle_names or (None,) * len(harbor.obstacles)
    return replace(harbor, obstacles=tuple(harbor.obstacles) + (polygon,), obstacle_names=tuple(names) + (name,))


def moored(x, y, vx=0.0, name="moored"):
    return Traffic(center=(x, y), velocity=(vx, 0.0), semi_axes=(6.0, 2.0), heading=0.0, name=name)


# -- thresholds ---------------------------------------------------------------------------------
def test_the_thresholds_are_one_frozen_validated_config():
    cfg = SupervisorConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.stage_zone = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="SupervisorConfig.stage_zone must be a finite number >= 0"):
        SupervisorConfig(stage_zone=-1.0)
    with pytest.raises(ValueError, match="keep_clear_time"):
        SupervisorConfig(keep_clear_time=math.inf)
    # every field documented with its unit or kind where it is defined
    source = (Path(__file__).resolve().parents[1] / "python" / "autoberth" / "control" / "config.py").read_text()
    for f in dataclasses.fields(SupervisorConfig):
        before = source[:source.index(f"    {f.name}: ")].rstrip().splitlines()[-1].strip()
        assert before.startswith("#:"), f"{f.name} has no comment with its unit and reason"


def test_the_thresholds_reach_the_supervisor_through_the_mpc_config(small, direct):
    from autoberth.control.supervisor import Supervisor

    mine = SupervisorConfig(stage_zone=4.0)
    assert Supervisor(small, MpcConfig(supervisor=mine), direct).cfg is mine
    assert Supervisor(small, MpcConfig(), direct).cfg == SupervisorConfig()
    with pytest.raises(ValueError, match="MpcConfig.supervisor must be a SupervisorConfig"):
        MpcConfig(supervisor={"stage_zone": 4.0})  # type: ignore[arg-type]


# -- the harbor in force and the Situation ----------------------------------------------------------
def test_the_harbor_in_force_has_one_owner_that_recomputes_only_on_a_change(small):
    waters = Waters(small, stopped_speed=0.2, build_map=build_map)
    free, obstacles = waters.free, waters.obstacles
    assert waters.harbor is small.harbor and free is not None and len(obstacles) == 2
    mpc_map = waters.map
    assert mpc_map.harbor is small.harbor and waters.map is mpc_map  # built once
    assert not waters.take(snap(harbor=None)) and not waters.take(snap(harbor=small.harbor))
    assert waters.free is free and waters.map is mpc_map
    barge = with_obstacle(small.harbor, ((20.0, 40.0), (24.0, 40.0), (24.0, 44.0), (20.0, 44.0)))
    assert waters.take(snap(harbor=barge))
    assert waters.harbor is barge and waters.free is not free and len(waters.obstacles) == 3
    assert waters.map.harbor is barge
    assert waters.take(snap(harbor=None)) and waters.harbor is small.harbor  # None: the scenario's


def test_a_situation_is_frozen_and_holds_the_traffic_picture(small):
    waters = Waters(small, stopped_speed=0.2)
    traffic = (moored(30.0, 10.0), moored(30.0, 30.0, vx=1.0), moored(60.0, 10.0, vx=0.1))
    sit = waters.situation(snap(traffic=traffic), SpeedCaps(small, MpcConfig()), closing_only=True)
    assert isinstance(sit, Situation) and sit.harbor is small.harbor and sit.free is waters.free
    assert sit.stopped == (0, 2) and sit.moving == (1,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sit.speed_cap = 0.0  # type: ignore[misc]


# -- speed caps ---------------------------------------------------------------------------------------
def test_the_speed_cap_is_the_least_of_the_limit_the_slow_zone_and_the_berthing_speed(small):
    config, waters = MpcConfig(), Waters(small, stopped_speed=0.2)
    caps = SpeedCaps(small, config)
    v, goal = small.vessel, small.goal.pose

    def expected(eta, extra=()):
        hull = geometry.hull_polygon(np.asarray(eta, float), v.length, v.beam)
        d = min(float(o.distance(hull)) for o in list(waters.obstacles) + list(extra))
        return min(small.harbor.speed_limit, braking(config.slow_zone, d),
                   braking((0.0, *config.berthing), math.hypot(eta[0] - goal[0], eta[1] - goal[1])))

    for eta in ((12.0, 15.0, 0.0), (46.0, 20.0, 0.0), (50.95, 44.0, math.pi / 2)):
        assert caps.cap(snap(eta=eta), small.harbor, waters.obstacles, ()) == pytest.approx(expected(eta))
    assert caps.cap(snap(eta=small.goal.pose), small.harbor, waters.obstacles, ()) == pytest.approx(
        config.berthing[0])
    # a stopped vessel 1 m off the hull slows the boat as an obstacle does; one under way does not
    here, alongside = (20.0, 15.0, 0.0), moored(20.0, 15.0 + v.beam / 2 + 1.0 + 2.0)
    free_cap = caps.cap(snap(eta=here), small.harbor, waters.obstacles, ())
    held = caps.cap(snap(eta=here, traffic=(alongside,)), small.harbor, waters.obstacles, (0,))
    assert held == pytest.approx(braking(config.slow_zone, 1.0), abs=0.01) and held < free_cap
    assert caps.cap(snap(eta=here, traffic=(alongside,)), small.harbor, waters.obstacles, ()) == free_cap


# -- progress -------------------------------------------------------------------------------------------
def test_no_progress_asks_once_per_stuck_time_then_ends_the_run(small):
    config, events = SupervisorConfig(stuck_time=10.0, max_stuck=1), Events()
    progress = Progress(small, config, events)
    far = np.array([12.0, 15.0, 0.0])

    def watch(t, to_go=50.0, **kw):
        progress.watch(t, far, to_go, **{"hold_since": None, "holding": False, "yielding": False,
                                         "mode": "transit", "approach": None, **kw})

    for t in np.arange(0.0, 10.0, 0.5):
        watch(t, to_go=50.0 - 0.01 * t)  # less than stuck_distance in 10 s
    assert not progress.pending
    watch(10.0)
    assert progress.pending and events.kinds() == ["stuck"] and progress.verdict is None
    progress.pending = False
    watch(15.0, yielding=True)  # waiting for a crossing vessel is not being stuck
    watch(15.5)
    assert events.kinds() == ["stuck"]
    watch(25.5)
    assert progress.verdict == "stuck" and "1 re-plans made no progress" in events.log[-1][2]
    # a hold longer than boxed_in_after
    boxed = Progress(small, config, Events())
    boxed.watch(config.boxed_in_after, far, 50.0, hold_since=0.0, holding=True, yielding=False,
                mode="hold", approach=None)
    assert boxed.verdict == "boxed_in"


def test_a_stuck_boat_names_the_obstacle_it_stopped_beside(small):
    """Issue 23: the stuck events and the verdict say what the boat stopped beside: the nearest
    obstacle of the harbor in force (by name when it has one) and its distance from the hull."""
    config, events = SupervisorConfig(stuck_time=10.0, max_stuck=0), Events()
    progress = Progress(small, config, events)
    v = small.vessel
    # beside the first obstacle's lowest edge, 0.8 m off it
    obs = np.asarray(small.harbor.obstacles[0], float)
    x = float(np.mean(obs[:, 0]))
    eta = np.array([x, float(obs[:, 1].min()) - v.beam / 2 - 0.8, 0.0])
    hull = geometry.hull_polygon(eta, v.length, v.beam)
    gaps = geometry.obstacle_clearances(hull, small.harbor)
    i = int(np.argmin(gaps))
    assume_wall = geometry.boundary_clearance(hull, small.harbor.boundary)
    assert gaps[i] < assume_wall  # the obstacle, not the wall, is nearest
    for t in np.arange(0.0, 10.5, 0.5):
        progress.watch(t, eta, 40.0, hold_since=None, holding=False, yielding=False, mode="transit",
                       approach=None, harbor=small.harbor)
    names = small.harbor.obstacle_names
    name = names[i] if names and names[i] else f"obstacle {i}"
    assert progress.verdict == "stuck"
    assert events.kinds() == ["stuck", "stuck"]
    for _, _, detail in events.log:
        assert f"nearest {name}, {gaps[i]:.2f} m from the hull" in detail


def test_progress_near_the_berth_leaves_settling_to_the_sim_for_a_while(small):
    config, events = SupervisorConfig(), Events()
    progress = Progress(small, config, events)
    at_berth = np.asarray(small.goal.pose, float) + np.array([0.5, 0.0, 0.0])
    for t in np.arange(0.0, 2 * config.stuck_time, 1.0):
        progress.watch(t, at_berth, 0.5, hold_since=None, holding=False, yielding=False, mode="approach",
                       approach=None)
    assert progress.verdict is None and not progress.pending
    progress.watch(2 * config.stuck_time, at_berth, 0.5, hold_since=None, holding=False, yielding=False,
                   mode="approach", approach=None)
    assert progress.verdict == "stuck" and "within 1 m of the berth" in events.log[-1][2]


# -- turn back ------------------------------------------------------------------------------------------
def test_a_turn_back_starts_only_in_transit_with_room_and_ends_lined_up(small):
    events = Events()
    turn = TurnBack(small, SupervisorConfig(), events)
    eta = np.array([12.0, 15.0, 0.0])
    turn.check(0.0, eta, math.radians(170), in_transit=False, holding=False, harbor=small.harbor)
    turn.check(0.0, eta, math.radians(100), in_transit=True, holding=False, harbor=small.harbor)
    assert turn.turn is None and turn.count == 0  # not in transit; below turn_back_deg
    turn.check(0.0, eta, math.radians(170), in_transit=True, holding=False, harbor=small.harbor)
    assert turn.turn is not None and turn.count == 1 and events.kinds() == ["turn_back"]
    assert np.array_equal(turn.turn.spot, eta[:2])
    turn.check(5.0, eta, math.radians(20), in_transit=True, holding=False, harbor=small.harbor)
    assert turn.turn is None and events.kinds() == ["turn_back", "turned_back"]
    # not again before 2 turn_back_timeout's have passed
    turn.check(6.0, eta, math.radians(170), in_transit=True, holding=False, harbor=small.harbor)
    assert turn.turn is None


def test_a_turn_back_without_room_is_deferred_and_checked_again_after_a_while(small):
    events = Events()
    turn = TurnBack(small, SupervisorConfig(turn_room_every=1.0), events)
    eta = np.array([12.0, 15.0, 0.0])
    beside = with_obstacle(small.harbor, ((9.0, 19.5), (15.0, 19.5), (15.0, 21.0), (9.0, 21.0)))
    assert turn.room(eta, 0.9 * math.pi, 0.0, beside) is None
    assert events.kinds() == ["turn_back_deferred"] and turn.deferred is not None
    assert turn.room(eta, 0.9 * math.pi, 0.5, small.harbor) is None  # too soon to look again
    assert turn.room(eta, 0.9 * math.pi, 1.0, small.harbor) is not None
    assert events.kinds() == ["turn_back_deferred"]  # one event per deferral


# -- re-plan policy -------------------------------------------------------------------------------------
def test_the_replan_policy(small, direct):
    config = SupervisorConfig()
    policy = ReplanPolicy(small, config)
    progress = Progress(small, config, Events())
    tr = direct.tracker
    on_path = np.array([*tr.point_at(10.0), tr.heading_at(10.0)])

    def ask(t, eta=on_path, traffic=(), stopped=(), **kw):
        args = {"map_changed": False, "holding": False, "progress": progress, "tracker": tr, "s": 10.0,
                "lane": 0.0, **kw}
        return policy.request(t, eta, traffic, stopped, **args)

    assert ask(0.0) is None
    changed = ask(0.0, map_changed=True)
    assert changed.reason == "the harbor changed" and changed.release and changed.hold_on_failure
    off = on_path + np.array([*(9.0 * tr.normal_at(10.0)), 0.0])
    assert ask(0.0, eta=off).reason.startswith("drifted 9.0 m")
    assert ask(0.0, eta=off, lane=9.0) is None  # moving over for a vessel is not drifting
    assert drift(off, tr, 10.0, 4.0) == pytest.approx(5.0)
    policy.last = 0.0
    assert ask(1.0, eta=off) is None  # rate-limited
    progress.pending = True
    assert ask(1.0).reason == "no progress" and not progress.pending
    # a stopped vessel on the path ahead, for blocked_persist s
    ahead = tr.point_at(30.0)
    blocker = (moored(float(ahead[0]), float(ahead[1]), name="barge"),)
    assert ask(10.0, traffic=blocker, stopped=(0,)) is None
    req = ask(10.0 + config.blocked_persist, traffic=blocker, stopped=(0,))
    assert req.reason == "path blocked by barge" and req.avoid == (0,)
    policy.avoided = (0,)
    assert ask(20.0, traffic=(replace(blocker[0], center=(5.0, 55.0)),), stopped=(0,)) is None
    assert ask(20.0, traffic=blocker, stopped=()).reason == "the way cleared"  # it left
    assert ask(20.0, holding=True).reason == "retry while holding"


# -- traffic ---------------------------------------------------------------------------------------------
def _axes(t):
    return (t.semi_axes[0] + 4.0, t.semi_axes[1] + 4.0)


def test_giving_way_stops_short_of_a_crossing_vessel_and_says_so(small, direct):
    config, events = MpcConfig(give_way=True), Events()
    rule = GiveWay(small, config, SupervisorConfig(), _axes, events)
    waters, tr = Waters(small, config.stopped_speed), direct.tracker
    meet = tr.point_at(25.0)
    e = np.array([math.cos(tr.heading_at(25.0)), math.sin(tr.heading_at(25.0))])
    n = np.array([-e[1], e[0]])
    crossing = Traffic(center=tuple(meet - 20.0 * n), velocity=tuple(2.0 * n), semi_axes=(6.0, 2.0),
                       heading=float(np.degrees(math.atan2(n[1], n[0]))), name="ferry")
    sit = waters.situation(snap(eta=(*tr.point_at(0.0), tr.heading_at(0.0)), nu=(1.0, 0, 0), traffic=(crossing,)),
                           SpeedCaps(small, config), closing_only=True)
    s_stop = rule.stop_at(sit, tr, 0.0)
    assert s_stop is not None and 0.0 < s_stop < 25.0 - _axes(crossing)[1]
    assert events.log[-1][1:] == ("give_way", "ferry crosses the path ahead: stop short of it and let it pass")
    # the target no farther than the stop, the surge braking to it
    far = np.array([*tr.point_at(30.0), 0.0])
    eta_f, nu_ref, surge_max = stop_short(tr, 0.0, far, np.array([1.5, 0.1, 0.0]), s_stop, 0.2)
    assert tr.project(eta_f[:2], s_hint=0.0) == pytest.approx(s_stop, abs=1e-6)
    assert surge_max == pytest.approx(math.sqrt(2 * 0.2 * s_stop)) and nu_ref[0] == min(1.5, surge_max)
    assert nu_ref[1] == 0.1  # crabbing stays free
    # once it is past (moving away from the path), the way is clear
    past = replace(crossing, center=tuple(meet + 30.0 * n))
    sit = replace(sit, traffic=(past,))
    assert rule.stop_at(sit, tr, 0.0) is None and events.log[-1][2] == "the way ahead is clear"


def test_keeping_clear_moves_over_only_as_far_as_the_free_water_allows(small, direct):
    config = MpcConfig(give_way=True)
    waters, tr = Waters(small, config.stopped_speed), direct.tracker
    rule = KeepClear(small, config, SupervisorConfig(), _axes, Events(), lookahead=12.0)
    assert rule.free_offset(3.0, None, tr, 0.0) == 3.0  # no map: all of it
    assert rule.free_offset(1.0, waters.free, tr, 0.0) == 1.0
    part = rule.free_offset(-80.0, waters.free, tr, 0.0)  # out of the harbor: only a part
    assert -80.0 < part <= 0.0
    assert rule.move_over((-80.0, 1.0), True, waters.free, tr, 0.0) == 1.0  # the first that fits
    assert rule.move_over((-80.0,), True, waters.free, tr, 0.0) == 0.0  # whole or nothing
    assert rule.move_over((-80.0,), False, waters.free, tr, 0.0) == part


# -- the pure target functions -------------------------------------------------------------------------
def test_the_target_functions_are_pure(small):
    config = MpcConfig()
    reach = Reach.of(small, config, SupervisorConfig())
    route = plan_route(small, small.harbor, small.start)
    assert route.staged_leg
    free = Waters(small, config.stopped_speed).free
    eta = np.array([*route.tracker.point_at(5.0), route.tracker.heading_at(5.0)])
    before = eta.copy()
    a, b = (path_aim(reach, route, 5.0, False, eta, 1.0, free) for _ in range(2))
    assert np.array_equal(a.eta_f, b.eta_f) and np.array_equal(a.weights, b.weights)
    assert np.array_equal(eta, before) and not a.staged and a.point is None
    # at the staging pose, lined up: the leg, pulled towards the berth in the last metres
    ap = route.approach
    staged = np.array([*ap.staging[:2], small.goal.pose[2]])
    leg = path_aim(reach, route, route.s_stage, False, staged, 1.0, free)
    assert leg.staged
    end = path_aim(reach, route, route.tracker.length - 1.0, True, np.asarray(small.goal.pose, float), 1.0, free)
    assert np.array_equal(end.point, np.asarray(small.goal.pose, float)[:2])
    assert remaining(route, 2.0, False) == pytest.approx(route.s_stage - 2.0)
    assert remaining(route, 2.0, True) == pytest.approx(route.tracker.length - 2.0)
    # holding: the hold pose; turning back: a quarter turn ahead, on the spot
    hold = hold_aim(reach, eta, np.array([1.0, 2.0, eta[2] + 0.1]))
    assert np.allclose(hold.eta_f, [1.0, 2.0, eta[2] + 0.1]) and not np.any(hold.nu_ref)
    turn = turn_aim(reach, eta, np.array([3.0, 4.0]), -1)
    assert np.allclose(turn.eta_f, [3.0, 4.0, eta[2] - math.pi / 2])
