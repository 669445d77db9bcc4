"""Docking at any berth: the approach, the speed caps, the settle, progress supervision, and the
contact check between control steps."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

import autoberth
from autoberth import geometry
from autoberth.control.mpc import MpcConfig, plan_route
from autoberth.control.supervisor import Mode, Supervisor
from autoberth.planning.approach import berth_requirements, plan_approach, route_maps
from autoberth.scenario import parse_scenario
from autoberth.sim import swept_clearance
from autoberth.sim.world import Snapshot

SCENARIOS = __import__("pathlib").Path(__file__).resolve().parents[1] / "scenarios"

# An open harbor with one long pier; the berth on its east face, bow north, and a start to the
# north-west: the path arrives from the north, against the berth heading (the first case).
OPPOSED = {
    "name": "opposed",
    "harbor": {"boundary": [[0, 0], [140, 0], [140, 120], [0, 120]],
               "obstacles": [[[60, 20], [68, 20], [68, 90], [60, 90]]]},
    "start": {"pose": [30.0, 105.0, 0.0]},
    "goal": {"pose": [70.95, 55.0, 90.0], "time_limit": 400.0},
}


@pytest.fixture(scope="module")
def small():
    return autoberth.load_scenario(SCENARIOS / "small.toml")


@pytest.fixture(scope="module")
def opposed():
    return parse_scenario(OPPOSED, "opposed.toml")


@pytest.fixture(scope="module")
def opposed_run(opposed):
    run = autoberth.dock(opposed)
    return run, run.metrics()


def test_a_berth_opposing_the_arrival_docks_settled_the_right_way_round(opposed, opposed_run):
    run, m = opposed_run
    assert m["docked"] and m["reason"] == "docked", m["reason"]
    assert m["final_position_error_m"] <= 0.10 and m["final_heading_error_deg"] <= 1.0
    assert m["min_margin_clearance_m"] >= 0.0 and not m["collision"]
    assert m["top_speed_mps"] <= opposed.harbor.speed_limit + 1e-9
    # settled: the last settle_time seconds at rest inside the tolerances
    r = run.result
    tail = r.t >= r.t[-1] - opposed.goal.settle_time - 1e-9
    assert m["settle"]["held_s"] == pytest.approx(opposed.goal.settle_time)
    nu = r.nu_actual[tail]
    assert np.all(np.hypot(nu[:, 0], nu[:, 1]) <= 0.05 + 1e-9) and np.all(np.abs(nu[:, 2]) <= 0.01 + 1e-9)


def test_the_approach_is_lined_up_on_the_berth_and_clear_on_the_real_hull(opposed):
    plan = plan_approach(opposed, opposed.harbor, route_maps(opposed.harbor, opposed.vessel),
                         opposed.start)
    ap = plan.approach
    assert ap.kind in ("bow", "stern", "side")
    assert ap.staging[2] == pytest.approx(opposed.goal.pose[2])
    # the staging pose and the leg keep the margin (the berth's own pier: what the berth leaves)
    req, _ = berth_requirements(opposed, opposed.harbor)
    pier = ShapelyPolygon(opposed.harbor.obstacles[0])
    hull = geometry.hull_polygon(ap.staging, opposed.vessel.length, opposed.vessel.beam)
    assert pier.distance(hull) >= req[0] - 1e-9
    assert np.allclose(plan.path[-1], opposed.goal.pose[:2])
    assert np.allclose(plan.path[-2], ap.staging[:2])


def test_the_turn_at_the_staging_point_is_checked_from_the_heading_before_a_stub():
    from autoberth.planning.approach import _arrival

    # a staging point snapped into the padding ends the path with a stub a few cm long, at right
    # angles to the way the boat really arrives (south)
    path = np.array([[90.0, 60.0], [36.35, 61.65], [36.25, 47.05], [36.38, 47.05]])
    heading, before = _arrival(path, 0.0, back=6.25)
    assert heading == pytest.approx(math.atan2(47.05 - 61.65, 36.25 - 36.35))
    assert np.allclose(before, path[1])
    # a last segment longer than ``back`` is the arrival heading itself
    heading, before = _arrival(path[:3], 0.0, back=6.25)
    assert heading == pytest.approx(math.atan2(47.05 - 61.65, 36.25 - 36.35))
    assert _arrival(path[:1], 0.3, back=6.25)[0] == 0.3  # no segment: the start heading


def test_the_stub_into_a_staging_point_in_the_padding_is_cut():
    from autoberth.planning.approach import _without_stub

    path = np.array([[12.0, 15.0], [51.65, 26.35], [51.75, 32.5], [50.95, 32.5]])
    assert np.array_equal(_without_stub(path, 6.25), path[[0, 1, 3]])  # straight into the point
    assert np.array_equal(_without_stub(path[:3], 6.0), path[:3])  # a last segment of 6.15 m stays
    assert np.array_equal(_without_stub(path[2:], 6.25), path[2:])  # two points: nothing to cut


def test_a_start_that_rounds_the_pier_head_docks_in_its_time():
    # from east of the T-pier's stem the path rounds the head's west end and comes down to the
    # berth; it used to arrive at the staging point "lined up" through a 13 cm stub, turn to the
    # berth heading 27 m early and stall at the head's corner
    sc = autoberth.load_scenario(SCENARIOS / "shapes" / "t-pier.toml")
    sc = replace(sc, start=(94.5, 12.85, 0.22), goal=replace(sc.goal, time_limit=600.0))
    plan = plan_approach(sc, sc.harbor, route_maps(sc.harbor, sc.vessel), sc.start)
    run = autoberth.dock(sc)
    m = run.metrics()
    assert m["docked"] and not m["collision"], m["reason"]
    assert m["time_to_dock_s"] < 400.0
    if plan.approach.kind == "bow":
        assert abs(plan.approach.turn) > math.radians(45)  # the real turn, not the stub's 0


def test_a_larger_buffer_is_kept_where_the_harbor_allows_it_and_dropped_where_not(opposed):
    from autoberth.planning.approach import HULL_BUFFER, _checker

    maps = route_maps(opposed.harbor, opposed.vessel)
    base = plan_approach(opposed, opposed.harbor, maps, opposed.start)
    roomy = plan_approach(opposed, opposed.harbor, maps, opposed.start, buffer=0.6)
    check = _checker(opposed, opposed.harbor, 0.6)
    ap = roomy.approach
    assert check.clear(check.leg(ap.staging, np.asarray(opposed.goal.pose))) is None
    assert check.clear(check.hull(ap.staging)) is None
    # no candidate keeps 5 m in this harbor: the plan is the one with the MPC's own buffer
    fallback = plan_approach(opposed, opposed.harbor, maps, opposed.start, buffer=5.0)
    assert fallback.approach.key == base.approach.key
    assert np.array_equal(fallback.approach.staging, base.approach.staging)
    assert np.array_equal(fallback.path, base.path)
    assert MpcConfig().approach_buffer == HULL_BUFFER


@pytest.mark.parametrize("kind", ["bow", "stern"])
def test_goal_approach_restricts_the_kind(opposed, kind):
    sc = replace(opposed, goal=replace(opposed.goal, approach=kind))
    plan = plan_approach(sc, sc.harbor, route_maps(sc.harbor, sc.vessel), sc.start)
    assert plan.approach.kind == kind
    route = plan_route(sc, sc.harbor, sc.start)
    assert route.astern == (kind == "stern")


def test_a_lower_speed_limit_is_never_exceeded(small):
    sc = replace(small, harbor=replace(small.harbor, speed_limit=0.8))
    m = autoberth.dock(sc).metrics()
    assert m["docked"], m["reason"]
    assert 0.7 < m["top_speed_mps"] <= 0.8 + 1e-9


def _snap(t, eta):
    return Snapshot(t=t, eta=np.asarray(eta, float), nu=np.zeros(3))


def test_no_progress_asks_for_another_approach_then_gives_up(small):
    config = MpcConfig()
    sup = Supervisor(small, config, plan_route(small, small.harbor, small.start))
    first = sup.route.approach.key
    eta = np.asarray(small.start, float)
    t, requests = 0.0, []
    while sup.verdict is None and t < 400:
        sup.targets(_snap(t, eta))  # the boat never moves
        req = sup.replan_request(_snap(t, eta), False)
        if req is not None:
            requests.append(req)
            sup.replanned(_snap(t, eta), req, plan_route(small, small.harbor, eta, exclude=req.exclude))
        t += 0.25
    stuck = [e for e in sup.log if e["event"] == "stuck"]
    assert [r.reason for r in requests] == ["no progress"] * config.supervisor.max_stuck
    assert first in requests[0].exclude  # the approach that got stuck is not planned again
    # one event per time without progress, and the last one's verdict
    assert len(stuck) == config.supervisor.max_stuck + 2 and sup.verdict == "stuck"
    assert stuck[-1]["detail"].startswith(f"{config.supervisor.max_stuck} re-plans made no progress; nearest ")
    assert stuck[0]["t"] == pytest.approx(config.supervisor.stuck_time, abs=0.25)


def test_a_long_hold_ends_the_run_as_boxed_in(small):
    config = MpcConfig()
    sup = Supervisor(small, config, plan_route(small, small.harbor, small.start))
    eta = np.asarray(small.start, float)
    sup.hold(_snap(0.0, eta), "every way blocked (test)")
    t = 0.0
    while sup.verdict is None and t < 300:
        assert sup.targets(_snap(t, eta)).mode is Mode.HOLD
        t += 0.25
    assert sup.verdict == "boxed_in" and t == pytest.approx(config.supervisor.boxed_in_after, abs=0.5)


def test_a_contact_between_two_rows_is_caught():
    # a thin post the hull passes through between two rows 0.25 s apart, clear at both rows
    sc = parse_scenario({
        "name": "post", "harbor": {"boundary": [[0, 0], [100, 0], [100, 40], [0, 40]],
                                   "obstacles": [[[49.9, 18.8], [50.1, 18.8], [50.1, 19.0], [49.9, 19.0]]]},
        "start": {"pose": [10.0, 20.0, 90.0]}, "goal": {"pose": [90.0, 20.0, 90.0]}}, "post.toml")
    v = sc.vessel
    # heading north, moving east 5 m in one step: at both ends the hull is clear of the post
    a, b = (47.0, 20.0, math.pi / 2), (53.0, 20.0, math.pi / 2)
    for pose in (a, b):
        assert geometry.clearance(geometry.hull_polygon(pose, v.length, v.beam), sc.harbor) > 0
    assert swept_clearance(v, a, b, sc.harbor, (), 0.25) < 0


# A start deep in a slip of beam + 2 m between two moored boats, the bow 1.5 m off the pier.
SLIP_START = {
    "name": "leave-slip",
    "harbor": {"boundary": [[0, 0], [150, 0], [150, 90], [0, 90]],
               "obstacles": [{"name": "pier", "vertices": [[30, 62], [120, 62], [120, 65], [30, 65]]},
                             {"name": "boat-w1", "vertices": [[68.05, 49], [72.05, 49], [72.05, 61], [68.05, 61]]},
                             {"name": "boat-e1", "vertices": [[77.95, 49], [81.95, 49], [81.95, 61], [77.95, 61]]}]},
    "start": {"pose": [75.0, 54.25, 90.0]},
    "goal": {"pose": [40.0, 20.0, 0.0]},
}


def test_a_start_deep_in_a_slip_leaves_astern_along_its_axis():
    sc = parse_scenario(SLIP_START, "t.toml")
    plan = plan_approach(sc, sc.harbor, route_maps(sc.harbor, sc.vessel), sc.start)
    first = plan.path[1] - plan.path[0]
    assert np.allclose(plan.path[0], sc.start[:2]) and float(np.hypot(*first)) > 6.7
    assert abs(first[0]) < 1e-6 and first[1] < 0  # straight out astern (the bow points north)


@pytest.mark.parametrize("approach", ["auto", "bow", "stern"])
def test_a_start_no_route_can_leave_is_refused_as_the_start(approach):
    """Whatever the kinds asked for, the refusal is about the start (not "no ... approach into
    the berth"), quotes the exact padding's limit and names the nearest obstacles by name: the
    slip of SLIP_START with a boat moored across its mouth, 1 m off the stern."""
    across = {"name": "boat-across", "vertices": [[71, 45.5], [79, 45.5], [79, 47], [71, 47]]}
    raw = {**SLIP_START, "harbor": {**SLIP_START["harbor"], "obstacles": [*SLIP_START["harbor"]["obstacles"], across]},
           "goal": {**SLIP_START["goal"], "approach": approach}}
    sc = parse_scenario(raw, "t.toml")
    with pytest.raises(autoberth.PlanningError) as info:
        plan_approach(sc, sc.harbor, route_maps(sc.harbor, sc.vessel), sc.start)
    msg, exc = str(info.value), info.value
    assert exc.about == "start" and exc.obstacles == (1, 2)
    assert msg.startswith("the start (75, 54.25, 90°) is ") and "approach into the berth" not in msg
    assert "more than the 6.7 m allowed" in msg
    assert msg.endswith("the nearest obstacles are 1 (boat-w1), 2 (boat-e1) and 3 (boat-across), "
                        "1.00 m from the hull at the start")


def test_a_berth_refusal_without_a_named_obstacle_names_the_nearest():
    """A refusal about the berth whose reason names no obstacle (a berth far from the free
    water reachable from the start, in nobody's padding) gets the obstacle nearest its hull."""
    from autoberth.planning import approach as ap

    sc = parse_scenario(OPPOSED, "t.toml")
    err = autoberth.PlanningError("no path from start (30.0, 105.0) to the berth (71.0, 55.0): the berth is "
                                  "9.0 m from free water reachable from the start", about="berth",
                                  detail="is 9.0 m from free water reachable from the start")
    out = ap._berth_error(sc, sc.harbor, route_maps(sc.harbor, sc.vessel)[-1], np.array(sc.start), err)
    assert str(out) == ("no approach into the berth (70.95, 55, 90°): no path from start (30.0, 105.0) to the "
                        "berth (71.0, 55.0): the berth is 9.0 m from free water reachable from the start; the "
                        "nearest obstacle is 0, 1.00 m from the hull at the berth")
    assert out.about == "berth"


# -- turning round where there is room, then backing the rest of the path --------------------

def _canal(basin: bool = True):
    """canal-facing-out.toml, or the same canal with no basin (a channel 12.5 m wide from end
    to end: no room to turn round anywhere)."""
    raw = __import__("tomllib").loads((SCENARIOS / "berths" / "canal-facing-out.toml").read_text())
    if not basin:
        raw["harbor"]["boundary"] = [[0, 24], [150, 24], [150, 36.5], [0, 36.5]]
        raw["start"]["pose"] = [20.0, 28.0, 0.0]
    return parse_scenario(raw, "canal.toml")


def _plan(scenario):
    return plan_approach(scenario, scenario.harbor, route_maps(scenario.harbor, scenario.vessel),
                         np.asarray(scenario.start, float))


def test_a_berth_facing_out_of_a_narrow_canal_is_backed_into_after_turning_round_in_the_basin():
    from autoberth.planning.approach import turn_room
    from autoberth.planning.planner import PathTracker

    sc = _canal()
    plan = _plan(sc)
    assert plan.approach.kind in ("side", "stern") and math.isfinite(plan.s_astern)
    tr = PathTracker(plan.path)
    turn_at = tr.point_at(plan.s_astern)
    assert turn_at[0] < 80.0, "the turn round is in the basin, not in the canal (x > 80)"
    # the turn there keeps the margin on the real hull, and it is a turn round
    before, back = tr.heading_at(plan.s_astern - 1e-6), tr.heading_at(plan.s_astern + 1e-6) + math.pi
    assert abs(plan.astern_turn) > math.radians(150)
    assert turn_room(sc, (*turn_at, before), back)[1] is None
    # why: arriving ahead, the boat has no room to turn to the berth heading at the staging point
    arrive = tr.heading_at(plan.s_stage - 1e-6)
    assert turn_room(sc, (*plan.approach.staging[:2], arrive), sc.goal.pose[2])[1] is not None
    # the rest of the path is sailed astern: its heading reversed ends near the berth heading
    assert abs(math.remainder(arrive + math.pi - sc.goal.pose[2], 2 * math.pi)) < math.radians(30)


def test_with_no_room_to_turn_round_anywhere_the_candidates_say_so():
    plan = _plan(_canal(basin=False))
    assert plan.approach.kind == "direct" and not math.isfinite(plan.s_astern)
    assert any("nor to turn round before it" in why for why in plan.rejected), plan.rejected


def test_the_phase_on_a_route_that_turns_round():
    from autoberth.control.config import SupervisorConfig
    from autoberth.control.route import Route
    from autoberth.control.targets import astern_phase

    sc = _canal()
    route = Route.from_plan(_plan(sc), sc)
    cfg = SupervisorConfig()
    s_t = route.s_astern
    ahead = route.tracker.heading_at(s_t - 1e-6)
    back = route.astern_heading(s_t)
    at = lambda s, psi, was="": astern_phase(route, s, (*route.tracker.point_at(s), psi), cfg, was)  # noqa: E731
    assert at(s_t - cfg.stage_zone - 1.0, ahead) == ""  # on the way to the turn point
    assert at(s_t, ahead) == "turning"  # arrived, not turned yet
    assert at(s_t, back + math.radians(10)) == "backing"  # turned (within round_heading)
    assert at(s_t + cfg.round_committed + 0.5, ahead) == "backing"  # well past it, whatever the heading
    # backing holds through a bend, where the heading lags the path's (no flicker back to turning)
    assert at(s_t + 1.0, back + math.radians(60), was="backing") == "backing"
    # another route has no phase
    assert astern_phase(replace(route, s_astern=math.inf), s_t, (0.0, 0.0, 0.0), cfg) == ""


def test_a_corner_into_a_canal_gets_a_lead_in_lined_up_with_it_and_an_open_corner_does_not():
    from autoberth.planning import planner
    from autoberth.planning.approach import HULL_BUFFER, lead_ins, turn_room

    raw = __import__("tomllib").loads((SCENARIOS / "berths" / "canal-facing-out.toml").read_text())
    raw["harbor"]["obstacles"] = []
    raw["start"]["pose"] = [70.0, 44.0, 0.0]  # north of the mouth: the path turns 55° into it
    raw["goal"]["pose"] = [120.0, 30.25, 0.0]
    sc = parse_scenario(raw, "mouth.toml")
    check = approach_checker(sc)
    pmap = planner.padded_map(sc.harbor, sc.vessel)
    path = planner.plan_path(pmap, np.asarray(sc.start[:2]), np.asarray(sc.goal.pose[:2]))
    assert len(path) == 3 and abs(math.remainder(_hd(path[2] - path[1]) - _hd(path[1] - path[0]), 2 * math.pi)) > 0.5
    led = lead_ins(check, pmap, path)
    assert len(led) == 4 and np.allclose(led[[0, 2, 3]], path)
    lead, corner = led[1], led[2]
    assert lead[0] < 80.0  # in the basin
    t_out = _hd(path[2] - path[1])
    assert abs(math.remainder(_hd(corner - lead) - t_out, 2 * math.pi)) < 1e-6  # lined up with the canal
    assert np.hypot(*(corner - lead)) >= sc.vessel.length / 2 - 1e-9
    assert turn_room(sc, (*lead, _hd(lead - led[0])), t_out, HULL_BUFFER)[1] is None  # room to line up there
    # a corner with room all round is left alone
    open_sc = parse_scenario({"name": "open", "harbor": {"boundary": [[0, 0], [100, 0], [100, 100], [0, 100]]},
                              "start": {"pose": [10.0, 10.0, 0.0]}, "goal": {"pose": [50.0, 50.0, 90.0]}}, "open.toml")
    corner_path = np.array([[10.0, 10.0], [50.0, 10.0], [50.0, 50.0]])
    open_map = planner.padded_map(open_sc.harbor, open_sc.vessel)
    assert lead_ins(approach_checker(open_sc), open_map, corner_path) is corner_path


def approach_checker(scenario):
    from autoberth.planning.approach import HULL_BUFFER, _checker
    return _checker(scenario, scenario.harbor, HULL_BUFFER)


def _hd(d) -> float:
    return math.atan2(d[1], d[0])


def test_a_start_stern_to_between_long_boats_leaves_along_its_axis_and_a_blocked_one_is_refused():
    from autoberth.planning import planner
    from autoberth.planning.approach import ways_out

    # med-stern-to's row with longer boats (18 m): the berth is the start, the goal out in the harbor
    raw = __import__("tomllib").loads((SCENARIOS / "berths" / "med-stern-to.toml").read_text())
    shift = {"boat-w1": 0.5, "boat-e1": -0.5}  # 1.0 m to each side of the hull (x 73.05..76.95)
    for o in raw["harbor"]["obstacles"]:
        if o["name"].startswith("boat-"):
            o["vertices"] = [[x + shift.get(o["name"], 0.0), 51.0 if y == 57 else y] for x, y in o["vertices"]]
    raw["start"]["pose"] = list(raw["goal"]["pose"])  # stern 1 m off the quay
    raw["goal"] = {"pose": [40.0, 20.0, 180.0], "approach": "auto", "time_limit": 600}
    sc = parse_scenario(raw, "med-long.toml")
    pmap = planner.padded_map(sc.harbor, sc.vessel)
    start = np.asarray(sc.start, float)
    gap = float(np.hypot(*(planner.snap_point(pmap, start) - start[:2])))
    assert gap > 2 * pmap.padding  # farther than the planner's own snap allows
    with pytest.raises(planner.PlanningError, match="from free water"):
        planner.check_start(pmap, start[:2], sc.goal.pose[:2])
    exits = ways_out(sc, sc.harbor, pmap, start)
    assert exits[0] is None and np.allclose(exits[1], planner.snap_point(pmap, start))  # the nearest, checked
    for q in exits[1:]:  # each out along the hull's axis, into the free water
        assert abs(math.sin(math.atan2(q[1] - start[1], q[0] - start[0]) - start[2])) < 0.1
        assert pmap.free.covers(Point(q))
    plan = _plan(sc)
    assert np.allclose(plan.path[0], start[:2])
    out = plan.path[1] - plan.path[0]  # the first leg runs out along the hull's axis
    assert abs(math.sin(math.atan2(out[1], out[0]) - start[2])) < 0.1
    # a boat moored across the mouth of the slot: no straight way out, the planner's limit again
    blocked = replace(sc, harbor=replace(sc.harbor, obstacles=sc.harbor.obstacles + (
        ((72.0, 48.0), (78.0, 48.0), (78.0, 49.0), (72.0, 49.0)),),
        obstacle_names=sc.harbor.obstacle_names + ("dinghy",)))  # moored across the way out
    assert ways_out(blocked, blocked.harbor, planner.padded_map(blocked.harbor, blocked.vessel), start) == (None,)


def test_a_start_whose_nearest_free_water_is_a_closed_off_pocket_leaves_along_its_own_axis():
    """A boat bow-in at the end of a dead-end fairway, beside the corner: the free water nearest
    to it is the pocket in the corner, which the padded neighbours close off from the fairway.
    Snapped there, the berth out in the harbor was 'enclosed'; the way out is astern, along the
    hull's axis, into the fairway."""
    from autoberth.planning import planner
    from autoberth.planning.approach import ways_out
    from autoberth.suite import marinas

    sc = marinas.marina(10410, kind="undock").scenario  # a generated Med undocking
    pmap = planner.padded_map(sc.harbor, sc.vessel)
    start = np.asarray(sc.start, float)
    with pytest.raises(planner.PlanningError, match="enclosed"):  # snapped into the pocket
        planner.plan_path(pmap, start[:2], sc.goal.pose[:2])
    exits = ways_out(sc, sc.harbor, pmap, start)
    assert exits[0] is None and len(exits) >= 2
    plan = _plan(sc)
    out = plan.path[1] - plan.path[0]
    assert np.allclose(plan.path[0], start[:2])
    assert math.cos(math.atan2(out[1], out[0]) - start[2]) < -0.99  # astern, along the hull's axis


def test_a_canal_narrower_than_the_turning_circle_is_planned_in_its_widest_water_and_docks():
    """Boats moored in a canal's bends leave less than the hull's turning circle (R + margin
    each side) but more than the hull needs lined up: the planner's map closes the berth off,
    and the route is planned in the widest padding that joins them; the supervisor's free
    water is that map's, and the boat docks with the margin held."""
    import autoberth.api
    from autoberth.control.problem import padding_of
    from autoberth.control.situation import Waters
    from autoberth.planning import planner
    from autoberth.planning.approach import HULL_BUFFER, narrow_map
    from autoberth.suite import marinas

    sc = marinas.marina(15058, kind="canal").scenario
    v, h = sc.vessel, sc.harbor
    exact = planner.padded_map(h, v)
    with pytest.raises(planner.PlanningError, match="enclosed"):
        planner.plan_path(exact, np.asarray(sc.start[:2]), sc.goal.pose[:2])
    r = autoberth.api.route(sc)
    assert v.beam / 2 + h.safety_margin + HULL_BUFFER <= r.padding < padding_of(sc) == pytest.approx(exact.padding)
    narrow = narrow_map(h, v, r.padding)
    inner = r.path[1:-2] if r.approach is not None else r.path[1:-1]
    assert all(narrow.free.buffer(1e-6).covers(Point(p)) for p in inner)
    assert not all(exact.free.covers(Point(p)) for p in r.path[1:-1])  # it goes where the planner's map does not
    # a little wider and the berth is closed off: it is the widest
    with pytest.raises(planner.PlanningError):
        planner.plan_path(narrow_map(h, v, round(r.padding + 0.06, 3)), np.asarray(sc.start[:2]), sc.goal.pose[:2])
    waters = Waters(sc, stopped_speed=0.2)
    assert waters.free_for(None) is waters.free and waters.free_for(r.padding).equals(narrow.free)
    run = autoberth.dock(sc)
    m = run.metrics()
    assert m["docked"] and m["min_margin_clearance_m"] >= 0.0, m["reason"]
