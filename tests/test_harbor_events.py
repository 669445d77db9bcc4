"""Harbor events keep what the harbor is (its speed limit, its origin) and reach every part of the
controller that looks at the water: the MPC's map, the planner, the supervisor's free water and
its turn-back check."""
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point

import autoberth.control.mpc as mpc
from autoberth.api import simulate
from autoberth.control.mpc import MpcConfig, plan_route
from autoberth.control.supervisor import Supervisor
from autoberth.outputs.metrics import compute_metrics
from autoberth.scenario import Event, Traffic, load_scenario
from autoberth.sim.world import Snapshot, World

SMALL = Path(__file__).resolve().parents[1] / "scenarios" / "small.toml"
ORIGIN = (57.688, 11.845)
BUOY = ((87.0, 56.0), (88.0, 56.0), (88.0, 57.0), (87.0, 57.0))  # 1 m, in the far corner


def _square(x, y, side):
    return ((x, y), (x + side, y), (x + side, y + side), (x, y + side))


def small(speed_limit=0.8, events=()):
    sc = load_scenario(SMALL)
    return replace(sc, harbor=replace(sc.harbor, speed_limit=speed_limit, origin=ORIGIN),
                   events=tuple(events))


def _kept(harbor, like):
    assert harbor.speed_limit == like.speed_limit
    assert harbor.origin == like.origin
    assert harbor.safety_margin == like.safety_margin
    assert harbor.boundary == like.boundary


def test_the_world_keeps_the_speed_limit_and_origin_through_add_and_remove():
    sc = small(events=(Event(at=1.0, kind="add_obstacle", polygon=BUOY, name="buoy"),
                       Event(at=2.0, kind="remove_obstacle", name="buoy")))
    world = World(sc)
    first = world.harbor
    world.advance(1.0)
    added = world.harbor
    assert added is not first and world.version == 1
    _kept(added, sc.harbor)
    assert len(added.obstacles) == len(sc.harbor.obstacles) + 1
    assert added.obstacle_names[-1] == "buoy"
    assert world.snapshot(1.0, (12.0, 15.0, 0.0), (0.0, 0.0, 0.0)).harbor is added
    world.advance(2.0)
    removed = world.harbor
    assert world.version == 2
    _kept(removed, sc.harbor)
    assert removed.obstacles == sc.harbor.obstacles


def test_plan_route_keeps_the_speed_limit_and_origin_when_it_avoids_a_vessel(monkeypatch):
    sc = small()
    seen = []
    original = mpc.plan_approach

    def spy(scenario, harbor, *args, **kwargs):
        seen.append(harbor)
        return original(scenario, harbor, *args, **kwargs)

    monkeypatch.setattr(mpc, "plan_approach", spy)
    moored = Traffic(center=(25.0, 50.0), velocity=(0.0, 0.0), semi_axes=(4.0, 1.5), heading=0.0,
                     name="moored")
    plan_route(sc, sc.harbor, sc.start, traffic=(moored,), avoid=(0,))
    (harbor,) = seen
    _kept(harbor, sc.harbor)
    assert len(harbor.obstacles) == len(sc.harbor.obstacles) + 1
    assert harbor.obstacle_names[-1] == "moored"


def test_a_closed_loop_with_an_obstacle_appearing_keeps_the_speed_limit():
    sc = small(events=(Event(at=1.0, kind="add_obstacle", polygon=BUOY, name="buoy"),))
    run = simulate(sc)
    m = compute_metrics(run)
    assert m["docked"], m["reason"]
    assert m["speed_limit_mps"] == pytest.approx(0.8)
    assert m["top_speed_mps"] <= 0.8 + 1e-9
    assert run.harbor_log[-1].speed_limit == 0.8


def _supervisor(sc):
    return Supervisor(sc, MpcConfig(), plan_route(sc, sc.harbor, sc.start))


def _with(harbor, polygon, name):
    return replace(harbor, obstacles=tuple(harbor.obstacles) + (polygon,),
                   obstacle_names=(harbor.obstacle_names or (None,) * len(harbor.obstacles)) + (name,))


def test_the_supervisors_free_water_sees_a_new_obstacle():
    sc = small()
    sup = _supervisor(sc)
    inside = Point(22.0, 42.0)
    start = np.asarray(sc.start, float)
    sup.targets(Snapshot(t=0.0, eta=start, nu=np.zeros(3), harbor=sc.harbor))
    assert sup.waters.free.contains(inside)
    before = sup.waters.free
    sup.targets(Snapshot(t=0.25, eta=start, nu=np.zeros(3), harbor=sc.harbor))
    assert sup.waters.free is before  # the same harbor: not computed again
    barge = _with(sc.harbor, _square(20.0, 40.0, 4.0), "barge")
    sup.targets(Snapshot(t=0.5, eta=start, nu=np.zeros(3), harbor=barge))
    assert not sup.waters.free.contains(inside)
    changed = sup.waters.free
    sup.targets(Snapshot(t=0.75, eta=start, nu=np.zeros(3), harbor=barge))
    assert sup.waters.free is changed


def test_the_turn_back_room_is_checked_on_the_harbor_in_force():
    sc = small()
    sup = _supervisor(sc)
    eta = np.asarray(sc.start, float)  # (12, 15) heading east: room to turn in the open harbor
    sup.targets(Snapshot(t=0.0, eta=eta, nu=np.zeros(3), harbor=sc.harbor))
    assert sup.turn_back.room(eta, 0.9 * math.pi, 0.0, sup.waters.harbor) is not None
    # a float moored 2.5 m off the port side: the hull turning on the spot would sweep over it
    beside = _with(sc.harbor, ((9.0, 19.5), (15.0, 19.5), (15.0, 21.0), (9.0, 21.0)), "float")
    sup = _supervisor(sc)
    sup.targets(Snapshot(t=0.0, eta=eta, nu=np.zeros(3), harbor=beside))
    assert sup.turn_back.room(eta, 0.9 * math.pi, 0.0, sup.waters.harbor) is None
