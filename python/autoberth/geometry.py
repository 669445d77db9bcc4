"""Polygons, padding, half-spaces, the hull rectangle and clearance (see docs/formulation.md).

Vertices are ``(m, 2)`` float arrays in the map frame (x east, y north, metres); poses are
``(x, y, psi)`` with psi in radians, counter-clockwise from +x. Polygon indices in messages are
0-based: edge ``i`` runs from vertex ``i`` to vertex ``i + 1`` (cyclically).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

if TYPE_CHECKING:
    from .scenario import Harbor

__all__ = [
    "hull_radius",
    "reference_points",
    "hull_polygon",
    "signed_area",
    "orient_ccw",
    "is_convex",
    "check_simple_polygon",
    "pad_convex",
    "halfspaces",
    "ellipse_polygon",
    "traffic_ellipse",
    "vessel_box",
    "inflate_ellipse_axes",
    "penetration_depth",
    "signed_distance",
    "boundary_clearance",
    "obstacle_clearances",
    "clearance",
]

# Relative tolerance for "zero" cross products and areas, scaled by the polygon's size.
_EPS = 1e-12
# m: the largest polygon coordinate accepted (10^6 km; also the bound on start, goal and path
# points in planner.py). Far beyond any harbor, even in UTM coordinates (northings up to 1e7 m),
# and small enough that squared distances and cross products stay far from float overflow.
# Poses given to the hull functions only need to be finite: scenario.py checks huge poses with
# them and reports how far the hull sticks out.
MAX_COORD = 1e9


def _as_vertices(vertices) -> np.ndarray:
    try:
        v = np.asarray(vertices, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("vertices must be an (m, 2) array of numbers") from None
    if v.size == 0:
        v = v.reshape(0, 2)  # an empty list: a polygon with no vertices
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"vertices must have shape (m, 2), got {v.shape}")
    return v


def _coordinate_problem(v: np.ndarray) -> str | None:
    """Why an (m, 2) vertex array has unusable coordinates (non-finite or huge), or None."""
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.argmax(bad.any(axis=1)))
        return f"vertex {i} is ({v[i, 0]:g}, {v[i, 1]:g}): coordinates must be finite numbers"
    big = np.abs(v) > MAX_COORD
    if big.any():
        i = int(np.argmax(big.any(axis=1)))
        return (f"vertex {i} is ({v[i, 0]:g}, {v[i, 1]:g}): coordinates must be within "
                f"{MAX_COORD:g} m of the origin")
    return None


def _checked_vertices(vertices, what: str, min_vertices: int = 3) -> np.ndarray:
    """An (m, 2) float array of finite, not huge coordinates with m >= min_vertices, else
    ValueError naming ``what`` and the offending value."""
    try:
        v = _as_vertices(vertices)
    except ValueError as exc:
        raise ValueError(f"{what}: {exc}") from None
    if len(v) < min_vertices:
        raise ValueError(f"{what}: needs at least {min_vertices} vertices, got {len(v)}")
    problem = _coordinate_problem(v)
    if problem is not None:
        raise ValueError(f"{what}: {problem}")
    return v


def _real(x, what: str) -> float:
    """x as a finite float (not a bool or a string), else ValueError naming ``what``."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise ValueError(f"{what} must be a number, got {x!r}")
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{what} must be a finite number, got {x}")
    return x


def _positive(x, what: str) -> float:
    x = _real(x, what)
    if not x > 0:
        raise ValueError(f"{what} must be > 0, got {x:g}")
    return x


def _point(p, what: str, n: int = 2, limit: float | None = MAX_COORD) -> np.ndarray:
    """n finite numbers (x, y[, psi]), with |x|, |y| <= limit unless None, else ValueError."""
    try:
        a = np.asarray(p, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {p!r}") from None
    if a.shape != (n,):
        raise ValueError(f"{what} must be {n} numbers, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite numbers, got {a.tolist()}")
    if limit is not None and np.any(np.abs(a[:2]) > limit):
        raise ValueError(f"{what} must lie within {limit:g} m of the origin, got {a.tolist()}")
    return a


def _fmt(x: float) -> str:
    """A coordinate as a short number: 50 stays 50, 55.25 stays 55.25."""
    return f"{x:.6g}" if float(x).is_integer() else f"{x:.2f}".rstrip("0").rstrip(".")


# ---------------------------------------------------------------------------------------------
# The hull


def hull_radius(length: float, beam: float) -> float:
    """Radius of each of the three circles that together cover the hull.

    Each reference point covers a length L/3 of hull, so R = sqrt((L/6)^2 + (B/2)^2).
    """
    length = _positive(length, "hull length")
    beam = _positive(beam, "hull beam")
    return math.hypot(length / 6.0, beam / 2.0)


def reference_points(pose, length: float) -> np.ndarray:
    """The three reference points on the centre line.

    Returns
    -------
    np.ndarray, shape (3, 2)
        Rows ``[p_bow, p_centre, p_stern]``: ``(x, y) + (L/3)(cos psi, sin psi)``, ``(x, y)``,
        ``(x, y) - (L/3)(cos psi, sin psi)``.
    """
    x, y, psi = (float(c) for c in _point(pose, "pose", 3, limit=None))
    length = _positive(length, "hull length")
    centre = np.array([x, y])
    ahead = (length / 3.0) * np.array([math.cos(psi), math.sin(psi)])
    return np.stack([centre + ahead, centre, centre - ahead])


def hull_polygon(pose, length: float, beam: float) -> ShapelyPolygon:
    """The real L x B hull rectangle centred at (x, y), rotated by psi (counter-clockwise)."""
    x, y, psi = (float(c) for c in _point(pose, "pose", 3, limit=None))
    length = _positive(length, "hull length")
    beam = _positive(beam, "hull beam")
    c, s = math.cos(psi), math.sin(psi)
    body = np.array(
        [[length / 2, -beam / 2], [length / 2, beam / 2], [-length / 2, beam / 2],
         [-length / 2, -beam / 2]]
    )
    rot = np.array([[c, -s], [s, c]])
    return ShapelyPolygon(body @ rot.T + np.array([x, y]))


# ---------------------------------------------------------------------------------------------
# Polygons


def signed_area(vertices) -> float:
    """Shoelace area: positive for counter-clockwise vertices, negative for clockwise."""
    v = _as_vertices(vertices)
    problem = _coordinate_problem(v)
    if problem is not None:
        raise ValueError(f"signed_area: {problem}")
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def orient_ccw(vertices) -> np.ndarray:
    """A counter-clockwise copy of the vertices (same first vertex)."""
    v = _as_vertices(vertices).copy()
    if signed_area(v) < 0:
        v = np.concatenate([v[:1], v[:0:-1]])
    return v


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _scale(v: np.ndarray) -> float:
    return float(np.max(np.abs(v - v.mean(axis=0)))) if len(v) else 0.0


def is_convex(vertices) -> bool:
    """Whether the polygon is strictly convex, in either orientation.

    Strictly: every corner turns the same way by a non-zero angle, so collinear triples
    (a vertex in the middle of a straight edge) make it non-convex, and the corners turn
    exactly once around (which excludes star polygons like a pentagram).
    """
    v = _as_vertices(vertices)
    m = len(v)
    if m < 3:
        return False
    problem = _coordinate_problem(v)
    if problem is not None:
        raise ValueError(f"is_convex: {problem}")
    tol = _EPS * max(_scale(v), 1.0) ** 2
    turns = np.array([_cross(v[i - 1], v[i], v[(i + 1) % m]) for i in range(m)])
    if np.all(turns > tol):
        sign = 1.0
    elif np.all(turns < -tol):
        sign = -1.0
    else:
        return False
    edges = np.roll(v, -1, axis=0) - v
    angles = np.arctan2(edges[:, 1], edges[:, 0])
    turn = np.mod(sign * (np.roll(angles, -1) - angles), 2 * np.pi)
    return bool(abs(turn.sum() - 2 * np.pi) < 1e-6)


def _segment_intersection(p1, p2, q1, q2):
    """A point shared by closed segments p1p2 and q1q2, or None."""
    d1, d2 = _cross(q1, q2, p1), _cross(q1, q2, p2)
    d3, d4 = _cross(p1, p2, q1), _cross(p1, p2, q2)
    scale = max(_scale(np.array([p1, p2, q1, q2])), 1.0) ** 2
    tol = _EPS * scale
    if ((d1 > tol and d2 < -tol) or (d1 < -tol and d2 > tol)) and (
        (d3 > tol and d4 < -tol) or (d3 < -tol and d4 > tol)
    ):
        t = d1 / (d1 - d2)
        return p1 + t * (p2 - p1)

    def on_segment(a, b, c, d):  # c lies on segment ab, given cross(a, b, c) == d
        return abs(d) <= tol and min(a[0], b[0]) - 1e-12 <= c[0] <= max(a[0], b[0]) + 1e-12 and (
            min(a[1], b[1]) - 1e-12 <= c[1] <= max(a[1], b[1]) + 1e-12
        )

    for a, b, c, d in ((q1, q2, p1, d1), (q1, q2, p2, d2), (p1, p2, q1, d3), (p1, p2, q2, d4)):
        if on_segment(a, b, c, d):
            return np.asarray(c, dtype=float)
    return None


def check_simple_polygon(vertices) -> str | None:
    """Why a vertex list is not a usable simple polygon, or None if it is.

    Accepts either orientation. An explicit closing vertex equal to the first (common in GIS
    files) is accepted and ignored; any other repeated consecutive vertex is an error. Also
    rejected: fewer than three distinct vertices, non-finite coordinates, zero area, and edges
    that cross or touch anywhere except at their shared corner.

    Returns
    -------
    str or None
        A short human message, e.g. ``"vertex 3 repeats vertex 2 at (50, 20)"`` or
        ``"edges 1 and 3 cross at (55, 45)"`` (0-based indices), or None.
    """
    try:
        v = _as_vertices(vertices)
    except ValueError:
        return "expected a list of [x, y] vertices"
    if not np.all(np.isfinite(v)):
        return "coordinates must be finite numbers"
    if np.any(np.abs(v) > MAX_COORD):
        return _coordinate_problem(v)
    if len(v) >= 2 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    m = len(v)
    for i in range(1, m):
        if np.array_equal(v[i], v[i - 1]):
            return f"vertex {i} repeats vertex {i - 1} at ({_fmt(v[i, 0])}, {_fmt(v[i, 1])})"
    if m < 3:
        return f"needs at least 3 distinct vertices, got {m}"
    for i in range(m):
        for j in range(i + 1, m):
            if np.array_equal(v[i], v[j]):
                return f"vertex {j} repeats vertex {i} at ({_fmt(v[i, 0])}, {_fmt(v[i, 1])})"
    for i in range(m):
        p1, p2 = v[i], v[(i + 1) % m]
        for j in range(i + 1, m):
            q1, q2 = v[j], v[(j + 1) % m]
            adjacent = j == i + 1 or (i == 0 and j == m - 1)
            if adjacent:
                # Neighbours share one corner; they must not fold back along each other.
                shared, a, b = (p2, p1, q2) if j == i + 1 else (p1, p2, q1)
                if abs(_cross(shared, a, b)) <= _EPS * max(_scale(v), 1.0) ** 2 and np.dot(
                    a - shared, b - shared
                ) > 0:
                    return f"edges {i} and {j} overlap at ({_fmt(shared[0])}, {_fmt(shared[1])})"
                continue
            hit = _segment_intersection(p1, p2, q1, q2)
            if hit is not None:
                return f"edges {i} and {j} cross at ({hit[0]:.1f}, {hit[1]:.1f})"
    if abs(signed_area(v)) <= _EPS * max(_scale(v), 1.0) ** 2:
        return "polygon has zero area"
    return None


def _short(v: np.ndarray) -> str:
    """Vertices for a message: all of them when few, else the count."""
    if len(v) > 6:
        return f"{len(v)} vertices"
    return "[" + ", ".join(f"({_fmt(x)}, {_fmt(y)})" for x, y in v) + "]"


def _require_convex_ccw(vertices, what: str) -> np.ndarray:
    v = _checked_vertices(vertices, what)
    if not is_convex(v):
        raise ValueError(f"{what} needs a strictly convex polygon, got {_short(v)}")
    return orient_ccw(v)


def halfspaces(vertices) -> tuple[np.ndarray, np.ndarray]:
    """Half-space form of a convex polygon (either orientation; edges taken counter-clockwise).

    Returns
    -------
    A : np.ndarray, shape (m, 2)
        Outward unit normals, row m for the edge from vertex m to vertex m + 1 of the
        counter-clockwise polygon.
    b : np.ndarray, shape (m,)
        Offsets such that ``h_m(p) = b_m - A_m . p`` is > 0 strictly inside, 0 on edge m and
        equals the signed distance to edge m's line.
    """
    v = _require_convex_ccw(vertices, "halfspaces")
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True) + 0.0  # no -0.0
    return normals, np.einsum("ij,ij->i", normals, v)


def pad_convex(vertices, distance: float) -> np.ndarray:
    """Move every edge of a convex polygon outward by ``distance`` (negative moves inward).

    Consecutive offset lines are intersected, so the result keeps the vertex count; its corners
    lie more than ``distance`` from the original (a mitre, conservative).

    Parameters
    ----------
    vertices : array_like, shape (m, 2)
        A strictly convex polygon, either orientation.
    distance : float
        Offset in metres.

    Returns
    -------
    np.ndarray, shape (m, 2)
        The padded polygon, counter-clockwise, vertex i the corner between edges i - 1 and i.

    Raises
    ------
    ValueError
        If the polygon is not convex, or shrinking it collapses it (an edge flips over).
    """
    v = _require_convex_ccw(vertices, "pad_convex")
    distance = _real(distance, "pad_convex distance")
    A, b = halfspaces(v)
    b = b + distance
    m = len(v)
    out = np.empty_like(v)
    for i in range(m):
        M = np.stack([A[i - 1], A[i]])
        out[i] = np.linalg.solve(M, np.array([b[i - 1], b[i]]))
    if distance < 0:
        old_edges = np.roll(v, -1, axis=0) - v
        new_edges = np.roll(out, -1, axis=0) - out
        along = np.einsum("ij,ij->i", old_edges, new_edges)
        if np.any(along <= 0) or not is_convex(out):
            bad = int(np.argmin(along))
            raise ValueError(
                f"shrinking by {-distance:g} m collapses the polygon (edge {bad} flips over)"
            )
    return out


# ---------------------------------------------------------------------------------------------
# Ellipses (moving vessels)


def ellipse_polygon(center, semi_axes, heading: float, n: int = 72) -> ShapelyPolygon:
    """An ellipse as a polygon with ``n`` vertices on the true ellipse.

    ``semi_axes = (a, b)`` lie along and across ``heading`` (rad). The vertices are on the curve,
    so the polygon is inscribed: it is inside the ellipse by at most ``a (1 - cos(pi / n))``,
    under 1 cm for n = 72 and an 8 m semi-axis.
    """
    centre = _point(center, "ellipse centre", limit=None)
    a, b = _semi_axes(semi_axes)
    heading = _real(heading, "ellipse heading")
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 3:
        raise ValueError(f"ellipse_polygon needs an integer n >= 3 vertices, got {n!r}")
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    local = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    c, s = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    return ShapelyPolygon(local @ rot.T + centre)


def traffic_ellipse(vessel, t: float, n: int = 72) -> ShapelyPolygon:
    """The true (uninflated) ellipse of a traffic vessel (``scenario.Traffic``) at time ``t``."""
    return ellipse_polygon(vessel.center_at(t), vessel.semi_axes, vessel.heading, n=n)


def vessel_box(vessel) -> np.ndarray:
    """(4, 2) the rectangle around a vessel's true ellipse, counter-clockwise: a convex
    obstacle with four vertices, for planning around a stopped vessel."""
    a, b = vessel.semi_axes
    c, s = math.cos(vessel.heading), math.sin(vessel.heading)
    local = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(vessel.center, float)


def _semi_axes(semi_axes) -> tuple[float, float]:
    try:
        a, b = (float(s) for s in np.asarray(semi_axes, dtype=float).reshape(-1))
    except (TypeError, ValueError):
        raise ValueError(f"semi-axes must be two numbers, got {semi_axes!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0):
        raise ValueError(f"semi-axes must be positive finite numbers, got ({a:g}, {b:g})")
    return a, b


def inflate_ellipse_axes(semi_axes, distance: float) -> tuple[float, float]:
    """Semi-axes of an ellipse that contains the ellipse grown by ``distance`` everywhere.

    ``a + d, b + d`` is not enough: the offset curve bulges past it between the axes. With
    support functions h(theta) = sqrt(a^2 c^2 + b^2 s^2) (c, s = cos, sin theta), the inflated
    ellipse contains the Minkowski sum with a disc of radius d iff h'(theta) >= h(theta) + d for
    all theta. By Young's inequality, (h + d)^2 <= (1 + lam) h^2 + (1 + 1/lam) d^2 for any
    lam > 0, so ``a'^2 = (1 + lam) a^2 + (1 + 1/lam) d^2`` (likewise b) is always safe. We pick the
    lam that gives the smallest area; lam = d / b gives b' = b + d exactly.

    Parameters
    ----------
    semi_axes : (float, float)
        (a, b) > 0, in either order.
    distance : float
        d >= 0, metres.
    """
    a, b = _semi_axes(semi_axes)
    d = _real(distance, "inflation distance")
    if d < 0:
        raise ValueError(f"inflation distance must be >= 0, got {d:g}")
    if d == 0:
        return a, b
    # Area is unimodal in log(lam); a fine log grid around the natural scale is plenty.
    # lam = mu d / sqrt(ab), written so that a tiny d cannot overflow 1 / lam.
    mu = np.geomspace(1e-3, 1e3, 2001)
    lam = mu * (d / math.sqrt(a * b))
    d2_over_lam = d * math.sqrt(a * b) / mu
    ap2 = (1 + lam) * a * a + d * d + d2_over_lam
    bp2 = (1 + lam) * b * b + d * d + d2_over_lam
    k = int(np.argmin(ap2 * bp2))
    return float(math.sqrt(ap2[k])), float(math.sqrt(bp2[k]))


# ---------------------------------------------------------------------------------------------
# Clearance


def _sat_depth(p: np.ndarray, q: np.ndarray) -> float:
    """Minimum translation distance that separates two convex vertex sets (0 if disjoint)."""
    depth = math.inf
    for poly in (p, q):
        edges = np.roll(poly, -1, axis=0) - poly
        norms = np.linalg.norm(edges, axis=1)
        keep = norms > 0
        normals = np.stack([edges[keep, 1], -edges[keep, 0]], axis=1) / norms[keep, None]
        pp, qq = p @ normals.T, q @ normals.T
        overlap = np.minimum(pp.max(axis=0) - qq.min(axis=0), qq.max(axis=0) - pp.min(axis=0))
        depth = min(depth, float(overlap.min()))
    return max(depth, 0.0)


def _hull_vertices(shape) -> np.ndarray:
    return np.asarray(shapely.convex_hull(shape).exterior.coords)[:-1]


def _require_shapes(*shapes) -> None:
    for shape in shapes:
        if not isinstance(shape, shapely.Geometry):
            raise ValueError(f"expected a shapely geometry, got {type(shape).__name__}")
        if shape.is_empty:
            raise ValueError("expected a non-empty shapely geometry, got an empty one")


def penetration_depth(a, b) -> float:
    """How far two overlapping shapes interpenetrate, in metres (0 if they do not overlap).

    The minimum translation distance of their convex hulls (separating-axis theorem): exact for
    convex shapes, which is all this release uses.
    """
    _require_shapes(a, b)
    if not a.intersects(b):
        return 0.0
    return _sat_depth(_hull_vertices(a), _hull_vertices(b))


def signed_distance(hull, shape) -> float:
    """Distance between two shapes, or minus their penetration depth when they overlap."""
    _require_shapes(hull, shape)
    d = float(hull.distance(shape))
    return d if d > 0 else 0.0 - penetration_depth(hull, shape)  # 0.0 -, so never -0.0


def boundary_clearance(hull, boundary) -> float:
    """Distance from the hull to the boundary ring if inside, else minus how far it sticks out.

    When the hull leaves the boundary the value is minus the largest distance from a hull point
    to the boundary polygon (attained at a hull vertex, as the distance to a convex set is a
    convex function).
    """
    if not isinstance(boundary, ShapelyPolygon):
        boundary = ShapelyPolygon(_checked_vertices(boundary, "boundary"))
    _require_shapes(hull, boundary)
    if boundary.covers(hull):
        return float(boundary.exterior.distance(hull))
    corners = np.asarray(hull.exterior.coords)[:-1]
    return 0.0 - max(float(boundary.distance(shapely.Point(c))) for c in corners)


def obstacle_clearances(hull, harbor: Harbor) -> np.ndarray:
    """Signed distance (see `signed_distance`) from the hull to each obstacle of ``harbor``."""
    return np.array(
        [signed_distance(hull, ShapelyPolygon(o)) for o in harbor.obstacles], dtype=float
    )


def clearance(hull, harbor: Harbor, ellipses: Sequence = ()) -> float:
    """Smallest clearance from the hull rectangle to the harbor and to moving vessels.

    Parameters
    ----------
    hull : shapely.Polygon
        The real hull rectangle (`hull_polygon`).
    harbor : autoberth.scenario.Harbor
        The unpadded harbor: the hull must stay inside the boundary and off every obstacle.
    ellipses : sequence of shapely.Polygon
        Moving vessels at the same instant (`ellipse_polygon`).

    Returns
    -------
    float
        Metres. Positive: the smallest gap. Zero: touching. Negative: contact, minus the
        penetration depth of the worst overlap (minimum translation distance that would separate
        the hull from that shape) or minus how far the hull sticks out of the boundary.
    """
    values = [boundary_clearance(hull, ShapelyPolygon(harbor.boundary))]
    values.extend(obstacle_clearances(hull, harbor).tolist())
    values.extend(signed_distance(hull, e) for e in ellipses)
    return float(min(values))
