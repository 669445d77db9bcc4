"""COLREG encounter classes (autoberth.colreg), colreg traffic (sim.world) and the generated
encounters (autoberth.suite.encounters)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autoberth import colreg
from autoberth.scenario import Traffic, load_scenario
from autoberth.sim.world import World
from autoberth.suite import encounters

ROOT = Path(__file__).resolve().parents[1]
OWN = dict(length=12.5, beam=3.9)


def own(x=0.0, y=0.0, course_deg=0.0, speed=1.5):
    c = math.radians(course_deg)
    return colreg.Ship.own((x, y, c), (speed * math.cos(c), speed * math.sin(c)), **OWN)


def other(x, y, course_deg, speed, axes=(8.0, 3.0)):
    c = math.radians(course_deg)
    return colreg.Ship.traffic(Traffic(center=(x, y), velocity=(speed * math.cos(c), speed * math.sin(c)),
                                       semi_axes=axes, heading=c))


@pytest.mark.parametrize("target, expect", [
    (other(100, 0, 180, 1.5), "head-on"),
    (other(60, -60, 90, 1.5), "crossing give-way"),  # from starboard (south of an eastbound boat)
    (other(60, 60, -90, 1.5), "crossing stand-on"),  # from port
    (other(40, 0, 0, 0.5), "overtaking"),  # slower, ahead on our course
    (other(-40, 0, 0, 3.0), "being overtaken"),  # faster, astern
    (other(60, -60, 90, 0.1), "safe"),  # stopped: no encounter
    (other(100, 40, 180, 1.5), "safe"),  # passes 40 m off
    (other(-100, 0, 180, 1.5), "safe"),  # astern and opening
])
def test_candidate_classes_from_bearing_course_and_cpa(target, expect):
    g = colreg.measure(own(), target)
    assert colreg.candidate(g, 3.0 + colreg.RISK_EXTRA) == expect


def test_dcpa_is_hull_to_hull_and_tcpa_the_time_to_it():
    # reciprocal courses, 10 m apart sideways, closing at 3 m/s from 100 m
    g = colreg.measure(own(), other(100, 10, 180, 1.5, axes=(8.0, 3.0)))
    assert g.tcpa == pytest.approx(100 / 3.0)
    assert g.dcpa == pytest.approx(10 - 3.9 / 2 - 3.0)  # beam half + the ellipse's across
    assert math.degrees(g.bearing) == pytest.approx(math.degrees(math.atan2(10, 100)))


def test_tracker_takes_a_class_after_a_second_and_keeps_it_through_a_flicker():
    tr = colreg.EncounterTracker(traffic_margin=3.0)
    near, off = other(60, -60, 90, 1.5), other(89, -60, 90, 1.5)
    risk = tr.risk_distance
    # the premise: alone, the two geometries give different classes
    assert colreg.candidate(colreg.measure(own(), near), risk) == "crossing give-way"
    assert colreg.candidate(colreg.measure(own(), off), risk) == "safe"
    seq = []
    for k in range(40):
        t = 0.25 * k
        target = near if k < 8 or k % 2 else off  # steady for 2 s, then flickering
        seq += [(t, c[2]) for c in tr.update(t, own(), [target])]
    assert seq == [(1.0, "crossing give-way")]
    assert tr.classes == ["crossing give-way"]


def test_tracker_returns_to_safe_once_past_and_waits_before_another_encounter():
    tr = colreg.EncounterTracker(traffic_margin=3.0)
    tr.update(0.0, own(), [other(60, -60, 90, 1.5)])
    tr.update(1.0, own(), [other(60, -60, 90, 1.5)])
    assert tr.classes == ["crossing give-way"]
    past = other(60, 60, 90, 1.5)  # now north of our line and opening
    tr.update(2.0, own(), [past])
    assert tr.classes == ["crossing give-way"]  # clear for less than EXIT_HOLD
    tr.update(4.0, own(), [past])
    assert tr.classes == ["safe"]
    again = other(80, -60, 90, 1.5)  # a near miss (DCPA > 0), not a collision course
    assert 0 < colreg.measure(own(), again).dcpa < tr.risk_distance
    tr.update(5.0, own(), [again])
    tr.update(6.5, own(), [again])
    assert tr.classes == ["safe"]  # within REENTRY_HOLD of the end
    tr.update(14.5, own(), [again])
    tr.update(15.5, own(), [again])
    assert tr.classes == ["crossing give-way"]


def _world(behaviour, center, velocity, heading_deg):
    sc = load_scenario(ROOT / "scenarios" / "traffic" / "crossing-ferry.toml")
    v = Traffic(center=center, velocity=velocity, semi_axes=(8.0, 3.0),
                heading=math.radians(heading_deg), name="t", behaviour=behaviour)
    return World(replace(sc, traffic=(v,)))


def _sail(world, steps=200, dt=0.25, us=(15.0, 55.0), vel=(1.4, 0.0)):
    log = []
    for k in range(steps):
        t = k * dt
        eta = np.array([us[0] + vel[0] * t, us[1] + vel[1] * t, 0.0])
        log += world.advance(t, own=(eta, np.array(vel)))
    return log


def test_colreg_vessel_gives_way_to_starboard_when_head_on_and_a_scripted_one_does_not():
    # head-on on our line, 150 m ahead
    scripted = _world("script", (165.0, 55.0), (-1.5, 0.0), 180.0)
    assert _sail(scripted) == []
    w = _world("colreg", (165.0, 55.0), (-1.5, 0.0), 180.0)
    log = _sail(w, steps=10)
    assert [e["detail"] for e in log] and "gives way (head-on)" in log[0]["detail"]
    assert "to starboard" in log[0]["detail"]
    tr = w.traffic(2.5)[0]
    # a westbound vessel's starboard is north: it now moves north of west
    assert tr.velocity[0] < 0 and tr.velocity[1] > 0


def test_colreg_vessel_stands_on_when_we_are_the_give_way_vessel():
    # it comes from our starboard side (south): we give way, it keeps course and speed
    w = _world("colreg", (70.0, 0.0), (0.0, 1.5), 90.0)
    log = _sail(w, steps=120)
    assert log == []
    assert w.traffic(30.0)[0].velocity == (0.0, 1.5)


def test_colreg_vessel_from_port_gives_way_and_resumes_once_clear():
    # from our port side (north), southbound: it gives way (we are on its starboard side)
    w = _world("colreg", (70.0, 110.0), (0.0, -1.5), 270.0)
    log = _sail(w, steps=400)
    details = [e["detail"] for e in log]
    assert details[0].startswith("t gives way (crossing give-way)")
    assert details[-1] == "t resumes its course"
    assert w.traffic(100.0)[0].velocity == (0.0, -1.5)


def test_generated_encounters_are_seeded_valid_and_of_every_kind(tmp_path):
    a = encounters.write(tmp_path / "a", 10, seed=3)
    b = encounters.write(tmp_path / "b", 10, seed=3)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    c = encounters.write(tmp_path / "c", 10, seed=4)
    assert [p.read_bytes() for p in a] != [p.read_bytes() for p in c]
    kinds = [encounters.draw(3, i).kind for i in range(10)]
    assert sorted(set(kinds)) == sorted(encounters.KINDS) and kinds.count("head-on") == 2
    for p in a:
        sc = load_scenario(p)  # loads: validated
        (tr,) = sc.traffic
        assert tr.behaviour == "colreg"
        assert 0.5 <= math.hypot(*tr.velocity) <= 4.0


def test_generated_harbor_is_the_shipped_fairway(tmp_path):
    shipped = load_scenario(ROOT / "scenarios" / "traffic" / "overtaking.toml")
    p = encounters.write(tmp_path, 1, seed=0)[0]
    sc = load_scenario(p)
    assert sc.harbor.boundary == shipped.harbor.boundary
    assert sc.harbor.obstacles == shipped.harbor.obstacles
    assert sc.harbor.obstacle_names == shipped.harbor.obstacle_names
    assert sc.start == shipped.start and sc.goal == shipped.goal


def test_encounters_tool_bad_input_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "encounters.py"), "generate", "--count", "0",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["encounters.py: count must be at least 1, got 0"]


def test_a_generated_encounter_docks_with_autoberth_dock_and_the_metrics_name_its_class(tmp_path):
    (path,) = encounters.write(tmp_path / "enc", 1, seed=0)  # index 0: head-on
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "autoberth.cli", "dock", str(path), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert m["docked"] and not m["collision"]
    (target,) = m["traffic"]
    assert [e["class"] for e in target["encounters"]] == ["head-on"]
    assert m["traffic_margin_held"] and m["min_traffic_clearance_m"] >= 3.0
    events = (out / "events.csv").read_text(encoding="utf-8")
    assert "target gives way (head-on)" in events and "target: safe -> head-on" in events
