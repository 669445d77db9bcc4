"""Planner: padded map, visibility-graph path, and the arc-length tracker."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from autoberth import geometry
from autoberth.planning.planner import PaddedMap, PathTracker, PlanningError, padded_map, plan_path
from autoberth.scenario import Harbor, Vessel

VESSEL = Vessel()  # 12.5 x 3.9 m, padding 2.853 + 0.5 = 3.353 m
PAD = geometry.hull_radius(VESSEL.length, VESSEL.beam) + 0.5


def rect(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def box_harbor(*obstacles, w=200.0, h=100.0, names=()):
    return Harbor(boundary=rect(0, 0, w, h), obstacles=tuple(obstacles), obstacle_names=names)


def enters_interior(a, b, poly: Polygon, tol=1e-6) -> bool:
    """Whether segment ab enters the interior of poly by more than tol."""
    if np.allclose(a, b):
        return False
    return LineString([a, b]).intersects(poly.buffer(-tol, join_style="mitre"))


def assert_clear_of_padding(path, pmap: PaddedMap, skip_first=False, skip_last=False):
    segments = list(zip(path[:-1], path[1:]))
    first = 1 if skip_first else 0
    last = len(segments) - 1 if skip_last else len(segments)
    for a, b in segments[first:last]:
        for i, o in enumerate(pmap.obstacles):
            assert not enters_interior(a, b, Polygon(o)), f"segment {a}->{b} enters obstacle {i}"
        assert Polygon(pmap.boundary).buffer(1e-6, join_style="mitre").covers(LineString([a, b]))


def path_length(path) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


# ---------------------------------------------------------------------------------------------
# padded_map


def test_padded_map_shapes():
    pier = rect(95, 20, 105, 80)
    pmap = padded_map(box_harbor(pier), VESSEL)
    assert pmap.padding == pytest.approx(PAD)
    np.testing.assert_allclose(pmap.boundary, geometry.pad_convex(rect(0, 0, 200, 100), -PAD))
    assert len(pmap.obstacles) == 1 and pmap.obstacles[0].shape == (4, 2)
    np.testing.assert_allclose(pmap.obstacles[0], geometry.pad_convex(pier, PAD))
    assert geometry.signed_area(pmap.obstacles[0]) > 0  # CCW
    assert pmap.free.geom_type == "Polygon" and pmap.free.is_valid
    assert len(pmap.free.interiors) == 1
    expected = Polygon(pmap.boundary).difference(Polygon(pmap.obstacles[0])).area
    assert pmap.free.area == pytest.approx(expected, rel=1e-4)


def test_padding_override_and_obstacle_orientation():
    cw_pier = tuple(reversed(rect(95, 20, 105, 80)))
    pmap = padded_map(box_harbor(cw_pier), VESSEL, padding=2.0)
    assert pmap.padding == 2.0
    assert geometry.signed_area(pmap.obstacles[0]) > 0
    np.testing.assert_allclose(
        np.sort(pmap.obstacles[0], axis=0), np.sort(np.array(rect(93, 18, 107, 82)), axis=0)
    )


def test_non_convex_obstacle_is_padded_whole():
    ell = ((50, 20), (70, 20), (70, 30), (60, 30), (60, 60), (50, 60))
    pmap = padded_map(box_harbor(ell, names=("L-pier",)), VESSEL)
    padded = Polygon(pmap.obstacles[0])
    assert padded.covers(Polygon(ell).buffer(PAD - 1e-6))
    assert padded.area == pytest.approx(Polygon(ell).buffer(PAD, join_style="mitre").area)
    assert len(pmap.obstacles) == 1 and pmap.obstacle_names == ("L-pier",)


def test_boundary_too_small_is_a_clear_error():
    with pytest.raises(PlanningError, match="too small for the padding"):
        padded_map(Harbor(boundary=rect(0, 0, 5, 5), obstacles=()), VESSEL)


# ---------------------------------------------------------------------------------------------
# plan_path


def test_empty_harbor_is_the_straight_segment():
    pmap = padded_map(box_harbor(), VESSEL)
    path = plan_path(pmap, (20.0, 50.0), (180.0, 30.0))
    np.testing.assert_array_equal(path, [[20.0, 50.0], [180.0, 30.0]])


def test_path_around_one_pier_stays_out_of_the_padding():
    pmap = padded_map(box_harbor(rect(95, 20, 105, 80)), VESSEL)
    start, goal = (20.0, 50.0), (180.0, 50.0)
    path = plan_path(pmap, start, goal)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    assert len(path) == 4  # around two padded corners of the pier
    assert_clear_of_padding(path, pmap)
    # It hugs the padded corners: length is that of the taut string around them.
    corners = geometry.pad_convex(rect(95, 20, 105, 80), PAD)
    bottom = corners[np.argsort(corners[:, 1])[:2]]
    bottom = bottom[np.argsort(bottom[:, 0])]
    taut = path_length(np.vstack([start, bottom, goal]))
    assert path_length(path) == pytest.approx(taut, abs=1e-2)


def test_overlapping_padded_piers_are_merged_and_planned_around():
    # 5 m of water between the piers, less than 2 x padding: the padded piers overlap.
    a, b = rect(95, 20, 105, 80), rect(110, 20, 120, 80)
    pmap = padded_map(box_harbor(a, b), VESSEL)
    pa, pb = (Polygon(o) for o in pmap.obstacles)
    assert pa.intersects(pb) and pa.intersection(pb).area > 1.0
    assert pmap.free.geom_type == "Polygon" and len(pmap.free.interiors) == 1
    path = plan_path(pmap, (20.0, 50.0), (180.0, 50.0))
    assert_clear_of_padding(path, pmap)
    assert not any(
        LineString(path).intersects(Polygon(o)) for o in (a, b)
    ), "the path goes between the piers"


def test_pier_whose_padding_overlaps_the_boundary():
    # The pier stands 2 m off the south boundary: its padding reaches past the padded boundary,
    # so the only way east is round its north end.
    pier = rect(95, 2, 105, 70)
    pmap = padded_map(box_harbor(pier), VESSEL)
    assert not Polygon(pmap.boundary).contains(Polygon(pmap.obstacles[0]))
    assert pmap.free.geom_type == "Polygon" and len(pmap.free.interiors) == 0
    path = plan_path(pmap, (20.0, 20.0), (180.0, 20.0))
    assert_clear_of_padding(path, pmap)
    assert path[:, 1].max() >= 70 + PAD - 1e-3


def test_goal_beside_a_pier_inside_the_padding():
    pier = rect(95, 20, 105, 80)
    pmap = padded_map(box_harbor(pier), VESSEL)
    goal = (105 + 1.0 + VESSEL.beam / 2, 50.0)  # hull 1 m off the east face, lying alongside
    assert not pmap.free.contains(Point(goal))
    path = plan_path(pmap, (20.0, 50.0), goal)
    np.testing.assert_array_equal(path[-1], goal)
    snapped = path[-2]
    assert pmap.free.contains(Point(snapped))
    assert pmap.free.boundary.distance(Point(snapped)) > 0.05  # a little inside, not on the edge
    assert np.linalg.norm(snapped - goal) < 2 * PAD
    assert_clear_of_padding(path, pmap, skip_last=True)


def test_start_inside_the_padding_is_snapped_and_kept():
    pier = rect(95, 20, 105, 80)
    pmap = padded_map(box_harbor(pier), VESSEL)
    start = (95 - 1.0 - VESSEL.beam / 2, 50.0)  # leaving a berth on the west face
    path = plan_path(pmap, start, (180.0, 50.0))
    np.testing.assert_array_equal(path[0], start)
    assert pmap.free.contains(Point(path[1]))
    assert_clear_of_padding(path, pmap, skip_first=True)


def test_goal_enclosed_by_obstacles_is_a_clear_error():
    # Four piers round a basin; the gaps between them (4 m) are narrower than 2 x padding.
    ring = (
        rect(120, 30, 170, 36),  # 0 south
        rect(120, 74, 170, 80),  # 1 north
        rect(110, 30, 116, 80),  # 2 west
        rect(174, 40, 180, 70),  # 3 east
    )
    pmap = padded_map(box_harbor(*ring, names=(None, None, "west pier", None)), VESSEL)
    assert pmap.free.geom_type == "MultiPolygon"
    with pytest.raises(PlanningError) as info:
        plan_path(pmap, (20.0, 50.0), (145.0, 55.0))
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("no path from start (20.0, 50.0) to the berth (145.0, 55.0): ")
    assert "enclosed by obstacles 0, 1, 2 (west pier) and 3" in msg


def test_goal_deep_inside_padding_is_a_clear_error():
    pmap = padded_map(box_harbor(rect(95, 20, 105, 80)), VESSEL)
    with pytest.raises(PlanningError, match=r"the berth lies inside obstacle 0"):
        plan_path(pmap, (20.0, 50.0), (100.0, 50.0))
    # At the head of a slip too narrow for the padding: no free water within 2 x padding.
    pmap = padded_map(box_harbor(rect(80, 20, 100, 80), rect(104, 20, 124, 80)), VESSEL)
    with pytest.raises(
        PlanningError,
        match=r"the berth is enclosed by obstacles 0 and 1: the nearest free water reachable "
        r"from the start is 1\d\.\d m away, more than the 6\.7 m allowed",
    ):
        plan_path(pmap, (20.0, 50.0), (102.0, 70.0))


def test_goal_across_a_pier_from_the_nearest_free_water_is_an_error():
    # A slip too narrow for the padding: the nearest free water to a berth just inside the
    # west pier lies across that pier.
    west, east = rect(100, 20, 103, 80), rect(108.5, 20, 111.5, 80)
    pmap = padded_map(box_harbor(west, east), VESSEL)
    with pytest.raises(PlanningError, match=r"nearest free water to the berth lies across obstacle"):
        plan_path(pmap, (20.0, 50.0), (105.75, 50.0), max_snap=20.0)


def test_start_far_from_free_water_is_an_error():
    pmap = padded_map(box_harbor(rect(80, 20, 100, 80), rect(104, 20, 124, 80)), VESSEL)
    with pytest.raises(
        PlanningError, match=r"the start is 13\.\d m from free water \(in the padding of obstacles"
    ):
        plan_path(pmap, (102.0, 30.0), (180.0, 50.0))
    with pytest.raises(PlanningError, match=r"the start lies inside obstacle 1"):
        plan_path(pmap, (110.0, 30.0), (180.0, 50.0))


def test_replanning_prepares_the_environment_once(monkeypatch):
    import extremitypathfinder

    calls = []
    original = extremitypathfinder.PolygonEnvironment.prepare

    def counting(self):
        calls.append(1)
        return original(self)

    monkeypatch.setattr(extremitypathfinder.PolygonEnvironment, "prepare", counting)
    pmap = padded_map(box_harbor(rect(95, 20, 105, 80)), VESSEL)
    p1 = plan_path(pmap, (20.0, 50.0), (180.0, 50.0))
    p2 = plan_path(pmap, (30.0, 40.0), (180.0, 60.0))
    p3 = plan_path(pmap, (20.0, 50.0), (180.0, 50.0))
    assert len(calls) == 1
    np.testing.assert_array_equal(p1, p3)
    assert len(p2) >= 3


def test_start_equal_to_goal():
    pmap = padded_map(box_harbor(), VESSEL)
    path = plan_path(pmap, (50.0, 50.0), (50.0, 50.0))
    np.testing.assert_array_equal(path, [[50.0, 50.0], [50.0, 50.0]])


def test_ten_obstacle_harbor_plans_clear_of_padding():
    obstacles = (
        rect(50, 20, 60, 70), rect(120, 90, 170, 98), rect(80, 0, 86, 40), rect(90, 100, 96, 140),
        rect(140, 30, 150, 80), rect(155, 30, 163, 80), rect(20, 90, 40, 110),
        rect(100, 55, 110, 65), rect(190, 100, 215, 106), rect(175, 10, 181, 45),
    )
    harbor = Harbor(boundary=rect(0, 0, 220, 140), obstacles=obstacles)
    pmap = padded_map(harbor, VESSEL)
    path = plan_path(pmap, (15.0, 15.0), (185.0, 60.0))
    assert_clear_of_padding(path, pmap)
    assert np.allclose(path[0], (15.0, 15.0)) and np.allclose(path[-1], (185.0, 60.0))


# ---------------------------------------------------------------------------------------------
# Property: random layouts


@st.composite
def layouts(draw):
    n = draw(st.integers(0, 6))
    obstacles = []
    for _ in range(n):
        cx = draw(st.floats(10, 110))
        cy = draw(st.floats(10, 110))
        half_l = draw(st.floats(0.5, 25))
        half_w = draw(st.floats(0.5, 6))
        ang = draw(st.floats(0, math.pi))
        c, s = math.cos(ang), math.sin(ang)
        corners = [(-half_l, -half_w), (half_l, -half_w), (half_l, half_w), (-half_l, half_w)]
        obstacles.append(tuple((cx + c * x - s * y, cy + s * x + c * y) for x, y in corners))
    start = (draw(st.floats(4, 116)), draw(st.floats(4, 116)))
    goal = (draw(st.floats(4, 116)), draw(st.floats(4, 116)))
    return Harbor(boundary=rect(0, 0, 120, 120), obstacles=tuple(obstacles)), start, goal


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(layouts())
def test_random_layouts_inner_vertices_are_in_free_water(case):
    harbor, start, goal = case
    pmap = padded_map(harbor, VESSEL)
    assert pmap.free.is_valid
    try:
        path = plan_path(pmap, start, goal)
    except PlanningError as exc:
        assert str(exc).startswith("no path from start") and "\n" not in str(exc)
        return
    assert path.shape[1] == 2 and len(path) >= 2
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    if len(path) > 2 or not np.array_equal(path[0], path[-1]):
        assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) > 0)
    for p in path[1:-1]:
        assert pmap.free.distance(Point(p)) <= 1e-6
    grown = pmap.free.buffer(1e-6, join_style="mitre")
    inner = path[1:-1]
    if len(inner) >= 2:
        assert grown.covers(LineString(inner))
    # Only the snap segments may leave the free water, and they are short.
    for a, b in (path[:2], path[-2:]):
        assert np.linalg.norm(b - a) <= 2 * PAD + 1e-9 or grown.covers(LineString([a, b]))


# ---------------------------------------------------------------------------------------------
# PathTracker


U_PATH = np.array([[0.0, 0.0], [50.0, 0.0], [50.0, 10.0], [0.0, 10.0]])  # length 110


def test_tracker_basics():
    tr = PathTracker(U_PATH)
    assert tr.length == pytest.approx(110.0)
    np.testing.assert_allclose(tr.point_at(55.0), [50.0, 5.0])
    np.testing.assert_allclose(tr.point_at(-3.0), [0.0, 0.0])
    np.testing.assert_allclose(tr.point_at(500.0), [0.0, 10.0])
    np.testing.assert_allclose(tr.point_at(np.array([0.0, 110.0])), [[0, 0], [0, 10]])
    assert tr.heading_at(10.0) == pytest.approx(0.0)
    assert tr.heading_at(50.0) == pytest.approx(math.pi / 2)  # at a vertex: the leaving segment
    assert tr.heading_at(80.0) == pytest.approx(math.pi)
    assert tr.heading_at(1e3) == pytest.approx(math.pi)
    assert tr.project((10.0, 4.9)) == pytest.approx(10.0)  # no hint: the nearest pass


def test_tracker_drops_zero_length_segments():
    tr = PathTracker(np.array([[0, 0], [0, 0], [10, 0], [10, 0], [10, 5]], dtype=float))
    assert tr.length == pytest.approx(15.0)
    assert tr.heading_at(0.0) == pytest.approx(0.0)
    assert tr.heading_at(10.0) == pytest.approx(math.pi / 2)


def test_tracker_project_is_monotone_on_a_u_turn_with_hints():
    tr = PathTracker(U_PATH)
    s_true = np.arange(0.0, 110.0, 0.4)
    # A boat that swings wide on the way back: along y = 4.5 the first leg (4.5 m away) is
    # nearer than the return leg it is on (5.5 m away).
    boat = PathTracker(np.array([[0.0, 1.0], [48.0, 1.0], [48.0, 4.5], [0.0, 4.5]]))
    s, seen, unhinted = 0.0, [], []
    for b in np.linspace(0.0, boat.length, 400):
        pos = boat.point_at(b)
        s = tr.project(pos, s_hint=s)
        seen.append(s)
        unhinted.append(tr.project(pos))
    assert np.all(np.diff(seen) >= 0)
    assert seen[-1] == pytest.approx(110.0)
    assert np.any(np.diff(unhinted) < -5)  # without hints progress jumps back to the first leg
    assert unhinted[-1] == pytest.approx(0.0)
    # Noisy positions step back a little, but never to the other pass.
    rng = np.random.default_rng(3)
    s, seen = 0.0, []
    for st_ in s_true:
        s = tr.project(tr.point_at(st_) + rng.normal(scale=0.3, size=2), s_hint=s)
        seen.append(s)
    assert np.all(np.diff(seen) >= -2.0)
    np.testing.assert_allclose(seen, s_true, atol=1.5)
    # On the return leg, the first leg 4.9 m away is closer than the path the boat is on; the
    # hint keeps progress on the return leg.
    assert tr.project((10.0, 4.9), s_hint=98.0) == pytest.approx(100.0)
    assert tr.project((10.0, 4.9), s_hint=8.0) == pytest.approx(10.0)
    # The search is bounded: never more than `search` ahead or 2 m behind the hint.
    assert tr.project((0.0, 10.0), s_hint=5.0, search=30.0) <= 35.0
    assert tr.project((0.0, 0.0), s_hint=60.0) >= 58.0


def test_tracker_window_clamps_at_the_end_and_remaining_decreases():
    tr = PathTracker(U_PATH)
    w = tr.window(100.0, 6, 3.0)
    assert w.shape == (6, 2)
    np.testing.assert_allclose(w[0], [10.0, 10.0])
    np.testing.assert_allclose(w[1], [7.0, 10.0])
    np.testing.assert_allclose(w[3], [1.0, 10.0])
    np.testing.assert_allclose(w[-2:], [[0.0, 10.0], [0.0, 10.0]])  # 112, 115 clamp to the end
    s = np.linspace(-5, 120, 50)
    rem = np.array([tr.remaining(x) for x in s])
    assert np.all(np.diff(rem) <= 0)
    assert rem[0] == pytest.approx(110.0) and rem[-1] == 0.0


def test_tracker_on_a_planned_path():
    pmap = padded_map(box_harbor(rect(95, 20, 105, 80)), VESSEL)
    path = plan_path(pmap, (20.0, 50.0), (180.0, 50.0))
    tr = PathTracker(path)
    assert tr.length == pytest.approx(path_length(path))
    assert tr.project(path[-1], s_hint=tr.length - 5) == pytest.approx(tr.length)
    np.testing.assert_allclose(tr.point_at(tr.length), path[-1])


def test_tracker_rejects_bad_input():
    with pytest.raises(ValueError):
        PathTracker(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        PathTracker(np.array([[0.0, np.nan], [1.0, 1.0]]))


def test_a_ring_that_the_library_misreads_as_self_intersecting_still_plans():
    # Found by hypothesis: extremitypathfinder 2.7.2's own validation does not treat a ring's
    # last and first edges as neighbours, and rounding at their shared vertex reported this
    # valid free water as self-intersecting. The planner validates with shapely instead.
    harbor = Harbor(boundary=rect(0, 0, 120, 120), obstacles=(
        ((9.0, 9.0), (11.0, 9.0), (11.0, 11.0), (9.0, 11.0)),
        ((79.21087387907224, 42.06702170419642), (79.28161108073994, 43.064516690800474),
         (76.28912612092776, 43.27672829580358), (76.21838891926006, 42.279233309199526))))
    pmap = padded_map(harbor, VESSEL)
    path = plan_path(pmap, (4.0, 4.0), (100.0, 100.0))
    assert np.allclose(path[0], (4.0, 4.0)) and np.allclose(path[-1], (100.0, 100.0))
    assert_clear_of_padding(path, pmap, skip_first=True)
