"""Issue 23, item 1: the padding of a convex piece never reaches farther than the padding of the
whole obstacle (a seam is not a shore, and a sharp corner's mitre is cut by a bevel).

For random simple polygons, every point of every padded piece, as the MPC's slots hold it (the
hull terms' margin and the circles' padding) and as the planner pads an obstacle, lies within
``REACH`` x the padding of the obstacle itself. A rectangle's mitre corner is at 1.41 x.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from autoberth import geometry
from autoberth.control.problem import StaticSlots
from autoberth.ocp import HALFSPACE
from autoberth.planning import planner

REACH = 1.5


def _clip(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex polygon with a.x <= b."""
    out = []
    m = len(poly)
    for i in range(m):
        p, q = poly[i], poly[(i + 1) % m]
        fp, fq = a @ p - b, a @ q - b
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + fp / (fp - fq) * (q - p))
    return np.array(out).reshape(-1, 2)


def _region(a: np.ndarray, b: np.ndarray, centre: np.ndarray, size: float) -> np.ndarray:
    """The vertices of {x: a x <= b} (bounded), by clipping a large box."""
    s = size
    poly = centre + np.array([[-s, -s], [s, -s], [s, s], [-s, s]], float)
    for ai, bi in zip(a, b):
        poly = _clip(poly, ai, bi)
    return poly


def _farthest(obstacle: ShapelyPolygon, pts: np.ndarray) -> float:
    return max(obstacle.distance(Point(*p)) for p in pts)


@st.composite
def simple_polygons(draw):
    """Star-shaped polygons (simple by construction) of 3-9 vertices, sharp corners included."""
    n = draw(st.integers(3, 9))
    gaps = draw(st.lists(st.floats(0.15, 1.0), min_size=n, max_size=n))
    turn = draw(st.floats(0, 2 * math.pi))
    angles = turn + 2 * math.pi * np.cumsum(gaps) / sum(gaps)
    radii = draw(st.lists(st.floats(1.0, 20.0), min_size=n, max_size=n))
    v = np.stack([np.cos(angles) * radii, np.sin(angles) * radii], axis=1)
    v = np.round(v, 3)
    assume(geometry.check_simple_polygon(v) is None)
    return v


@settings(max_examples=300, deadline=None)
@given(simple_polygons(), st.floats(0.2, 3.5), st.floats(0.1, 1.0))
def test_no_padded_piece_reaches_beyond_the_obstacles_padding(v, pad, margin):
    obstacle = ShapelyPolygon(v)
    pieces = geometry.convex_decomposition(v)
    margin = min(margin, pad)
    slots = StaticSlots(pieces, [pad] * len(pieces), [margin] * len(pieces), (6.25, 1.95))
    size = 10 * (float(np.max(np.abs(v))) + pad + 1)
    worst_hull = worst_circle = 0.0
    for k, piece in enumerate(pieces):
        rows = slots.rows[k]
        a, b = rows[:, HALFSPACE["normal"]], rows[:, HALFSPACE.offset("offset")]
        live = np.linalg.norm(a, axis=1) > 0  # neutral rows (normal 0) bound nothing
        c = np.mean(piece, axis=0)
        grown = _region(a[live], b[live], c, size)  # the hull terms' polygon (margin)
        circles = _region(a[live], b[live] + (pad - margin), c, size)  # the circles' polygon
        worst_hull = max(worst_hull, _farthest(obstacle, grown) / margin)
        worst_circle = max(worst_circle, _farthest(obstacle, circles) / pad)
    assert worst_hull <= REACH + 1e-9, f"hull margin {margin:.3f}: a piece reaches {worst_hull:.2f} x"
    assert worst_circle <= REACH + 1e-9, f"circle padding {pad:.3f}: a piece reaches {worst_circle:.2f} x"


@settings(max_examples=200, deadline=None)
@given(simple_polygons(), st.floats(0.2, 4.0))
def test_the_planners_padded_obstacle_stays_within_reach(v, pad):
    grown = planner._pad(geometry.orient_ccw(v), pad)
    assert _farthest(ShapelyPolygon(v), grown) / pad <= REACH + 1e-9
    # and it still holds the whole true padding (it stays conservative)
    assert ShapelyPolygon(grown).buffer(1e-6).covers(ShapelyPolygon(v).buffer(pad, quad_segs=16))


def test_a_boat_outline_pads_without_a_spike():
    """The issue's triangle: (106.8, 43.2), (109, 45.1), (106.8, 47) padded by 2.5 m reached
    y = 52.46 with edge offsets; a whole boat's padding reaches 47 + 2.5 at most there."""
    boat = np.array([[95.0, 43.2], [106.8, 43.2], [109.0, 45.1], [106.8, 47.0], [95.0, 47.0]])
    pieces = geometry.convex_decomposition(boat)
    assert len(pieces) == 2
    slots = StaticSlots(pieces, [2.5] * 2, [0.65] * 2, (6.25, 1.95))
    for k, piece in enumerate(pieces):
        rows = slots.rows[k]
        a, b = rows[:, HALFSPACE["normal"]], rows[:, HALFSPACE.offset("offset")]
        live = np.linalg.norm(a, axis=1) > 0
        circles = _region(a[live], b[live] + (2.5 - 0.65), np.mean(piece, axis=0), 1e3)
        assert _farthest(ShapelyPolygon(boat), circles) <= REACH * 2.5
        assert circles[:, 1].max() <= 47.0 + REACH * 2.5
