"""Geometry: hull, polygons, padding, half-spaces, ellipses and clearance."""
import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from autoberth import geometry as g
from autoberth.scenario import Harbor

L, B = 12.5, 3.9
SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])

# shapely's first calls are slow; a deadline would only make these tests flaky.
geometry_settings = settings(deadline=None, max_examples=150)


@st.composite
def convex_polygons(draw, max_vertices=8):
    """Strictly convex polygons: points in angular order on a random rotated ellipse."""
    n = draw(st.integers(3, max_vertices))
    gaps = np.array(draw(st.lists(st.floats(0.3, 3.0), min_size=n, max_size=n)))
    angles = np.cumsum(gaps) / gaps.sum() * 2 * np.pi
    a = draw(st.floats(2.0, 60.0))
    b = draw(st.floats(2.0, 60.0))
    rot = draw(st.floats(-np.pi, np.pi))
    cx, cy = draw(st.floats(-100, 100)), draw(st.floats(-100, 100))
    local = np.stack([a * np.cos(angles), b * np.sin(angles)], axis=1)
    c, s = math.cos(rot), math.sin(rot)
    v = local @ np.array([[c, -s], [s, c]]).T + [cx, cy]
    assume(g.is_convex(v))
    if draw(st.booleans()):
        v = v[::-1]  # either orientation
    return v


poses = st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-2 * np.pi, 2 * np.pi))


# --- hull --------------------------------------------------------------------------------------


def test_hull_radius_default_boat():
    assert g.hull_radius(L, B) == pytest.approx(math.hypot(L / 6, B / 2))
    assert g.hull_radius(L, B) == pytest.approx(2.8536, abs=1e-4)


def test_reference_points_order_and_spacing():
    p = g.reference_points((1.0, 2.0, np.pi / 2), L)
    assert p.shape == (3, 2)
    np.testing.assert_allclose(p, [[1.0, 2.0 + L / 3], [1.0, 2.0], [1.0, 2.0 - L / 3]], atol=1e-12)


def test_hull_polygon_is_the_rotated_rectangle():
    hull = g.hull_polygon((5.0, -3.0, np.deg2rad(90)), L, B)
    assert hull.area == pytest.approx(L * B)
    minx, miny, maxx, maxy = hull.bounds
    assert (minx, maxx) == pytest.approx((5 - B / 2, 5 + B / 2))
    assert (miny, maxy) == pytest.approx((-3 - L / 2, -3 + L / 2))
    assert shapely.is_ccw(hull.exterior)


@geometry_settings
@given(poses, st.integers(0, 2**32 - 1))
def test_reference_circles_cover_the_hull(pose, seed):
    hull = g.hull_polygon(pose, L, B)
    refs = g.reference_points(pose, L)
    assert all(hull.covers(Point(p)) for p in refs)
    # Sample the rectangle in body coordinates (corners included: the worst case).
    rng = np.random.default_rng(seed)
    body = np.concatenate(
        [rng.uniform([-L / 2, -B / 2], [L / 2, B / 2], size=(200, 2)),
         [[L / 2, B / 2], [-L / 2, B / 2], [L / 2, -B / 2], [-L / 2, -B / 2], [L / 6, B / 2]]]
    )
    c, s = math.cos(pose[2]), math.sin(pose[2])
    pts = body @ np.array([[c, -s], [s, c]]).T + pose[:2]
    dist = np.linalg.norm(pts[:, None, :] - refs[None, :, :], axis=2).min(axis=1)
    assert dist.max() <= g.hull_radius(L, B) + 1e-9


# --- polygons ------------------------------------------------------------------------------------


def test_signed_area_and_orientation():
    assert g.signed_area(SQUARE) == pytest.approx(100.0)
    cw = SQUARE[::-1]
    assert g.signed_area(cw) == pytest.approx(-100.0)
    ccw = g.orient_ccw(cw)
    assert g.signed_area(ccw) == pytest.approx(100.0)
    np.testing.assert_array_equal(ccw[0], cw[0])
    np.testing.assert_array_equal(g.orient_ccw(SQUARE), SQUARE)


@pytest.mark.parametrize(
    ("vertices", "convex"),
    [
        (SQUARE, True),
        (SQUARE[::-1], True),
        ([[0, 0], [4, 0], [2, 3]], True),
        ([[0, 0], [5, 0], [10, 0], [10, 10], [0, 10]], False),  # collinear triple
        ([[0, 0], [10, 0], [5, 2], [10, 10], [0, 10]], False),  # reflex corner
        # A pentagram turns the same way at every corner but winds twice.
        ([[0, 10], [5.88, -8.09], [-9.51, 3.09], [9.51, 3.09], [-5.88, -8.09]], False),
        ([[0, 0], [1, 1]], False),
    ],
)
def test_is_convex(vertices, convex):
    assert g.is_convex(np.array(vertices, dtype=float)) is convex


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([[50, 20], [60, 20], [60, 20], [50, 70]], "vertex 2 repeats vertex 1 at (60, 20)"),
        ([[50, 20], [60, 20], [50, 70], [60, 70]], "edges 1 and 3 cross at (55.0, 45.0)"),
        ([[0, 0], [10, 0]], "needs at least 3 distinct vertices, got 2"),
        ([[0, 0], [10, 0], [10, 10], [0, 0], [0, 10]], "vertex 3 repeats vertex 0 at (0, 0)"),
        ([[0, 0], [10, 0], [10, 10], [5, 0]], "edges 0 and 2 cross at (5.0, 0.0)"),
        ([[0, 0], [10, 0], [20, 0]], "edges 0 and 2 overlap at (0, 0)"),
        ([[0, 0], [10, 0], [np.nan, 3]], "coordinates must be finite numbers"),
        ([1, 2, 3], "expected a list of [x, y] vertices"),
    ],
)
def test_check_simple_polygon_messages(vertices, message):
    assert g.check_simple_polygon(np.array(vertices, dtype=float)) == message


def test_check_simple_polygon_accepts_good_and_closing_vertex():
    assert g.check_simple_polygon(SQUARE) is None
    assert g.check_simple_polygon(SQUARE[::-1]) is None
    assert g.check_simple_polygon(np.vstack([SQUARE, SQUARE[:1]])) is None
    assert g.check_simple_polygon([[0, 0], [10, 0], [5, 2], [10, 10], [0, 10]]) is None


@geometry_settings
@given(convex_polygons())
def test_check_simple_polygon_agrees_with_shapely_on_convex(v):
    assert g.check_simple_polygon(v) is None
    assert Polygon(v).is_valid


# --- padding and half-spaces --------------------------------------------------------------------


def test_pad_convex_square():
    np.testing.assert_allclose(g.pad_convex(SQUARE, 1.0), [[-1, -1], [11, -1], [11, 11], [-1, 11]])
    np.testing.assert_allclose(g.pad_convex(SQUARE, -2.0), [[2, 2], [8, 2], [8, 8], [2, 8]])
    np.testing.assert_allclose(g.pad_convex(SQUARE[::-1], 0.0), g.orient_ccw(SQUARE[::-1]))


def test_pad_convex_collapse_and_nonconvex_raise():
    with pytest.raises(ValueError, match="collapses"):
        g.pad_convex(SQUARE, -5.0)
    with pytest.raises(ValueError, match="collapses"):
        g.pad_convex(SQUARE, -7.0)
    with pytest.raises(ValueError, match="convex"):
        g.pad_convex([[0, 0], [10, 0], [5, 2], [10, 10], [0, 10]], 1.0)


@geometry_settings
@given(convex_polygons(), st.floats(0.05, 10.0))
def test_pad_convex_grows_by_at_least_distance(v, d):
    padded = g.pad_convex(v, d)
    assert padded.shape == v.shape
    assert g.signed_area(padded) > 0 and g.is_convex(padded)
    outer = Polygon(padded)
    assert outer.covers(Polygon(v))
    ring = outer.exterior
    assert min(ring.distance(Point(p)) for p in v) >= d - 1e-7 * max(1.0, d)
    # Each padded edge lies exactly d beyond the original edge's line.
    A, b = g.halfspaces(v)
    A2, b2 = g.halfspaces(padded)
    np.testing.assert_allclose(A2, A, atol=1e-9)
    np.testing.assert_allclose(b2 - b, d, atol=1e-7 * max(1.0, np.abs(b).max()))


@geometry_settings
@given(convex_polygons(), st.floats(0.05, 10.0))
def test_pad_convex_shrinks_or_says_why(v, d):
    try:
        inner = g.pad_convex(v, -d)
    except ValueError as e:
        assert "collapses" in str(e)
        return
    assert inner.shape == v.shape
    assert Polygon(v).covers(Polygon(inner).buffer(-1e-7))
    ring = Polygon(v).exterior
    assert min(ring.distance(Point(p)) for p in inner) >= d - 1e-7 * max(1.0, d)


def test_halfspaces_square():
    A, b = g.halfspaces(SQUARE)
    np.testing.assert_allclose(A, [[0, -1], [1, 0], [0, 1], [-1, 0]], atol=1e-15)
    np.testing.assert_allclose(b, [0, 10, 10, 0])
    h = b - A @ np.array([2.0, 3.0])
    np.testing.assert_allclose(h, [3, 8, 7, 2])


@geometry_settings
@given(convex_polygons(), st.integers(0, 2**32 - 1))
def test_halfspaces_agree_with_shapely(v, seed):
    A, b = g.halfspaces(v)
    np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0)
    poly = Polygon(v)
    minx, miny, maxx, maxy = poly.bounds
    rng = np.random.default_rng(seed)
    pts = rng.uniform([minx - 5, miny - 5], [maxx + 5, maxy + 5], size=(300, 2))
    h = b[None, :] - pts @ A.T
    ring = poly.exterior
    for p, hp in zip(pts, h):
        if ring.distance(Point(p)) < 1e-6:
            continue
        assert (hp.min() > 0) == poly.contains(Point(p))
        if hp.min() > 0:  # inside: the smallest h is the distance to the boundary
            assert hp.min() == pytest.approx(ring.distance(Point(p)), abs=1e-7)


# --- ellipses --------------------------------------------------------------------------------------


def test_ellipse_polygon_shape():
    e = g.ellipse_polygon((10.0, 5.0), (8.0, 3.0), np.pi / 2)
    assert e.area == pytest.approx(np.pi * 8 * 3, rel=2e-3)
    minx, miny, maxx, maxy = e.bounds
    assert (maxy - miny) == pytest.approx(16.0, abs=1e-9)
    assert (maxx - minx) == pytest.approx(6.0, abs=0.01)
    assert e.exterior.is_ccw


def _offset_curve(a, b, d, n=4000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    normal = np.stack([b * np.cos(t), a * np.sin(t)], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return p + d * normal


def _inside(points, a, b):
    return (points[:, 0] / a) ** 2 + (points[:, 1] / b) ** 2


def test_naive_ellipse_inflation_is_not_enough():
    # The warning in docs/formulation.md: a + d, b + d misses the offset curve between the axes.
    a, b, d = 8.0, 3.0, 3.35
    assert _inside(_offset_curve(a, b, d), a + d, b + d).max() > 1.0
    a2, b2 = g.inflate_ellipse_axes((a, b), d)
    assert _inside(_offset_curve(a, b, d), a2, b2).max() <= 1.0 + 1e-12
    # Smaller than the simple safe choice lam = d / b, which gives b' = b + d exactly.
    a_simple = math.sqrt(a * a * (1 + d / b) + d * d * (1 + b / d))
    assert a2 * b2 <= a_simple * (b + d) + 1e-9


@geometry_settings
@given(st.floats(0.5, 40.0), st.floats(0.5, 40.0), st.floats(0.0, 20.0))
def test_inflated_ellipse_contains_true_offset_curve(a, b, d):
    a2, b2 = g.inflate_ellipse_axes((a, b), d)
    assert a2 >= a + d - 1e-9 and b2 >= b + d - 1e-9
    assert _inside(_offset_curve(a, b, d), a2, b2).max() <= 1.0 + 1e-9
    # No worse than the crude rule "scale uniformly until the minor axis grows by d".
    k = 1 + d / min(a, b)
    assert a2 * b2 <= (k * a) * (k * b) * (1 + 1e-9)


def test_inflate_ellipse_axes_rejects_bad_input():
    with pytest.raises(ValueError, match="positive"):
        g.inflate_ellipse_axes((0.0, 1.0), 1.0)
    with pytest.raises(ValueError, match=">= 0"):
        g.inflate_ellipse_axes((2.0, 1.0), -1.0)


# --- clearance --------------------------------------------------------------------------------------

HARBOR = Harbor(
    boundary=((0.0, 0.0), (100.0, 0.0), (100.0, 60.0), (0.0, 60.0)),
    obstacles=(((40.0, 30.0), (48.0, 30.0), (48.0, 59.0), (40.0, 59.0)),),
)


def test_clearance_examples():
    # Clear: alongside the pier's east face with 1 m of water.
    hull = g.hull_polygon((48 + 1 + B / 2, 45.0, np.pi / 2), L, B)
    assert g.clearance(hull, HARBOR) == pytest.approx(1.0)
    # Nearest thing is the boundary.
    hull = g.hull_polygon((20.0, 4.0, 0.0), L, B)
    assert g.clearance(hull, HARBOR) == pytest.approx(4.0 - B / 2)
    # Touching the pier: zero.
    hull = g.hull_polygon((48 + B / 2, 45.0, np.pi / 2), L, B)
    assert g.clearance(hull, HARBOR) == pytest.approx(0.0, abs=1e-9)
    # 0.5 m into the pier face: minus 0.5.
    hull = g.hull_polygon((48 + B / 2 - 0.5, 45.0, np.pi / 2), L, B)
    assert g.clearance(hull, HARBOR) == pytest.approx(-0.5)
    # 1 m out through the south boundary.
    hull = g.hull_polygon((20.0, -1.0 + B / 2, 0.0), L, B)
    assert g.clearance(hull, HARBOR) == pytest.approx(-1.0)


def test_clearance_to_ellipses():
    hull = g.hull_polygon((20.0, 15.0, 0.0), L, B)
    far = g.ellipse_polygon((20.0, 30.0), (8.0, 3.0), 0.0)
    assert g.clearance(hull, HARBOR, [far]) == pytest.approx(15 - B / 2 - 3, abs=1e-6)
    near = g.ellipse_polygon((20.0, 18.0), (8.0, 3.0), 0.0)
    assert g.clearance(hull, HARBOR, [far, near]) < 0


def test_clearance_crossing_shapes_is_negative():
    # A plus sign: neither rectangle has a vertex inside the other; still a contact, as deep
    # as the shortest way out (15 m west, past the obstacle's end).
    hull = g.hull_polygon((45.0, 20.0, np.pi / 2), 30.0, 2.0)
    harbor = Harbor(boundary=HARBOR.boundary, obstacles=(((30, 19), (60, 19), (60, 21), (30, 21)),))
    assert g.clearance(hull, harbor) == pytest.approx(-16.0)


@geometry_settings
@given(st.tuples(st.floats(5, 95), st.floats(5, 55), st.floats(-np.pi, np.pi)))
def test_clearance_sign_matches_shapely(pose):
    hull = g.hull_polygon(pose, L, B)
    c = g.clearance(hull, HARBOR)
    pier = Polygon(HARBOR.obstacles[0])
    water = Polygon(HARBOR.boundary)
    overlap = hull.intersection(pier).area > 1e-9 or hull.difference(water).area > 1e-9
    if overlap:
        assert c < 0
    else:
        assert c >= -1e-9
        expected = min(hull.distance(pier), water.exterior.distance(hull))
        assert c == pytest.approx(expected, abs=1e-9)


@geometry_settings
@given(st.floats(-np.pi, np.pi), st.floats(25, 64))
def test_clearance_decreases_monotonically_into_the_pier(psi, y):
    # From open water until the hull centre reaches the pier face: a minimum translation
    # distance only grows while the shorter way out is still back the way it came.
    xs = np.linspace(62.0, 48.0, 71)
    c = [g.clearance(g.hull_polygon((x, y, psi), L, B), HARBOR) for x in xs]
    assert np.all(np.diff(c) <= 1e-9)


def test_ellipse_crossing_times_of_a_moving_ellipse():
    from autoberth.geometry import ellipse_crossing_times

    # semi-axes 2 along x, 1 across, moving +x at 1 m/s from x = -5: the origin is inside from 3 to 7 s
    t0, t1, covered = ellipse_crossing_times([[0.0, 0.0], [0.0, 1.5], [-6.0, 0.0]], (-5.0, 0.0), (1.0, 0.0),
                                             (2.0, 1.0), 0.0)
    assert covered.tolist() == [True, False, True]
    assert (t0[0], t1[0]) == pytest.approx((3.0, 7.0)) and (t0[2], t1[2]) == pytest.approx((-3.0, 1.0))
    # the same ellipse turned to travel north (heading 90°): its long axis along the motion
    t0, t1, covered = ellipse_crossing_times([[0.0, 0.0], [1.5, 0.0]], (0.0, -5.0), (0.0, 1.0), (2.0, 1.0),
                                             np.pi / 2)
    assert covered.tolist() == [True, False] and (t0[0], t1[0]) == pytest.approx((3.0, 7.0))
