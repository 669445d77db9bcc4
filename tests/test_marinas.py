"""The generator of real marinas (autoberth.suite.marinas): determinism, validity, shapes, ranges."""
from __future__ import annotations

import math
import tomllib
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import Polygon as ShapelyPolygon

from autoberth import geometry
from autoberth.scenario import load_scenario, parse_scenario
from autoberth.suite import collect, marinas

SEEDS = range(50)


@pytest.fixture(scope="module")
def generated():
    return [marinas.marina(s) for s in SEEDS]


def test_same_seed_same_bytes():
    for s in (0, 7, 23):
        assert marinas.marina(s).text == marinas.marina(s).text
        assert marinas.generate(s) == marinas.marina(s).scenario
    assert marinas.marina(3).text != marinas.marina(9).text
    assert marinas.marina(4, "slips").text == marinas.marina(4, "slips").text


def test_every_file_loads_and_the_berth_keeps_its_clearance(generated):
    for m in generated:
        sc = parse_scenario(tomllib.loads(m.text), source=f"{m.name}.toml")
        assert sc == m.scenario
        v, harbor = sc.vessel, sc.harbor
        for pose in (sc.goal.pose, sc.start):
            hull = geometry.hull_polygon(pose, v.length, v.beam)
            assert geometry.boundary_clearance(hull, harbor.boundary) >= 0.0
            gaps = geometry.obstacle_clearances(hull, harbor)
            assert gaps.min() >= 0.8 - 2e-3 if m.kind != "undock" or pose == sc.start \
                else gaps.min() >= harbor.safety_margin
        if m.kind != "undock":  # starts in open water, 3 m from everything
            hull = geometry.hull_polygon(sc.start, v.length, v.beam)
            assert geometry.clearance(hull, harbor) >= marinas.START_CLEARANCE - 2e-3


def test_every_kind_and_both_ends_appear(generated):
    kinds = Counter(m.kind for m in generated)
    assert set(kinds) == set(marinas.KINDS)
    approaches = Counter(m.scenario.goal.approach for m in generated)
    assert approaches["bow"] and approaches["stern"] and approaches["auto"]
    berths = {m.facts["berth"] for m in generated}
    assert {"bow-in slip", "stern-in slip", "alongside", "alongside canal"} <= berths
    assert any(b.endswith("med") for b in berths)
    undock = [m.facts["undock_to"] for m in generated if m.kind == "undock"]
    assert set(undock) == {"berth", "open water"}


def _interior_angles(p: np.ndarray) -> np.ndarray:
    a, b = np.roll(p, 1, axis=0) - p, np.roll(p, -1, axis=0) - p
    cos = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_moored_boats_are_convex_hulls_with_a_pointed_bow(generated):
    count = Counter()
    for m in generated:
        h = m.scenario.harbor
        for name, poly in zip(h.obstacle_names, h.obstacles):
            if not name.startswith("boat-"):
                continue
            p = np.asarray(poly, float)
            count[len(p)] += 1
            assert 5 <= len(p) <= 7, name
            shape = ShapelyPolygon(p)
            assert shape.convex_hull.area == pytest.approx(shape.area, rel=1e-6), name
            angles = _interior_angles(p)
            assert sum(angles < 89.0) == 1, (m.name, name, angles)  # one pointed bow
            assert 59.0 <= angles.min() <= 86.0
            length = max(np.linalg.norm(p[i] - p[j]) for i in range(len(p)) for j in range(i))
            assert marinas.BOAT_LENGTH[0] - 0.01 <= length <= math.hypot(18.0, 3.5)
    assert set(count) == {5, 6, 7}


def _lateral(pose, d):
    return (pose[0] - d * math.sin(pose[2]), pose[1] + d * math.cos(pose[2]), pose[2])


def _along(pose, d):
    return (pose[0] + d * math.cos(pose[2]), pose[1] + d * math.sin(pose[2]), pose[2])


def _berth(m):
    sc = m.scenario
    return sc.start if m.kind == "undock" else sc.goal.pose


def _touches(m, pose) -> bool:
    sc = m.scenario
    hull = geometry.hull_polygon(pose, sc.vessel.length, sc.vessel.beam)
    return bool(geometry.obstacle_clearances(hull, sc.harbor).min() <= 0.0)


def test_slips_are_beam_plus_two_to_four_metres(generated):
    seen = 0
    for m in generated:
        if "slip_width" not in m.facts:
            continue
        beam, width = m.scenario.vessel.beam, m.facts["slip_width"]
        extra = marinas.MED_EXTRA if m.facts.get("berth", "").endswith("med") or \
            m.facts.get("start_berth", "").endswith("med") else marinas.SLIP_EXTRA
        assert beam + extra[0] <= width <= beam + extra[1]
        side = (width - beam) / 2  # the berth is centred in its slip: measured on the obstacles
        pose = _berth(m)
        for sign in (-1, 1):
            assert not _touches(m, _lateral(pose, sign * (side - 0.02))), m.name
            assert _touches(m, _lateral(pose, sign * (side + 0.05))), m.name
        seen += 1
    assert seen >= 15


def test_alongside_gaps_are_one_point_three_to_two_hull_lengths(generated):
    seen = 0
    for m in generated:
        if "gap_length" not in m.facts:
            continue
        length, gap = m.scenario.vessel.length, m.facts["gap_length"]
        assert 1.3 * length <= gap <= 2.0 * length
        pose, end = _berth(m), (gap - length) / 2
        for sign in (-1, 1):
            assert not _touches(m, _along(pose, sign * (end - 0.02))), m.name
        if m.kind != "canal":  # a moored boat at both ends (a canal's last gap may end at the wall)
            for sign in (-1, 1):
                assert _touches(m, _along(pose, sign * (end + 0.05))), m.name
        seen += 1
    assert seen >= 10


def test_fairway_canal_and_gate_widths_are_in_their_ranges(generated):
    L, B = 12.5, 3.9
    for m in generated:
        f = m.facts
        base = f.get("undock_from", f["kind"])
        if base == "med":
            assert 1.6 * L <= f["fairway_width"] <= 2.5 * L
        elif base in ("slips", "gate", "alongside"):
            assert 1.4 * L <= f["fairway_width"] <= 2.0 * L
        if base == "canal":
            assert 3 * B <= f["canal_width"] <= 4 * B
            assert 1 <= len(f["bends_deg"]) <= 2
            assert all(30.0 <= b <= 90.0 for b in f["bends_deg"])
        if base == "gate":
            assert 1.3 * L <= f["gate_width"] <= 1.6 * L
            h = m.scenario.harbor
            marks = [np.asarray(p) for n, p in zip(h.obstacle_names, h.obstacles) if n.startswith("mark-")]
            assert len(marks) == 2
            gap = ShapelyPolygon(marks[0]).distance(ShapelyPolygon(marks[1]))
            assert gap == pytest.approx(f["gate_width"], abs=0.01)


def test_written_folder_runs_as_a_suite(tmp_path):
    paths = marinas.write_marinas(tmp_path, range(6))
    assert [p.name for p in paths] == sorted(p.name for p in paths)
    scenarios, errors = collect([tmp_path])
    assert not errors and len(scenarios) == 6
    assert replace(load_scenario(paths[0]), source="") == replace(marinas.generate(0), source="")
    assert paths[2].read_bytes() == marinas.marina(2).text.encode()


def test_bad_arguments():
    with pytest.raises(ValueError, match="kind"):
        marinas.marina(1, "lagoon")
    with pytest.raises(ValueError, match="seed"):
        marinas.marina(-1)


def test_one_generated_marina_docks():
    import autoberth

    run = autoberth.dock(marinas.generate(3))  # alongside, between two boat outlines
    m = run.metrics()
    assert m["docked"] and not m["collision"]
    assert m["final_position_error_m"] <= marinas.TOLERANCE_M


def test_the_way_out_of_a_slip_is_clear(generated):
    """Straight out along its axis, a hull length and more, the hull touches nothing (a Med
    berth faces the clear fairway, not a side row's boats)."""
    seen = 0
    for m in generated:
        if "slip_width" not in m.facts:
            continue
        sc = m.scenario
        pose = _berth(m)
        approach = sc.goal.approach if m.kind != "undock" else \
            ("bow" if m.facts["start_berth"].startswith("bow") else "stern")
        out = -1.0 if approach == "bow" else 1.0  # bow-in: leave astern
        for d in np.linspace(0.0, sc.vessel.length + 4.0, 12):
            assert not _touches(m, _along(pose, out * d)), (m.name, d)
        seen += 1
    assert seen >= 15
