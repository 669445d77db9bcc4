"""Arbitrary simple polygons: convex pieces of 3 or 4 vertices, a non-convex boundary as its hull
minus notches, and the planner and the MPC seeing both."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely import union_all
from shapely.geometry import LineString, Point, Polygon

from autoberth import geometry as g
from autoberth.planning.planner import padded_map, plan_path
from autoberth.scenario import Harbor, Vessel, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parent.parent
SHAPES = ROOT / "scenarios" / "shapes"

L = [(0, 0), (10, 0), (10, 2), (2, 2), (2, 10), (0, 10)]
T = [(0, 8), (0, 10), (10, 10), (10, 8), (6, 8), (6, 0), (4, 0), (4, 8)]
COMB = [(0, 0), (40, 0), (40, 4), (27, 4), (27, 20), (25, 20), (25, 4), (17, 4), (17, 20), (15, 20),
        (15, 4), (7, 4), (7, 20), (5, 20), (5, 4), (0, 4)]
STAR = [((10 if k % 2 == 0 else 4) * math.cos(a), (10 if k % 2 == 0 else 4) * math.sin(a))
        for k, a in enumerate(np.linspace(0, 2 * math.pi, 11)[:-1])]
SLANTED = [(0, 0), (10, 3), (9, 6), (3, 4), (1, 12), (-2, 11)]
OCTAGON = [(10 * math.cos(a), 10 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 9)[:-1]]
SPIRAL = [(0, 0), (30, 0), (30, 30), (6, 30), (6, 12), (18, 12), (18, 18), (12, 18), (12, 24),
          (24, 24), (24, 6), (0, 6)]
BAY = [(0, 0), (130, 0), (130, 50), (90, 50), (90, 100), (50, 100), (45, 70), (30, 56), (0, 50)]
SHAPES_BY_NAME = {"L": L, "T": T, "comb": COMB, "star": STAR, "slanted": SLANTED,
                  "octagon": OCTAGON, "spiral": SPIRAL, "bay": BAY}


def assert_exact_pieces(polygon, pieces):
    """Strictly convex, CCW, 3 or 4 vertices, disjoint interiors, union the polygon."""
    for p in pieces:
        assert len(p) in (3, 4) and g.is_convex(p) and g.signed_area(p) > 0
    original = Polygon(polygon)
    union = union_all([Polygon(p) for p in pieces])
    assert sum(Polygon(p).area for p in pieces) == pytest.approx(original.area, rel=1e-9)
    assert union.symmetric_difference(original).area <= 1e-9 * original.area


@pytest.mark.parametrize("name", SHAPES_BY_NAME)
def test_pieces_are_convex_quads_or_triangles_covering_the_polygon(name):
    poly = SHAPES_BY_NAME[name]
    assert_exact_pieces(poly, g.convex_decomposition(poly))
    assert_exact_pieces(poly, g.convex_decomposition(poly[::-1]))  # either orientation


@pytest.mark.parametrize(("name", "most"), [("L", 2), ("T", 2), ("comb", 4), ("octagon", 3),
                                            ("spiral", 5), ("star", 5)])
def test_piece_counts_are_small(name, most):
    assert len(g.convex_decomposition(SHAPES_BY_NAME[name])) <= most


def test_rectilinear_piers_are_cut_into_rectangles():
    # Cuts along edge extensions: right angles, so the padded pieces carry no mitre spikes.
    for poly in (L, T, COMB, SPIRAL):
        for piece in g.convex_decomposition(poly):
            assert len(piece) == 4
            assert g._smallest_angle(piece) == pytest.approx(math.pi / 2)


def test_decomposition_is_deterministic():
    for poly in SHAPES_BY_NAME.values():
        first, second = g.convex_decomposition(poly), g.convex_decomposition(list(poly))
        assert len(first) == len(second)
        assert all(np.array_equal(a, b) for a, b in zip(first, second))


def test_a_convex_quad_or_triangle_is_itself():
    quad = [(40, 30), (48, 30), (48, 59), (40, 59)]
    (piece,) = g.convex_decomposition(quad)
    np.testing.assert_array_equal(piece, g.orient_ccw(quad))
    (piece,) = g.convex_decomposition([(40, 30), (44, 30), (48, 30), (48, 59)])  # straight corner
    assert len(piece) == 3


def test_decomposition_rejects_what_is_not_a_simple_polygon():
    with pytest.raises(ValueError, match=r"^convex_decomposition: edges 1 and 3 cross"):
        g.convex_decomposition([(0, 0), (4, 0), (0, 4), (4, 4)])


def test_a_convex_boundary_has_no_notches():
    box = ((0, 0), (90, 0), (90, 60), (0, 60))
    hull, notches = g.boundary_notches(box)
    np.testing.assert_array_equal(hull, np.array(box, float))
    assert notches == ()


def test_non_convex_boundary_is_its_hull_minus_the_notches():
    hull, notches = g.boundary_notches(BAY)
    assert g.is_convex(hull) and len(notches) == 2
    water = Polygon(hull).difference(union_all([Polygon(n) for n in notches]))
    assert water.symmetric_difference(Polygon(BAY)).area == 0.0  # made of the boundary's vertices
    for n in notches:
        assert Polygon(n).intersection(Polygon(BAY)).area == 0.0


def test_harbor_pieces_map_back_to_their_obstacles():
    h = Harbor(boundary=tuple(BAY), obstacles=(tuple(L), ((100, 10), (110, 10), (105, 20))))
    pieces = h.pieces
    assert pieces is g.convex_pieces(h)  # cached per shape
    assert [o for o in pieces.owner] == [("obstacle", 0)] * 2 + [("obstacle", 1)] + \
        [("notch", k) for k, n in enumerate(pieces.notches) for _ in g.convex_decomposition(n)]
    assert len(pieces.of_obstacle(0)) == 2
    assert_exact_pieces(L, pieces.of_obstacle(0))
    assert h.obstacles[0] == tuple(map(tuple, g.orient_ccw(L)))  # the original shape is kept


# ---------------------------------------------------------------------------------------------
# Loading, clearance and the planner

DOC = {
    "name": "shapes",
    "harbor": {"boundary": [[0, 0], [120, 0], [120, 80], [0, 80]],
               "obstacles": [[[40, 20], [100, 20], [100, 60], [94, 60], [94, 26], [40, 26]]]},
    "start": {"pose": [12.0, 40.0, 0.0]},
    "goal": {"pose": [80.0, 28.95, 0.0]},
}


def test_loader_accepts_non_convex_obstacles_and_boundaries():
    sc = parse_scenario(DOC)
    assert len(sc.harbor.obstacles[0]) == 6 and len(sc.harbor.pieces.pieces) == 2
    bay = {**DOC, "harbor": {"boundary": [list(p) for p in BAY], "obstacles": []},
           "start": {"pose": [110.0, 15.0, 90.0]}, "goal": {"pose": [87.05, 80.0, 90.0]}}
    sc = parse_scenario(bay)
    assert len(sc.harbor.pieces.notches) == 2


def test_pose_checks_use_the_real_shapes():
    # In the L's corner, clear of both arms (the hull of the L would swallow it).
    assert parse_scenario(DOC).goal.pose[1] == 28.95
    with pytest.raises(ValueError, match=r"goal.pose: hull overlaps obstacle 0 by"):
        parse_scenario({**DOC, "goal": {"pose": [95.0, 40.0, 90.0]}})


def test_boundary_clearance_across_a_spit_of_land():
    # A boundary with a thin spit of land (x 49..51, y 20..60): a hull lying across it has every
    # corner in the water, yet sticks out of the boundary by half the spit's width and more.
    spit = [(0, 0), (100, 0), (100, 60), (51, 60), (51, 20), (49, 20), (49, 60), (0, 60)]
    hull = g.hull_polygon((50.0, 40.0, 0.0), 12.5, 3.9)
    stick = -g.boundary_clearance(hull, spit)
    assert stick == pytest.approx(1.0, abs=1e-5)
    inside = g.hull_polygon((20.0, 30.0, 0.0), 12.5, 3.9)
    assert g.boundary_clearance(inside, spit) == pytest.approx(20.0 - 6.25)
    with pytest.raises(ValueError, match=r"start.pose: hull sticks 1.00 m out of the harbor boundary"):
        parse_scenario({**DOC, "harbor": {"boundary": [list(p) for p in spit]},
                        "start": {"pose": [50.0, 40.0, 0.0]}, "goal": {"pose": [20.0, 30.0, 0.0]}})


def test_a_path_never_enters_a_notch_of_an_l_shaped_boundary():
    # Water shaped like an L: west arm x 0..40 up to y = 100, south arm y 0..40 out to x = 140.
    ell = Harbor(boundary=((0, 0), (140, 0), (140, 40), (40, 40), (40, 100), (0, 100)), obstacles=())
    pmap = padded_map(ell, Vessel())
    ((_, k),) = [o for o in ell.pieces.owner]  # the one notch, as one piece
    assert pmap.obstacle_names == ("boundary notch 0",)
    path = plan_path(pmap, (20.0, 90.0), (130.0, 20.0))
    notch = Polygon(ell.pieces.notches[0])
    assert not LineString(path).intersects(notch.buffer(pmap.padding - 1e-3))
    assert len(path) == 3  # round the inner corner


def test_a_path_goes_into_the_corner_of_an_l_pier():
    sc = parse_scenario(DOC)
    pmap = padded_map(sc.harbor, sc.vessel)
    path = plan_path(pmap, sc.start[:2], sc.goal.pose[:2])
    line = LineString(path[:-1])  # the last metre is the MPC's, inside the padding
    assert not line.intersects(Polygon(sc.harbor.obstacles[0]).buffer(pmap.padding - 1e-3))
    assert path[-2][0] == pytest.approx(80.0) and path[-2][1] < 30.0  # in the L's corner


# ---------------------------------------------------------------------------------------------
# The MPC's map and a closed loop


def test_mpc_slots_take_the_pieces():
    from autoberth.control.problem import build_map

    sc = load_scenario(SHAPES / "finger-piers.toml")
    m = build_map(sc.harbor, sc)
    assert len(m.obstacles) == len(sc.harbor.pieces.pieces) == 5
    assert all(len(p) in (3, 4) and g.is_convex(p) for p in m.obstacles)
    bay = load_scenario(SHAPES / "bay.toml")
    m = build_map(bay.harbor, bay)
    assert len(m.obstacles) == 1 + sum(len(g.convex_decomposition(n)) for n in bay.harbor.pieces.notches)
    np.testing.assert_allclose(m.planner_map.boundary,
                               g.pad_convex(bay.harbor.pieces.hull, -m.planner_map.padding))


def test_l_pier_docks():
    from autoberth.api import simulate

    run = simulate(load_scenario(SHAPES / "l-pier.toml"))
    assert run.docked and run.reason == "docked"
    clear = [g.clearance(g.hull_polygon(e, 12.5, 3.9), run.scenario.harbor) for e in run.eta[::4]]
    assert min(clear) > 0


def comb(fingers: int, x0: float = 10.0, y0: float = 40.0) -> list[tuple[float, float]]:
    """A shore-attached comb: a base along y0 + 60 .. y0 + 70, fingers 4 m wide, 14 m slips."""
    pts = [(x0, y0)]
    for k in range(fingers):
        left = x0 + 18 * k
        pts += [(left, y0), (left + 4, y0), (left + 4, y0 + 60)] if k == 0 else \
            [(left, y0 + 60), (left, y0), (left + 4, y0), (left + 4, y0 + 60)]
    pts = pts[1:] + [(x0 + 18 * (fingers - 1) + 4, y0 + 70), (x0, y0 + 70)]
    return pts


def test_many_pieces_share_the_nearest_first_slots():
    from autoberth.control.mpc import MpcConfig
    from autoberth.control.problem import build_map

    fingers = comb(20)
    assert len(g.convex_decomposition(fingers)) == 21
    doc = {"name": "comb", "harbor": {"boundary": [[0, 0], [380, 0], [380, 105], [0, 105]],
                                      "obstacles": [[list(p) for p in fingers]]},
           "start": {"pose": [20.0, 15.0, 0.0]}, "goal": {"pose": [300.0, 15.0, 0.0]}}
    sc = parse_scenario(doc)
    m = build_map(sc.harbor, sc)
    n = MpcConfig().sizes.n_static
    assert len(m.obstacles) == 21 > n
    q = np.array([100.0, 20.0])
    order = np.argsort(m.static.distance_bound(q))
    assert m.static.slots(order, n).shape[0] == n
    within = {i for i, p in enumerate(m.obstacles) if Polygon(p).distance(Point(q)) < 40.0}
    assert 4 <= len(within) <= n and within <= set(order[:n].tolist())  # the nearest get slots
