"""End-to-end: the small scenario docks; the controller's fallbacks never apply a bad command."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autoberth.api import simulate
from autoberth.control.mpc import Controller, MpcConfig
from autoberth.control.rules import braking
from autoberth.control.supervisor import Mode, Route, Supervisor
from autoberth.control.targets import remaining
from autoberth.outputs.metrics import compute_metrics
from autoberth.plants import KinematicPlant
from autoberth.scenario import load_scenario
from autoberth.sim.world import Snapshot
from autoberth.solvers import make_solver
from autoberth.solvers.base import SolveOutcome

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def small():
    return load_scenario(SCENARIOS / "small.toml")


@pytest.fixture(scope="module")
def small_run(small):
    return simulate(small, solver="panoc")


def test_small_scenario_docks_within_tolerances(small, small_run):
    m = compute_metrics(small_run)
    assert m["docked"] and m["reason"] == "docked"
    assert m["final_position_error_m"] <= small.goal.position_tolerance
    assert m["final_heading_error_deg"] <= np.rad2deg(small.goal.heading_tolerance)
    assert not m["collision"] and m["min_clearance_m"] > 0
    assert m["time_to_dock_s"] <= small.goal.time_limit
    assert m["solver_failures"] == 0


def test_applied_commands_respect_the_vessel_bounds(small, small_run):
    nu = small_run.nu[:-1]
    v = small.vessel
    assert np.all(np.isfinite(nu))
    assert np.all(nu >= v.nu_min - 1e-9) and np.all(nu <= v.nu_max + 1e-9)
    assert np.all(small_run.nu[-1] == 0)


def test_trajectory_starts_at_the_start_pose(small, small_run):
    assert np.allclose(small_run.eta[0], small.start)
    assert small_run.t[0] == 0.0 and np.allclose(np.diff(small_run.t), small_run.dt)


class _Faulty:
    """Wraps a solver and injects one kind of fault on chosen steps."""

    def __init__(self, inner, fault: str, steps):
        self.inner, self.fault, self.steps, self.k = inner, fault, set(steps), 0
        self.name = f"faulty-{fault}"

    def solve(self, p, nu_warm):
        k, self.k = self.k, self.k + 1
        out = self.inner.solve(p, nu_warm)
        if k not in self.steps:
            return out
        if self.fault == "nan":
            return SolveOutcome(nu=np.full_like(out.nu, np.nan), cost=np.nan, status="not_finite",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if self.fault == "out_of_bounds":
            return SolveOutcome(nu=out.nu * 100.0, cost=out.cost, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if self.fault == "raise":
            raise RuntimeError("injected")
        raise AssertionError(self.fault)


@pytest.mark.parametrize("fault", ["nan", "out_of_bounds", "raise"])
def test_injected_faults_fall_back_and_never_apply_a_bad_command(small, fault):
    ctrl = Controller(small, _Faulty(make_solver("panoc"), fault, steps=[0, 5, 6, 7]))
    plant = KinematicPlant(ctrl.config.sizes.dt)
    eta, nu = plant.reset(small.start).eta, np.zeros(3)
    fallbacks = []
    for k in range(12):
        r = ctrl.step(Snapshot(t=k * ctrl.config.sizes.dt, eta=eta, nu=nu))
        assert np.all(np.isfinite(r.nu))
        assert np.all(r.nu >= small.vessel.nu_min) and np.all(r.nu <= small.vessel.nu_max)
        fallbacks.append(r.fallback)
        eta, nu = plant.step(r.nu).eta, r.nu
    # step 0 has no previous plan: controlled stop; steps 5-7 ride the shifted plan
    assert fallbacks[0] == "controlled_stop"
    assert fallbacks[5:8] == ["shifted_plan"] * 3
    assert ctrl.failures == 4
    assert ctrl.fallbacks["controlled_stop"] == 1 and ctrl.fallbacks["shifted_plan"] == 3


def test_controlled_stop_decelerates_within_limits(small):
    ctrl = Controller(small, make_solver("panoc"))
    nu = np.array([2.0, -0.4, 0.2])
    nxt = ctrl.keeper.controlled_stop(nu)
    dv = np.asarray(ctrl.config.stop_decel) * ctrl.config.sizes.dt
    assert np.all(np.abs(nxt) <= np.abs(nu))
    assert np.allclose(np.abs(nu) - np.abs(nxt), np.minimum(dv, np.abs(nu)))


@pytest.fixture
def supervisor(small):
    """A supervisor on the small scenario's direct route (the visibility-graph path straight to
    the berth, no approach leg; no solver needed)."""
    from autoberth.planning import planner

    config = MpcConfig()
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2],
                             small.goal.pose[:2])
    return Supervisor(small, config, Route.from_path(path, small))


def _path_heading(sup):
    return sup.route.tracker.heading_at(sup.s)


def _at(t, eta):
    return Snapshot(t=t, eta=eta, nu=np.zeros(3))


def test_a_boat_pointing_back_along_its_path_stops_and_turns_back(small, supervisor):
    sup = supervisor
    back = np.array([*small.start[:2], _path_heading(sup) + np.radians(150)])
    targets = sup.targets(_at(1.0, back))
    assert targets.mode is Mode.TURN and sup.turn_direction == -1  # 150° to port: turn to starboard
    assert sup.log[0]["event"] == "turn_back" and sup.log[0]["t"] == 1.0
    assert np.allclose(targets.eta_f, [*back[:2], back[2] - np.pi / 2])  # turn on the spot
    assert np.allclose(targets.nu_ref, 0.0)
    # still turning at 40 degrees off; done at 20
    assert sup.targets(_at(2.0, [*back[:2], _path_heading(sup) + np.radians(40)])).mode is Mode.TURN
    targets = sup.targets(_at(3.0, [*back[:2], _path_heading(sup) + np.radians(20)]))
    assert targets.mode is Mode.TRANSIT and sup.turn_direction == 0
    assert [e["event"] for e in sup.log if e["event"] != "mode"][-1] == "turned_back"
    assert sup.turn_backs == 1
    assert [e["detail"] for e in sup.log if e["event"] == "mode"] == ["turn -> transit"]


def test_no_turn_back_below_the_threshold_or_in_the_final_approach(small, supervisor):
    sup = supervisor
    assert sup.targets(_at(0.0, [*small.start[:2], _path_heading(sup) - np.radians(110)])).mode is Mode.TRANSIT
    # at the berth the boat turns to the berth heading, whatever the path's last leg says
    goal = np.asarray(small.goal.pose, float)
    assert sup.targets(_at(1.0, goal + [0, 0, np.pi])).mode is Mode.APPROACH
    assert sup.turn_backs == 0 and [e["event"] for e in sup.log] == ["mode"]


def test_started_the_wrong_way_round_it_turns_back_then_docks(small, supervisor):
    sc = replace(small, start=(*small.start[:2], _path_heading(supervisor) + np.radians(170)))
    run = simulate(sc, solver="panoc")
    m = compute_metrics(run)
    assert m["docked"] and not m["collision"], m["reason"]
    kinds = [e["event"] for e in run.events]
    assert kinds.index("turn_back") < kinds.index("turned_back")
    astern = float(np.sum(np.maximum(-run.nu[:-1, 0], 0.0)) * run.dt)
    assert astern < 5.0  # it turned round instead of backing all the way
    assert run.modes[0] == "turn" and run.modes[-1] in ("approach", "astern", "sideways")


def test_a_turn_back_that_cannot_finish_is_given_up_and_not_retried_at_once(small, supervisor):
    sup = supervisor
    back = [*small.start[:2], _path_heading(sup) + np.pi * 0.9]
    assert sup.targets(_at(10.0, back)).mode is Mode.TURN
    assert sup.targets(_at(69.0, back)).mode is Mode.TURN  # 59 s: still trying
    assert sup.targets(_at(70.0, back)).mode is Mode.TRANSIT
    assert any("gave up after 60 s" in e["detail"] for e in sup.log if e["event"] == "turned_back")
    assert sup.targets(_at(100.0, back)).mode is Mode.TRANSIT  # not retried straight away
    assert sup.targets(_at(130.0, back)).mode is Mode.TURN and sup.turn_backs == 2


def test_a_turn_back_waits_for_room_to_turn():
    """Pointing back along its path 4 m off a pier face, the hull has no room to turn on the
    spot either way: the boat goes on along the path, says so once, checks again a second
    later, and turns where the footprint of the turn is clear."""
    from autoberth.planning import planner
    from autoberth.planning.approach import turn_room

    sc = load_scenario(SCENARIOS / "shapes" / "t-pier.toml")  # the T's head: y 50..58, x 40..100
    start = np.array([70.0, 62.0])
    path = planner.plan_path(planner.padded_map(sc.harbor, sc.vessel), start, sc.goal.pose[:2])
    sup = Supervisor(sc, MpcConfig(), Route.from_path(path, sc))
    tr = sup.route.tracker

    def back_at(xy):
        return np.array([*xy, tr.heading_at(tr.project(np.asarray(xy), s_hint=sup.s)) + np.pi])

    beside = back_at(start)
    assert turn_room(sc, beside, float(beside[2] - np.pi))[1] is not None  # no room either way
    assert sup.targets(_at(1.0, beside)).mode is Mode.TRANSIT and sup.turn_backs == 0
    deferred = [e for e in sup.log if e["event"] == "turn_back_deferred"]
    assert len(deferred) == 1 and "no room to turn here" in deferred[0]["detail"]
    assert sup.targets(_at(1.5, beside)).mode is Mode.TRANSIT  # not checked again yet
    assert sup.targets(_at(2.0, beside)).mode is Mode.TRANSIT  # checked: still no room
    assert len([e for e in sup.log if e["event"] == "turn_back_deferred"]) == 1  # said once
    clear = back_at(start + [0.0, 12.0])  # 16 m off the face: room to turn
    assert turn_room(sc, clear, float(clear[2] - np.pi))[1] is None
    assert sup.targets(_at(3.0, clear)).mode is Mode.TURN and sup.turn_backs == 1


def test_a_stern_first_berth_stages_then_backs_in():
    sc = load_scenario(SCENARIOS / "reverse-berth.toml")
    run = simulate(replace(sc, goal=replace(sc.goal, approach="stern")))
    assert run.docked
    modes = [m for i, m in enumerate(run.modes) if i == 0 or run.modes[i - 1] != m]
    assert modes == ["transit", "staging", "astern"]
    changes = [e["detail"] for e in run.events if e["event"] == "mode"]
    assert changes == ["transit -> staging", "staging -> astern"]
    # backed in: the last leg is sailed astern, bow out
    astern = run.nu[:-1][np.array(run.modes) == "astern"]
    assert np.median(astern[:, 0]) < 0


def test_a_lagging_boat_closes_on_an_obstacle_slowly_and_runs_along_it_faster(small, supervisor):
    """``slow_zone_along``: in transit and on the legs the slow zone bounds the speed towards
    an obstacle, the gentler zone the whole speed; turning (the staging turn, a turn back) and
    without it (None), the slow zone bounds every motion. The kinematic plant's default has
    one too: it passes a pier faster than it may close on it."""
    from autoberth.planning import planner

    config = MpcConfig(slow_zone=(2.0, 0.25, 0.05), slow_zone_along=(1.5, 0.5, 0.1))
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2],
                             small.goal.pose[:2])
    lagging = Supervisor(small, config, Route.from_path(path, small))
    v = small.vessel
    beside = np.array([40.0 - v.beam / 2 - 1.0, 40.0, np.pi / 2])  # 1 m off the pier's west face, bow north
    facing = np.array([40.0 - v.length / 2 - 1.0, 40.0, 0.0])  # 1 m off it, bow towards it
    ahead = np.array([1.0, 0.0, 0.0])

    def cap(sup, eta, nu):
        return sup.speed_cap(Snapshot(t=0.0, eta=eta, nu=nu))

    assert cap(lagging, beside, ahead) == pytest.approx(0.5)  # along the face: the gentler zone
    assert cap(lagging, facing, ahead) == pytest.approx(0.25)  # towards it: the slow zone
    assert cap(lagging, beside, np.zeros(3)) == pytest.approx(0.25)  # at rest: every way is towards it
    assert cap(lagging, beside, np.array([0.0, -0.3, 0.0])) == pytest.approx(0.25)  # crabbing towards it
    whole = Supervisor(small, MpcConfig(slow_zone_along=None), Route.from_path(path, small))
    for eta, nu in ((beside, ahead), (facing, ahead), (beside, np.zeros(3))):
        assert cap(whole, eta, nu) == pytest.approx(0.5)  # without it: every motion alike
    along = MpcConfig().slow_zone_along
    assert braking(along, 1.0) > braking(MpcConfig().slow_zone, 1.0)
    assert cap(supervisor, beside, ahead) == pytest.approx(braking(along, 1.0))  # the default: along it faster
    assert cap(supervisor, facing, ahead) == pytest.approx(0.5)  # than towards it
    assert lagging.mode == "transit"
    turning = Supervisor(small, config, Route.from_path(path, small))
    h = turning.route.tracker.heading_at(0.0)
    turning.targets(Snapshot(t=0.0, eta=np.array([*small.start[:2], h + np.pi]), nu=np.zeros(3)))
    assert turning.mode == "turn"  # pointing back along its path: it stops and turns
    for eta, nu in ((beside, ahead), (facing, ahead), (beside, np.zeros(3))):
        assert cap(turning, eta, nu) == pytest.approx(0.25)  # turning: every motion alike
    lagging.s = lagging.route.tracker.length  # at the end of the path: on the approach leg,
    assert lagging.mode == "approach"  # which runs along the pier: as in transit
    assert cap(lagging, beside, ahead) == pytest.approx(0.5)
    assert cap(lagging, facing, ahead) == pytest.approx(0.25)


def test_a_lagging_boat_moves_over_for_an_overtaking_vessel_and_back_once_it_is_past(small):
    """``MpcConfig.give_way`` (the dynamic plant's settings): a faster vessel coming up from
    astern whose zone covers the boat's line moves the path window and the target to the side
    away from it until the line clears its zone (``Targets.lane_offset``), within the free
    water; not a slower vessel, one far astern, one whose zone clears the line already, one
    past the bow, nor on the kinematic plant."""
    from shapely.geometry import LineString

    from autoberth.control.problem import ProblemSpec, build_map, build_parameters
    from autoberth.planning import planner
    from autoberth.scenario import Traffic

    config = MpcConfig(give_way=True, traffic_buffer=2.0, traffic_lag=1.5)
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2],
                             small.goal.pose[:2])
    route = Route.from_path(path, small)
    tr = route.tracker
    h = tr.heading_at(0.0)
    e, n = np.array([np.cos(h), np.sin(h)]), np.array([-np.sin(h), np.cos(h)])
    spec = ProblemSpec.of(small, config)
    here = np.array(small.start[:2], float)
    cruise = np.array([small.vessel.cruise_speed, 0.0, 0.0])

    def vessel(behind, right, speed=3.0):
        return Traffic(center=tuple(here - behind * e - right * n), velocity=tuple(speed * e),
                       semi_axes=(6.0, 2.0), heading=float(h))

    def targets(traffic, cfg=config, sup=None, t=0.0):
        sup = sup or Supervisor(small, cfg, route, vessel_axes=spec.mpc_axes)
        return sup, sup.targets(Snapshot(t=t, eta=np.array([*here, h]), nu=cruise, traffic=traffic))

    overtaker = vessel(30.0, 2.0)  # 2 m to starboard of the line, 1.5 m/s faster
    b = spec.mpc_axes(overtaker)[1]
    sup, tg = targets((overtaker,))
    assert tg.lane_offset == pytest.approx(b - 2.0)  # to port, until the line clears its zone
    assert sup.log[-1]["event"] == "keep_clear" and "overtakes: move over" in sup.log[-1]["detail"]
    # the target and the window move over with it
    plain = replace(tg, lane_offset=0.0)
    mpc_map = build_map(small.harbor, small)
    moved, base = (spec.layout.unpack(build_parameters(Snapshot(t=0.0, eta=np.array([*here, h]), nu=cruise,
                                                                traffic=(overtaker,)), x, mpc_map, spec))
                   for x in (tg, plain))
    assert np.allclose((moved["path"] - base["path"])[:2] @ n, b - 2.0)
    assert (tg.eta_f[:2] - targets(())[1].eta_f[:2]) @ n == pytest.approx(b - 2.0, abs=0.3)
    # on the other side, the other way
    assert targets((vessel(30.0, -2.0),))[1].lane_offset == pytest.approx(-(b - 2.0))
    # once its zone is past the bow: back on the path
    past = vessel(-(spec.mpc_axes(overtaker)[0] + small.vessel.length / 2 + 1.0), 2.0)
    _, tg2 = targets((past,), sup=sup, t=0.25)
    assert tg2.lane_offset == 0.0 and sup.log[-1]["detail"] == "the vessel on the line is past: back on the path"
    for others in ((vessel(30.0, 2.0, speed=1.2),),  # slower than the boat
                   (vessel(200.0, 2.0),),  # far astern: 30 s and more away
                   (vessel(30.0, b + 2.0),)):  # its zone clears the line
        assert targets(others)[1].lane_offset == 0.0
    assert targets((overtaker,), cfg=MpcConfig())[1].lane_offset == 0.0  # the kinematic plant
    # the free water bounds it: a zone 40 m wide would push the boat out of the harbor; it
    # moves over only as far as the window stays in the padded map's free water
    wide = Traffic(center=tuple(here - 30.0 * e + 0.5 * n), velocity=tuple(3.0 * e), semi_axes=(6.0, 40.0),
                   heading=float(h))
    sup3, tg3 = targets((wide,))
    assert -40.0 < tg3.lane_offset < 0.0
    assert sup3.waters.free.covers(LineString(tr.window(0.0, 8, sup3.reach.lookahead / 7, tg3.lane_offset)))



def test_a_lagging_boat_moves_out_of_the_band_a_head_on_vessel_sweeps(small):
    """A vessel coming head-on whose zone, swept along its track while it passes the hull,
    covers the boat's line: the boat moves to the side that clears the band with the smaller
    move (starboard on a tie), and back once it is past the stern; not for a vessel crossing,
    one far ahead, one whose band clears the line, one met beyond a bend of the path, nor on
    the kinematic plant."""
    from autoberth.control.problem import ProblemSpec
    from autoberth.planning import planner
    from autoberth.scenario import Traffic

    config = MpcConfig(give_way=True, traffic_buffer=2.0, traffic_lag=1.5)
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2],
                             small.goal.pose[:2])
    route = Route.from_path(path, small)
    h = route.tracker.heading_at(0.0)
    e, n = np.array([np.cos(h), np.sin(h)]), np.array([-np.sin(h), np.cos(h)])
    spec = ProblemSpec.of(small, config)
    here = np.array(small.start[:2], float)
    cruise = np.array([small.vessel.cruise_speed, 0.0, 0.0])

    def vessel(ahead, left, drift=0.0, speed=2.0):
        return Traffic(center=tuple(here + ahead * e + left * n), velocity=tuple(-speed * e + drift * n),
                       semi_axes=(6.0, 2.0), heading=float(np.degrees(h)) + 180.0)

    def targets(traffic, cfg=config, sup=None, t=0.0, straight=True):
        if sup is None:
            sup = Supervisor(small, cfg, route, vessel_axes=spec.mpc_axes)
            if straight:  # this harbor's transit is 30 m long: the band as if it ran on straight
                sup.keep_clear.straight_ahead = lambda tracker, s, dist, transit_left: True
        return sup, sup.targets(Snapshot(t=t, eta=np.array([*here, h]), nu=cruise, traffic=traffic))

    # here the path turns to the berth 30 m ahead: a vessel met beyond that is no reason to move
    assert targets((vessel(40.0, 1.0),), straight=False)[1].lane_offset == 0.0
    sup = targets((vessel(40.0, 1.0),), straight=False)[0]
    assert sup.keep_clear.straight_ahead(sup.route.tracker, sup.s, 20.0,
                                         remaining(sup.route, sup.s, sup.staged) - sup.reach.approach)
    b = spec.mpc_axes(vessel(40.0, 0.0))[1]
    sup, tg = targets((vessel(40.0, 1.0),))  # 1 m to port of the line: starboard is the smaller move
    assert tg.lane_offset == pytest.approx(1.0 - b)
    assert sup.log[-1]["event"] == "keep_clear" and "comes head-on: move over" in sup.log[-1]["detail"]
    assert targets((vessel(40.0, -1.0),))[1].lane_offset == pytest.approx(b - 1.0)  # to port
    # dead ahead: starboard, unless the free water does not allow all of it (here, near the
    # harbor's edge, it allows only part: then the other way)
    sup0, tg0 = targets((vessel(40.0, 0.0),))
    fits = sup0.keep_clear.free_offset(-b, sup0.waters.free, sup0.route.tracker, sup0.s) == -b
    assert tg0.lane_offset == pytest.approx(-b if fits else b)
    sup0.waters.free = None  # open water
    assert sup0.targets(Snapshot(t=0.25, eta=np.array([*here, h]), nu=cruise,
                                 traffic=(vessel(40.0, 0.0),))).lane_offset == pytest.approx(-b)
    # drifting across while it passes: the band is where its zone is at the bow and at the stern
    drift = 0.5
    drifting = vessel(40.0, 1.0, drift=drift)
    a, bd = spec.mpc_axes(drifting)  # its zone grows with its speed
    t_in = (40.0 - a - small.vessel.length / 2) / (cruise[0] + 2.0)
    assert targets((drifting,))[1].lane_offset == pytest.approx(1.0 + drift * t_in - bd)
    # past the stern: back on the path
    a = spec.mpc_axes(vessel(40.0, 0.0))[0]
    _, tg2 = targets((vessel(-(a + small.vessel.length / 2 + 1.0), 0.0),), sup=sup, t=0.25)
    assert tg2.lane_offset == 0.0 and sup.log[-1]["detail"] == "the vessel on the line is past: back on the path"
    crossing = Traffic(center=tuple(here + 40.0 * e), velocity=tuple(2.0 * n), semi_axes=(6.0, 2.0),
                       heading=float(np.degrees(h)) + 90.0)
    for others in ((crossing,), (vessel(200.0, 0.0),), (vessel(40.0, b + 1.0),)):
        assert targets(others)[1].lane_offset == 0.0
    assert targets((vessel(40.0, 1.0),), cfg=MpcConfig())[1].lane_offset == 0.0  # the kinematic plant

def test_a_lagging_boat_gives_way_to_a_vessel_crossing_its_path_and_goes_on_once_it_has_passed(small, supervisor):
    """``MpcConfig.give_way`` (the dynamic plant's settings): a vessel that will be on the path
    ahead when the boat gets there stops it short of the vessel's zone (the surge ahead and the
    target; crabbing and backing stay free); not a vessel along the path, one it passes well
    ahead of, one it is already in the zone of, nor on the kinematic plant."""
    from autoberth.planning import planner
    from autoberth.scenario import Traffic

    config = MpcConfig(give_way=True, traffic_buffer=2.0, traffic_lag=1.5)
    path = planner.plan_path(planner.padded_map(small.harbor, small.vessel), small.start[:2],
                             small.goal.pose[:2])
    tr = Route.from_path(path, small).tracker
    s_meet = 25.0
    p, h = tr.point_at(s_meet), tr.heading_at(s_meet)
    n = np.array([-np.sin(h), np.cos(h)])  # across the path
    cruise = np.array([small.vessel.cruise_speed, 0.0, 0.0])

    from autoberth.control.problem import ProblemSpec, capped_bounds

    spec = ProblemSpec.of(small, config)

    def targets(traffic, cfg=config, t=0.0, sup=None):
        sup = sup or Supervisor(small, cfg, Route.from_path(path, small), vessel_axes=spec.mpc_axes)
        snap = Snapshot(t=t, eta=np.array([*small.start[:2], h]), nu=cruise, traffic=traffic)
        return sup, sup.targets(snap)

    def vessel(offset, velocity):
        return Traffic(center=tuple(p + offset * n), velocity=tuple(velocity), semi_axes=(6.0, 2.0),
                       heading=float(np.arctan2(velocity[1], velocity[0])))

    crossing = vessel(-20.0, n)  # on the path from t = 10 s to 30 s; the boat would be there at 17 s
    sup, tg = targets((crossing,))
    assert np.isfinite(tg.surge_max) and tg.mode is Mode.TRANSIT
    assert tr.project(tg.eta_f[:2], s_hint=0.0) < s_meet - 5.0  # the target short of its zone
    assert sup.log[-1]["event"] == "give_way" and "crosses the path ahead" in sup.log[-1]["detail"]
    # once it has passed, the way is clear again
    _, tg = targets((vessel(20.0, n),), sup=sup, t=0.25)
    assert tg.surge_max == np.inf and sup.log[-1]["detail"] == "the way ahead is clear"
    for others in ((vessel(-200.0, n),),  # far away: the boat passes well ahead of it
                   (vessel(-20.0, 1.5 * np.array([np.cos(h), np.sin(h)])),),  # along the path
                   (Traffic(center=tuple(small.start[:2]), velocity=tuple(n), semi_axes=(6.0, 2.0),
                            heading=float(np.arctan2(n[1], n[0]))),)):  # the boat is in its zone already
        assert targets(others)[1].surge_max == np.inf
    assert targets((crossing,), cfg=MpcConfig())[1].surge_max == np.inf  # the kinematic plant dodges as it plans
    with pytest.raises(ValueError, match="give_way needs vessel_axes"):
        Supervisor(small, config, Route.from_path(path, small))
    # the surge ahead is bounded, backing and crabbing are not
    lo, hi = capped_bounds(spec, np.inf, 0.3)
    assert hi[0] == 0.3 and lo[0] == spec.nu_min[0] and hi[1] == spec.nu_max[1] and lo[1] == spec.nu_min[1]
    assert [b.tolist() for b in capped_bounds(spec, np.inf)] == [spec.nu_min.tolist(), spec.nu_max.tolist()]
