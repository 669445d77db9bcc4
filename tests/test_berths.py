"""The berth generator (autoberth.suite.berths): generated berths, seeded random starts, a docked variant."""
from __future__ import annotations

import csv
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import autoberth
from autoberth import geometry
from autoberth.scenario import Goal, Harbor, Scenario, Vessel
from autoberth.suite import berths

L, B = 12.5, 3.9
OFF = 1.0 + B / 2  # hull centre to face: 1 m off it, plus half the beam


def _scenario(pier, boundary=((0, 0), (100, 0), (100, 70), (0, 70))) -> Scenario:
    return Scenario(
        name="one-pier", vessel=Vessel(),
        harbor=Harbor(boundary=tuple(map(tuple, boundary)), obstacles=(tuple(map(tuple, pier)),)),
        start=(10.0, 10.0, 0.0), goal=Goal(pose=(10.0, 20.0, 0.0), time_limit=300.0))


def _key(pose) -> tuple[float, float, int]:
    """(x, y, heading in whole degrees 0..359) of a pose whose heading is in radians."""
    return (round(pose[0], 6), round(pose[1], 6), round(math.degrees(pose[2])) % 360)


def _expect(x, y, deg) -> tuple[float, float, int]:
    return (round(x, 6), round(y, 6), deg % 360)


# A 30 x 13 m pier: all four faces are at least a hull (12.5 m) long.
PIER = ((35, 25), (65, 25), (65, 38), (35, 38))


def test_every_face_a_hull_long_gives_two_berths_one_metre_off():
    sc = _scenario(PIER)
    got = berths.pier_berths(sc)
    expected = {
        (50.0, 25 - OFF, 0), (50.0, 25 - OFF, 180),    # south face
        (50.0, 38 + OFF, 0), (50.0, 38 + OFF, 180),    # north face
        (65 + OFF, 31.5, 90), (65 + OFF, 31.5, 270),   # east face
        (35 - OFF, 31.5, 90), (35 - OFF, 31.5, 270),   # west face
    }
    assert {_key(b.pose) for b in got} == {_expect(*p) for p in expected}
    assert len(got) == 8
    assert len({b.label for b in got}) == 8
    for b in got:
        assert b.obstacle == 0
        hull = geometry.hull_polygon(b.pose, L, B)
        # 1 m off the face, hull side to face, and lying along it
        assert geometry.obstacle_clearances(hull, sc.harbor)[0] == pytest.approx(1.0, abs=1e-9)
        # a valid goal: the scenario with this berth as its goal builds (margin, boundary)
        replace(sc, goal=replace(sc.goal, pose=b.pose))


def test_short_faces_and_berths_outside_the_water_are_left_out():
    # 30 x 8 m: the 8 m ends are shorter than the hull; the north face is 2 m from the boundary,
    # so a berth there would put the hull on land.
    pier = ((35, 25), (65, 25), (65, 33), (35, 33))
    sc = _scenario(pier, boundary=((0, 0), (100, 0), (100, 35), (0, 35)))
    got = berths.pier_berths(sc)
    assert {_key(b.pose) for b in got} == {_expect(50.0, 25 - OFF, 0), _expect(50.0, 25 - OFF, 180)}
    # min_face lowers the threshold: the ends come in (both headings each)
    with_ends = berths.pier_berths(_scenario(pier), min_face=8.0)
    assert len(with_ends) == 8
    # offset moves the berth off the face
    far = berths.pier_berths(_scenario(pier), offset=2.0)
    assert {round(b.pose[1], 6) for b in far} == {round(25 - 2.0 - B / 2, 6), round(33 + 2.0 + B / 2, 6)}


def test_a_pier_across_the_shore_gets_its_berth_on_the_wet_part_of_the_face():
    # 40 m of pier drawn from y = 30 to y = 80, the shore at y = 70: 40 m of it in the water.
    pier = ((45, 30), (49, 30), (49, 80), (45, 80))
    got = berths.pier_berths(_scenario(pier))
    assert {_key(b.pose) for b in got} == {
        _expect(49 + OFF, 50.0, 90), _expect(49 + OFF, 50.0, 270),
        _expect(45 - OFF, 50.0, 90), _expect(45 - OFF, 50.0, 270)}
    # with only 12 m in the water the face is too short for the hull
    assert berths.pier_berths(_scenario(((45, 58), (49, 58), (49, 80), (45, 80)))) == []


def test_random_starts_are_seeded_and_valid():
    sc = _scenario(PIER)
    a = berths.random_starts(sc, 6, seed=7)
    assert a == berths.random_starts(sc, 6, seed=7)
    assert a != berths.random_starts(sc, 6, seed=8)
    assert len(a) == 6
    for pose in a:
        assert -math.pi <= pose[2] <= math.pi
        built = replace(sc, start=pose)  # a valid scenario start (hull in the water, margin kept)
        assert np.allclose(built.start, pose)
        hull = geometry.hull_polygon(pose, L, B)
        assert geometry.clearance(hull, sc.harbor) >= 3.0 - 1e-9  # the default clearance
    with pytest.raises(ValueError):
        berths.random_starts(sc, 3, seed=0, clearance=500.0, tries=50)


def test_variants_are_every_berth_times_every_start_and_reproducible():
    sc = _scenario(PIER)
    vs = list(berths.variants(sc, starts=2, seed=3))
    assert len(vs) == 16
    assert [v.name for v in vs] == [v.name for v in berths.variants(sc, starts=2, seed=3)]
    assert [v.start for v in vs] == [v.start for v in berths.variants(sc, starts=2, seed=3)]
    labels = [b.label for b in berths.pier_berths(sc)]
    assert [v.name for v in vs] == [f"one-pier-{lab}-s{k}" for lab in labels for k in range(2)]
    for v in vs:
        assert v.goal.time_limit >= 600.0
        assert v.traffic == () and v.events == ()


def test_a_generated_variant_docks():
    sc = _scenario(PIER)
    sc = replace(sc, goal=replace(sc.goal, position_tolerance=0.10, heading_tolerance=math.radians(1.0)))
    # the south face, heading east, from the first seeded start
    v = next(v for v in berths.variants(sc, starts=1, seed=0) if v.name.endswith("h000-s0")
             and v.goal.pose[1] < 25)
    m = autoberth.dock(v).metrics()
    assert m["time_to_dock_s"] > 10.0
    assert m["docked"] and not m["collision"], (m["reason"], m["events"])
    assert m["final_position_error_m"] <= 0.10
    assert m["final_heading_error_deg"] <= 1.0
    assert m["min_margin_clearance_m"] >= 0.0
    assert m["top_speed_mps"] <= v.harbor.speed_limit + 1e-9


def test_the_sweep_tool_writes_one_row_per_run_and_a_summary(tmp_path):
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "sweep.csv"
    proc = subprocess.run(
        [sys.executable, str(root / "tools" / "berth_sweep.py"), str(root / "scenarios" / "small.toml"),
         "--starts", "1", "--seed", "0", "--limit", "1", "--out", str(out)],
        capture_output=True, text=True, timeout=120, cwd=root)
    assert proc.returncode in (0, 1), proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith("summary: small: 1 runs, ")
    assert any(line.startswith("[1/1] small-") for line in lines)
    with out.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1 and rows[0]["name"].startswith("small-")
