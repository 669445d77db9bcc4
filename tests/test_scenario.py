"""Scenario files: the shipped ones load and make sense, bad ones get one clear line."""
import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from autoberth import geometry as g
from autoberth.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
BAD = ROOT / "tests" / "data" / "bad"

GOOD = """\
name = "t"

[harbor]
boundary = [[0, 0], [90, 0], [90, 60], [0, 60]]
obstacles = [
  [[40, 30], [48, 30], [48, 59], [40, 59]],
]

[start]
pose = [12.0, 15.0, 0.0]

[goal]
pose = [50.95, 45.0, 90.0]
"""


def write(tmp_path, text, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(path) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    # No chained traceback material: nothing attached, or explicitly suppressed.
    e = info.value
    assert e.__cause__ is None and (e.__context__ is None or e.__suppress_context__)
    return message


# --- shipped scenarios ---------------------------------------------------------------------------


def test_the_five_scenarios_ship():
    names = {p.stem for p in SCENARIOS}
    assert {"krossholmen", "narrow-passage", "sharp-turn", "reverse-berth", "small"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_is_valid(path):
    s = load_scenario(path)
    assert isinstance(s, Scenario)
    assert s.name and s.description and s.source == str(path)
    h, v = s.harbor, s.vessel
    assert g.is_convex(h.boundary) and g.signed_area(h.boundary) > 0
    assert len(h.obstacle_names) == len(h.obstacles)
    for o in h.obstacles:
        assert len(o) in (3, 4) and g.is_convex(o) and g.signed_area(o) > 0
    for pose in (s.start, s.goal.pose):
        hull = g.hull_polygon(pose, v.length, v.beam)
        assert g.clearance(hull, h) >= h.safety_margin
    minx, miny, maxx, maxy = Polygon(h.boundary).bounds
    assert 80 <= max(maxx - minx, maxy - miny) <= 250


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_berth_is_alongside_and_reachable(path):
    s = load_scenario(path)
    h, v = s.harbor, s.vessel
    goal_hull = g.hull_polygon(s.goal.pose, v.length, v.beam)
    gaps = g.obstacle_clearances(goal_hull, h)
    assert 0.8 <= gaps.min() <= 1.2, "the berth hull lies 0.8-1.2 m off a pier face"

    # The planner's map: obstacles padded by R + margin, the boundary shrunk by the same.
    pad = g.hull_radius(v.length, v.beam) + h.safety_margin
    free = Polygon(g.pad_convex(h.boundary, -pad)).difference(
        unary_union([Polygon(g.pad_convex(o, pad)) for o in h.obstacles])
    )
    start = Point(s.start[:2])
    parts = [free] if free.geom_type == "Polygon" else list(free.geoms)
    part = next(p for p in parts if p.contains(start))
    assert part.exterior.distance(start) > 1.0 or part.contains(start.buffer(1.0))
    # The goal itself sits inside the pier's padding (the MPC does the last metre), but a point
    # 1.5 m out from the pier is in the same free region as the start.
    x, y, psi = s.goal.pose
    side = np.array([-math.sin(psi), math.cos(psi)])
    approach = [Point(np.array([x, y]) + k * 1.5 * side) for k in (1, -1)]
    assert any(part.contains(p) for p in approach)


def test_small_is_small():
    s = load_scenario(ROOT / "scenarios" / "small.toml")
    assert s.goal.time_limit == 200.0
    assert 1 <= len(s.harbor.obstacles) <= 2
    assert 40 <= math.dist(s.start[:2], s.goal.pose[:2]) <= 70


def test_krossholmen_is_the_default_sized_harbor():
    s = load_scenario(ROOT / "scenarios" / "krossholmen.toml")
    assert 6 <= len(s.harbor.obstacles) <= 10
    assert any(len(o) == 3 for o in s.harbor.obstacles)
    assert "east-pier" in s.harbor.obstacle_names


def test_reverse_berth_has_room_to_turn():
    s = load_scenario(ROOT / "scenarios" / "reverse-berth.toml")
    x, y, psi = s.goal.pose
    bow = np.array([math.cos(psi), math.sin(psi)])
    # Open water ahead of the bow, past the slip mouth: 30 m clear in every direction.
    ahead = Point(np.array([x, y]) + 60 * bow)
    harbor = Polygon(s.harbor.boundary)
    shapes = [Polygon(o) for o in s.harbor.obstacles] + [harbor.exterior]
    assert harbor.contains(ahead) and min(sh.distance(ahead) for sh in shapes) >= 15


# --- parsing ----------------------------------------------------------------------------------------


def test_good_document_parses_with_defaults(tmp_path):
    s = load_scenario(write(tmp_path, GOOD))
    assert s.name == "t" and s.description == ""
    assert s.start == (12.0, 15.0, 0.0)
    assert s.goal.pose[2] == pytest.approx(math.pi / 2)
    assert s.goal.position_tolerance == 0.25
    assert s.goal.heading_tolerance == pytest.approx(math.radians(3))
    assert s.goal.time_limit == 600.0
    assert s.vessel.length == 12.5 and s.vessel.surge == (-1.0, 2.5)
    assert s.harbor.safety_margin == 0.5
    assert s.harbor.obstacle_names == (None,)
    assert s.traffic == () and s.environment is None


def test_orientation_and_closing_vertex_normalised(tmp_path):
    text = GOOD.replace(
        "[[40, 30], [48, 30], [48, 59], [40, 59]]", "[[40, 30], [40, 59], [48, 59], [48, 30], [40, 30]]"
    ).replace("[[0, 0], [90, 0], [90, 60], [0, 60]]", "[[0, 0], [0, 60], [90, 60], [90, 0]]")
    s = load_scenario(write(tmp_path, text))
    (obstacle,) = s.harbor.obstacles
    assert len(obstacle) == 4 and g.signed_area(obstacle) > 0
    assert g.signed_area(s.harbor.boundary) > 0


def test_named_obstacles_traffic_and_environment(tmp_path):
    text = GOOD.replace(
        "  [[40, 30], [48, 30], [48, 59], [40, 59]],",
        '  { name = "pier", vertices = [[40, 30], [48, 30], [48, 59], [40, 59]] },\n'
        "  [[70, 5], [80, 5], [76, 14]],",
    ) + (
        "\n[[traffic]]\ncenter = [10.0, 40.0]\nvelocity = [0.5, 0.0]\nsemi_axes = [8.0, 3.0]\n"
        "heading = 90.0\n\n[[traffic]]\ncenter = [80.0, 40.0]\nsemi_axes = [5.0, 2.0]\n"
        "\n[environment]\ncurrent = [0.2, -0.1]\nwind = [6.0, 225.0]\n"
    )
    s = load_scenario(write(tmp_path, text))
    assert s.harbor.obstacle_names == ("pier", None)
    t0, t1 = s.traffic
    assert t0.center == (10.0, 40.0) and t0.heading == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(t0.center_at(2.0), [11.0, 40.0])
    assert t1.velocity == (0.0, 0.0) and t1.heading == 0.0
    assert s.environment.current == (0.2, -0.1)
    assert s.environment.wind == pytest.approx((6.0, math.radians(225)))


def test_parse_scenario_uses_source_in_messages():
    with pytest.raises(ScenarioError, match=r"^<memory>: name: missing required key$"):
        parse_scenario({})
    with pytest.raises(ScenarioError, match=r"^here: start: missing required key$"):
        parse_scenario({"name": "x", "harbor": {"boundary": [[0, 0], [9, 0], [9, 9]]}}, "here")


# --- bad files: one line each -------------------------------------------------------------------


def test_missing_file():
    with pytest.raises(ScenarioError) as info:
        load_scenario("scenarios/nope.toml")
    assert str(info.value) == "scenarios/nope.toml: file not found"


@pytest.mark.parametrize(
    ("fixture", "expected"),
    [
        ("unknown-key.toml", "vesel: unknown key 'vesel' (did you mean 'vessel'?)"),
        ("syntax.toml", "invalid TOML: Unclosed array (at line 5, column 20)"),
        ("self-intersecting.toml", "harbor.obstacles[0]: edges 1 and 3 cross at (55.0, 45.0)"),
        ("start-overlap.toml",
         "start.pose: hull overlaps obstacle 0 ('pier') by 6.95 m (needs >= 0.50 m safety margin)"),
    ],
)
def test_bad_fixture_files(fixture, expected):
    path = BAD / fixture
    assert error_of(path) == f"{path}: {expected}"


P = "[[40, 30], [48, 30], [48, 59], [40, 59]]"


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        # unknown keys, at every level
        ('name = "t"', 'name = "t"\nnmae = "u"', "nmae: unknown key 'nmae' (did you mean 'name'?)"),
        ("[goal]", "[goal]\ntolerance = 1.0",
         "goal.tolerance: unknown key 'tolerance' (did you mean 'heading_tolerance'?)"),
        ("[start]", "[start]\nheading = 1.0", "start.heading: unknown key 'heading' (expected one of: pose)"),
        (P, f'{{ name = "p", vertices = {P}, colour = "red" }}',
         "harbor.obstacles[0].colour: unknown key 'colour' (expected one of: name, vertices)"),
        # missing required keys
        ('name = "t"\n', "", "name: missing required key"),
        ("boundary = [[0, 0], [90, 0], [90, 60], [0, 60]]", "", "harbor.boundary: missing required key"),
        ("pose = [50.95, 45.0, 90.0]", "time_limit = 100.0", "goal.pose: missing required key"),
        ("[start]\npose = [12.0, 15.0, 0.0]", "", "start: missing required key"),
        (P, '{ name = "p" }', "harbor.obstacles[0].vertices: missing required key"),
        # polygons
        (P, "[[40, 30], [48, 30], [48, 30], [40, 59]]",
         "harbor.obstacles[0]: vertex 2 repeats vertex 1 at (48, 30)"),
        (P, "[[40, 30], [48, 30], [40, 59], [48, 59]]",
         "harbor.obstacles[0]: edges 1 and 3 cross at (44.0, 44.5)"),
        (P, "[[40, 30], [48, 30]]", "harbor.obstacles[0]: needs at least 3 distinct vertices, got 2"),
        (P, "[[40, 30], [48, 30], [48]]", "harbor.obstacles[0][2]: expected 2 numbers, got 1"),
        # numbers
        ("pose = [12.0, 15.0, 0.0]", "pose = [nan, 15.0, 0.0]", "start.pose[0]: must be a finite number, got nan"),
        ("pose = [12.0, 15.0, 0.0]", "pose = [12.0, inf, 0.0]", "start.pose[1]: must be a finite number, got inf"),
        ("pose = [12.0, 15.0, 0.0]", "pose = [12.0, 15.0]", "start.pose: expected 3 numbers, got 2"),
        ("pose = [12.0, 15.0, 0.0]", 'pose = [12.0, "15", 0.0]', "start.pose[1]: expected a number, got a string"),
        ("pose = [12.0, 15.0, 0.0]", "pose = [12.0, true, 0.0]", "start.pose[1]: expected a number, got a boolean"),
        ("pose = [12.0, 15.0, 0.0]", "pose = 3", "start.pose: expected an array of 3 numbers, got a number"),
        ('name = "t"', "name = 3", "name: expected a string, got a number"),
        ('name = "t"', 'name = "  "', "name: must not be empty"),
        ("[goal]", "[goal]\ntime_limit = 0", "goal.time_limit: must be > 0, got 0"),
        ("[goal]", "[goal]\nposition_tolerance = -0.1", "goal.position_tolerance: must be > 0, got -0.1"),
        ("[goal]", "[goal]\nheading_tolerance = 0", "goal.heading_tolerance: must be > 0, got 0"),
        ("[harbor]", "[harbor]\nsafety_margin = -1", "harbor.safety_margin: must be >= 0, got -1"),
        ("[harbor]", "[vessel]\nlength = -12.5\n\n[harbor]", "vessel.length: must be > 0, got -12.5"),
        ("[harbor]", "[vessel]\nbeam = 0\n\n[harbor]", "vessel.beam: must be > 0, got 0"),
        ("[harbor]", "[vessel]\nsurge = [2.5, -1.0]\n\n[harbor]", "vessel.surge: min 2.5 must be below max -1"),
        ("[harbor]", "[vessel]\nsway = [0.5, 0.5]\n\n[harbor]", "vessel.sway: min 0.5 must be below max 0.5"),
        ("[harbor]", "[vessel]\nyaw_rate = 0.0\n\n[harbor]", "vessel.yaw_rate: must be > 0, got 0"),
        ("[harbor]", "[vessel]\ncruise_speed = 3.0\n\n[harbor]",
         "vessel.cruise_speed: 3 m/s exceeds the maximum surge 2.5 m/s"),
        ("[harbor]", "[vessel]\ncruise_speed = 0\n\n[harbor]", "vessel.cruise_speed: must be > 0, got 0"),
        ("[harbor]", "vessel = 3\n\n[harbor]", "vessel: expected a table, got a number"),
        # start and goal against the real hull
        ("pose = [12.0, 15.0, 0.0]", "pose = [44.0, 35.0, 0.0]",
         "start.pose: hull overlaps obstacle 0 by 6.95 m (needs >= 0.50 m safety margin)"),
        ("pose = [50.95, 45.0, 90.0]", "pose = [49.95, 45.0, 90.0]",
         "goal.pose: hull is 0.00 m from obstacle 0 (needs >= 0.50 m safety margin)"),
        ("pose = [50.95, 45.0, 90.0]", "pose = [50.25, 45.0, 90.0]",
         "goal.pose: hull is 0.30 m from obstacle 0 (needs >= 0.50 m safety margin)"),
        ("pose = [12.0, 15.0, 0.0]", "pose = [5.0, 15.0, 0.0]",
         "start.pose: hull sticks 1.25 m out of the harbor boundary"),
        # traffic and environment
        ("[start]", "[[traffic]]\ncenter = [1.0, 2.0]\nsemi_axes = [8.0, 0.0]\n\n[start]",
         "traffic[0].semi_axes: must be positive, got [8, 0]"),
        ("[start]", "[[traffic]]\nsemi_axes = [8.0, 3.0]\n\n[start]", "traffic[0].center: missing required key"),
        ("[start]", "[[traffic]]\ncentre = [1.0, 2.0]\n\n[start]",
         "traffic[0].centre: unknown key 'centre' (did you mean 'center'?)"),
        ("[start]", "[environment]\nwind = [-1.0, 90.0]\n\n[start]", "environment.wind: speed must be >= 0, got -1"),
        ("[start]", "[environment]\ncurrent = [0.1]\n\n[start]", "environment.current: expected 2 numbers, got 1"),
    ],
)
def test_bad_input_gets_one_clear_line(tmp_path, old, new, expected):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    assert error_of(path) == f"{path}: {expected}"


@pytest.mark.parametrize(
    ("old", "new", "pieces"),
    [
        (P, "[[40, 30], [48, 30], [48, 59], [40, 59], [38, 45]]", 2),  # 5 vertices, convex
        (P, '{ name = "east-pier", vertices = [[40, 30], [48, 30], [44, 40], [40, 59]] }', 2),
        (P, "[[40, 30], [44, 30], [48, 30], [48, 59]]", 1),  # a straight corner: a triangle
        ("[[0, 0], [90, 0], [90, 60], [0, 60]]", "[[0, 0], [90, 0], [45, 20], [90, 60], [0, 60]]",
         2),  # a non-convex boundary: the obstacle and the one notch
    ],
)
def test_any_simple_polygon_loads(tmp_path, old, new, pieces):
    """Once narrowed (convex, 3 or 4 vertices; a convex boundary): now convex pieces."""
    assert old in GOOD
    sc = load_scenario(write(tmp_path, GOOD.replace(old, new, 1)))
    assert len(sc.harbor.pieces.pieces) == pieces


def test_syntax_error_names_line_and_column(tmp_path):
    path = write(tmp_path, GOOD.replace("pose = [12.0, 15.0, 0.0]", "pose = [12.0, 15.0, 0.0"))
    message = error_of(path)
    assert message.startswith(f"{path}: invalid TOML: ") and "line " in message


def test_unreadable_inputs(tmp_path):
    assert error_of(tmp_path) == f"{tmp_path}: is a directory, not a scenario file"
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "\xe5"\n')
    assert error_of(path) == f"{path}: not UTF-8 text (byte 8)"
