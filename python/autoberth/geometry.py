"""Polygons, padding, half-spaces, the hull rectangle and clearance (see docs/formulation.md).

Vertices are ``(m, 2)`` float arrays in the map frame (x east, y north, metres); poses are
``(x, y, psi)`` with psi in radians, counter-clockwise from +x. Polygon indices in messages are
0-based: edge ``i`` runs from vertex ``i`` to vertex ``i + 1`` (cyclically).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

__all__ = [
    "hull_radius",
    "reference_points",
    "hull_polygon",
    "signed_area",
    "orient_ccw",
    "is_convex",
    "check_simple_polygon",
    "pad_convex",
    "MITRE_LIMIT",
    "bevel_halfspaces",
    "padded_halfspaces",
    "pad_bevelled",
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
    "HarborShape",
    "convex_decomposition",
    "convex_hull_ccw",
    "boundary_notches",
    "HarborPieces",
    "convex_pieces",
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


#: The farthest a padded polygon may reach from the polygon, as a multiple of the padding: a
#: corner whose mitre would reach farther (1 / sin(angle / 2) > MITRE_LIMIT, a corner sharper
#: than 83.6 degrees) gets a bevel, the tangent of the padding's circle at the corner (issue 23:
#: a seam's sharp corner, or a boat's bow, padded by a mitre became a spike). A rectangle's mitre
#: (1.41) is kept. With every corner over the limit bevelled, no point of the padded polygon lies
#: farther than max(MITRE_LIMIT, 1 / cos(45 deg)) = 1.5 x the padding from the polygon: a bevelled
#: corner's two new corners are at 1 / cos(turn / 4) < 1.41 x.
MITRE_LIMIT = 1.5


def bevel_halfspaces(vertices, limit: float = MITRE_LIMIT) -> tuple[np.ndarray, np.ndarray]:
    """The bevel half-spaces of a convex polygon's sharp corners (mitre factor over ``limit``).

    Returns (A, b) like :func:`halfspaces`: per bevelled corner, in vertex order, the unit
    normal halfway between the two edges' normals and ``b = A . vertex``, so that ``b + d``
    is the tangent of the circle of radius d about the corner. A convex polygon has at most 3
    corners sharper than 90 degrees, so at most 3 rows.
    """
    v = _require_convex_ccw(vertices, "bevel_halfspaces")
    A, _ = halfspaces(v)
    rows = []
    for i in range(len(v)):
        n1, n2 = A[i - 1], A[i]  # the edges into and out of vertex i
        half = math.sqrt(max((1.0 + float(n1 @ n2)) / 2.0, 0.0))  # cos of half the turn = sin(angle / 2)
        if half * limit < 1.0:
            nb = (n1 + n2) / np.linalg.norm(n1 + n2)
            rows.append((nb, float(nb @ v[i])))
    if not rows:
        return np.zeros((0, 2)), np.zeros(0)
    return np.array([r[0] for r in rows]) + 0.0, np.array([r[1] for r in rows])


def padded_halfspaces(vertices, distance: float, limit: float = MITRE_LIMIT
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The half-spaces of a convex polygon padded by ``distance`` >= 0 with bevelled sharp
    corners: every edge moved out by ``distance`` (the rows of :func:`halfspaces`), then the
    bevels of :func:`bevel_halfspaces`, moved out by ``distance`` too."""
    distance = _real(distance, "padded_halfspaces distance")
    if distance < 0:
        raise ValueError(f"padded_halfspaces pads outward only, got {distance:g}")
    A, b = halfspaces(vertices)
    Ab, bb = bevel_halfspaces(vertices, limit)
    return np.vstack([A, Ab]), np.concatenate([b, bb]) + distance


def pad_bevelled(vertices, distance: float, limit: float = MITRE_LIMIT) -> np.ndarray:
    """A convex polygon padded by ``distance`` >= 0, as :func:`pad_convex` but with a bevel at
    every corner whose mitre would reach farther than ``limit`` x the distance.

    The result contains the true padding (every point within ``distance``) and lies within
    1.5 x ``distance`` of the polygon. Without a sharp corner it is ``pad_convex`` itself (the
    same vertices); each bevel adds one vertex. Counter-clockwise, strictly convex.
    """
    out = pad_convex(vertices, distance)
    if distance <= 0:
        return out
    Ab, bb = bevel_halfspaces(vertices, limit)
    for a, b in zip(Ab, bb + distance):
        out = _clip_halfplane(out, a, float(b))
    return out


def _clip_halfplane(poly: np.ndarray, a: np.ndarray, b: float) -> np.ndarray:
    """The part of a convex CCW polygon with a . x <= b (Sutherland-Hodgman, one plane)."""
    out = []
    m = len(poly)
    f = poly @ a - b
    tol = 1e-12 * max(_scale(poly), 1.0)
    for i in range(m):
        p, q, fp, fq = poly[i], poly[(i + 1) % m], f[i], f[(i + 1) % m]
        if fp <= tol:
            out.append(p)
        if (fp < -tol and fq > tol) or (fp > tol and fq < -tol):
            out.append(p + fp / (fp - fq) * (q - p))
    return _drop_straight(np.array(out))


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


def ellipse_crossing_times(points, center, velocity, semi_axes, heading: float):
    """When each of ``points`` (n, 2) is inside an ellipse moving at constant ``velocity``
    (centre ``center`` now, ``semi_axes`` along and across ``heading``): ``(t0, t1, covered)``,
    the times (s from now, possibly negative) it enters and leaves, and whether it ever is inside.
    The velocity must not be zero."""
    pts = np.asarray(points, float)
    c, sn = math.cos(heading), math.sin(heading)
    w = np.asarray(velocity, float)
    a, b = semi_axes
    rel = pts - np.asarray(center, float)
    q = np.stack([c * rel[:, 0] + sn * rel[:, 1], -sn * rel[:, 0] + c * rel[:, 1]], axis=1)
    vq = np.array([c * w[0] + sn * w[1], -sn * w[0] + c * w[1]])
    # |q - vq t| on the ellipse's metric = 1: A t^2 - 2 B t + C = 0
    A = vq[0] ** 2 / a ** 2 + vq[1] ** 2 / b ** 2
    B = q[:, 0] * vq[0] / a ** 2 + q[:, 1] * vq[1] / b ** 2
    C = q[:, 0] ** 2 / a ** 2 + q[:, 1] ** 2 / b ** 2 - 1.0
    disc = B * B - A * C
    root = np.sqrt(np.maximum(disc, 0.0))
    return (B - root) / A, (B + root) / A, disc >= 0.0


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
    to the boundary polygon: for a convex boundary it is attained at a hull vertex (the
    distance to a convex set is a convex function); for a non-convex one it is found by
    bisection (`_stick_out`).
    """
    if not isinstance(boundary, ShapelyPolygon):
        boundary = ShapelyPolygon(_checked_vertices(boundary, "boundary"))
    _require_shapes(hull, boundary)
    if boundary.covers(hull):
        return float(boundary.exterior.distance(hull))
    corners = np.asarray(hull.exterior.coords)[:-1]
    worst = max(float(boundary.distance(shapely.Point(c))) for c in corners)
    if not is_convex(np.asarray(boundary.exterior.coords)[:-1]):
        worst = _stick_out(hull, boundary, worst)
    return 0.0 - worst


def _stick_out(hull, boundary, lower: float) -> float:
    """How far the hull sticks out of a non-convex boundary: the largest distance from a hull
    point to the boundary polygon (not always at a corner: a hull can lie across a spit of
    land with every corner in the water). Bisection on r for the boundary grown by r to
    cover the hull, to 1e-6 m; ``lower`` is a known lower bound (the corners')."""
    corners = np.asarray(hull.exterior.coords)[:-1]
    lo = lower
    hi = lower + float(np.max(np.linalg.norm(corners[:, None] - corners[None], axis=2)))
    while hi - lo > 1e-6 * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        if boundary.buffer(mid, quad_segs=64).covers(hull):
            hi = mid
        else:
            lo = mid
    return hi


class HarborShape(Protocol):
    """What the clearance and convex-piece functions read of a harbor: its boundary and its
    obstacles as vertex lists. ``autoberth.scenario.Harbor`` is one; this module imports nothing
    from scenario (which imports it)."""

    @property
    def boundary(self) -> Sequence[tuple[float, float]]: ...

    @property
    def obstacles(self) -> Sequence[Sequence[tuple[float, float]]]: ...


def obstacle_clearances(hull, harbor: HarborShape) -> np.ndarray:
    """Signed distance (see `signed_distance`) from the hull to each obstacle of ``harbor``."""
    return np.array(
        [signed_distance(hull, ShapelyPolygon(o)) for o in harbor.obstacles], dtype=float
    )


def clearance(hull, harbor: HarborShape, ellipses: Sequence = ()) -> float:
    """Smallest clearance from the hull rectangle to the harbor and to moving vessels.

    Parameters
    ----------
    hull : shapely.Polygon
        The real hull rectangle (`hull_polygon`).
    harbor : HarborShape (e.g. autoberth.scenario.Harbor)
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


# ---------------------------------------------------------------------------------------------
# Convex pieces: any simple polygon as convex pieces of 3 or 4 vertices (the MPC's slot shape)

# A corner whose turn is below this fraction of the product of its edge lengths (about the
# angle in radians) is straight: the vertex is dropped, the shape does not change.
_STRAIGHT = 1e-9
# rad: cuts whose new corners are at least this wide are all equally good. A right angle pads
# by a mitre of sqrt(2) x the padding; sharper corners pad into long spikes.
_GOOD_ANGLE = math.pi / 2
# Relative to the polygon's size: a cut that ends this close to a vertex ends at the vertex.
_SNAP = 1e-7


def _turns(v: np.ndarray) -> np.ndarray:
    """Cross product of the two edges at each vertex of a closed polygon (> 0: a left turn)."""
    a, b = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _straight_tol(v: np.ndarray) -> np.ndarray:
    """Per vertex: the |turn| at or below which the corner counts as straight."""
    lengths = (np.linalg.norm(v - np.roll(v, 1, axis=0), axis=1)
               * np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1))
    return np.maximum(_STRAIGHT * lengths, 2 * _EPS * max(_scale(v), 1.0) ** 2)


def _drop_straight(v: np.ndarray) -> np.ndarray:
    """The polygon without its straight corners, dropped one at a time."""
    while len(v) > 3:
        straight = np.flatnonzero(np.abs(_turns(v)) <= _straight_tol(v))
        if len(straight) == 0:
            break
        v = np.delete(v, straight[0], axis=0)
    return v


def _ccw_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The counter-clockwise angle from direction a to direction b, in (0, 2 pi]."""
    ang = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
    return ang if ang > 0 else ang + 2 * math.pi


def _ccw_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`_ccw_angle` for rows of directions (broadcast)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    ang = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
                     a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1])
    return np.where(ang > 0, ang, ang + 2 * np.pi)


def _clear_of_edges(v: np.ndarray, i: int, js: np.ndarray) -> np.ndarray:
    """Per j in ``js``: whether the segment from vertex i to vertex j meets no edge of the
    polygon other than those at i or at j (touching counts as meeting)."""
    m = len(v)
    a, b = v, np.roll(v, -1, axis=0)  # edge k runs from a[k] to b[k]
    p, q = v[i], v[js][:, None, :]  # (J, 1, 2)
    tol = _EPS * max(_scale(v), 1.0) ** 2

    def cross(o, x, y):
        return (x[..., 0] - o[..., 0]) * (y[..., 1] - o[..., 1]) - (x[..., 1] - o[..., 1]) * (y[..., 0] - o[..., 0])

    def sign(x):
        return np.where(x > tol, 1, np.where(x < -tol, -1, 0))

    d1 = sign(cross(a, b, p))[None, :]
    d2 = sign(cross(a[None], b[None], q))
    d3 = sign(cross(p, q, a[None]))
    d4 = sign(cross(p, q, b[None]))
    meet = (d1 * d2 <= 0) & (d3 * d4 <= 0)
    collinear = (d1 == 0) & (d2 == 0)
    if collinear.any():  # on one line: they meet only if their spans overlap
        pq = q - p
        ta, tb = np.sum((a[None] - p) * pq, axis=-1), np.sum((b[None] - p) * pq, axis=-1)
        ll = np.sum(pq * pq, axis=-1)
        overlap = (np.maximum(ta, tb) >= 0) & (np.minimum(ta, tb) <= ll)
        meet = np.where(collinear, overlap, meet)
    k = np.arange(m)
    k2 = (k + 1) % m
    own = (k[None] == i) | (k2[None] == i) | (k[None] == js[:, None]) | (k2[None] == js[:, None])
    return ~np.any(meet & ~own, axis=1)


def _diagonal_keys(v: np.ndarray, r: int, js: np.ndarray, reflex: np.ndarray):
    """For cuts from the reflex corner r to each vertex j in ``js``: whether each is a diagonal
    that resolves r, and its sortable key (corners resolved, smallest new corner up to a right
    angle, minus the length), as three arrays."""
    m = len(v)
    nxt, prv = np.roll(v, -1, axis=0) - v, np.roll(v, 1, axis=0) - v
    inner = _ccw_angles(nxt, prv)
    w = v[js] - v[r]
    a, b = _ccw_angles(nxt[r], w), _ccw_angles(w, prv[r])
    c, d = _ccw_angles(nxt[js], -w), _ccw_angles(-w, prv[js])
    eps = 1e-12
    ok = (js != r) & (js != (r + 1) % m) & (js != (r - 1) % m)
    ok &= (a > eps) & (a < inner[r] - eps) & (c > eps) & (c < inner[js] - eps)
    ok &= np.maximum(a, b) <= np.pi + 1e-9  # leaves r convex (or straight)
    if ok.any():
        ok[ok] = _clear_of_edges(v, r, js[ok])
    resolved = 1 + (reflex[js] & (np.maximum(c, d) <= np.pi + 1e-9))
    new = np.stack([a, b, c, d], axis=1)
    new = np.where(new < np.pi - 1e-9, new, np.pi)  # straight and reflex corners do not count
    smallest = np.round(np.minimum(new.min(axis=1), _GOOD_ANGLE), 9)
    length = -np.round(np.linalg.norm(w, axis=1), 9)
    return ok, (resolved, smallest, length)


def _ray_hit(v: np.ndarray, i: int, w: np.ndarray) -> tuple[int, np.ndarray] | None:
    """Where the ray from vertex i along w first meets another edge of the polygon.

    Returns (e, point): the first edge met (from vertex e to e + 1) and the point, or None.
    """
    m = len(v)
    w = w / np.linalg.norm(w)
    a, ab = v, np.roll(v, -1, axis=0) - v
    ap = a - v[i]
    den = w[0] * ab[:, 1] - w[1] * ab[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[:, 0] * ab[:, 1] - ap[:, 1] * ab[:, 0]) / den
        s = (ap[:, 0] * w[1] - ap[:, 1] * w[0]) / den
    k = np.arange(m)
    usable = ((k != i) & ((k + 1) % m != i) & (np.abs(den) > 1e-12 * np.linalg.norm(ab, axis=1))
              & (t > 1e-12 * max(_scale(v), 1.0)) & (s >= -1e-12) & (s <= 1 + 1e-12))
    if not usable.any():
        return None
    e = int(np.flatnonzero(usable)[np.argmin(t[usable])])
    return e, v[i] + t[e] * w


def _split_at(v: np.ndarray, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """The two polygons either side of the diagonal between vertices i and j."""
    m = len(v)
    one = v[[(i + k) % m for k in range((j - i) % m + 1)]]
    two = v[[(j + k) % m for k in range((i - j) % m + 1)]]
    return _drop_straight(one), _drop_straight(two)


def _best_cut(v: np.ndarray, reflex: np.ndarray):
    """The best cut resolving a reflex corner (largest `_diagonal_keys` key; ties: the first
    corner, then the lowest vertex): (polygon, i, j) where polygon is ``v`` itself or ``v``
    with a new vertex where the extension of an edge at i meets the far side; or None."""
    m = len(v)
    is_reflex = np.zeros(m, dtype=bool)
    is_reflex[reflex] = True
    scale = max(_scale(v), 1.0)
    best = None
    every = np.arange(m)
    for r in (int(x) for x in reflex):
        options = []
        ok, key = _diagonal_keys(v, r, every, is_reflex)
        options += [((int(key[0][j]), float(key[1][j]), float(key[2][j])), v, r, j)
                    for j in np.flatnonzero(ok)]
        # The extension of each edge at r: it resolves r with one straight corner.
        for w in (v[r] - v[r - 1], v[r] - v[(r + 1) % m]):
            hit = _ray_hit(v, r, w)
            if hit is None:
                continue
            e, point = hit
            if min(np.linalg.norm(v[e] - point), np.linalg.norm(v[(e + 1) % m] - point)) \
                    <= _SNAP * scale:
                continue  # ends at a vertex: one of the diagonals above
            poly = np.insert(v, e + 1, point, axis=0)
            i = r + 1 if r > e else r
            ok, key = _diagonal_keys(poly, i, np.array([e + 1]),
                                     np.insert(is_reflex, e + 1, False))
            if ok[0]:
                options.append(((int(key[0][0]), float(key[1][0]), float(key[2][0])), poly, i, e + 1))
        for option in options:
            if best is None or option[0] > best[0]:
                best = option
    return None if best is None else best[1:]


def _quad_cut(v: np.ndarray) -> tuple[int, int]:
    """For a convex polygon of more than 4 vertices: the diagonal (i, i + 3) that cuts off a
    quadrilateral with the widest smallest corner (ties: the lowest i)."""
    m = len(v)
    best_key, best = -math.inf, (0, 3)
    for i in range(m):
        parts = _split_at(v, i, (i + 3) % m)
        key = min(_smallest_angle(p) for p in parts)
        if key > best_key + 1e-12:
            best_key, best = key, (i, (i + 3) % m)
    return best


def _smallest_angle(v: np.ndarray) -> float:
    m = len(v)
    return min(_ccw_angle(v[(i + 1) % m] - v[i], v[i - 1] - v[i]) for i in range(m))


def _triangles(v: np.ndarray) -> list[np.ndarray]:
    """The polygon's constrained Delaunay triangles (shapely), counter-clockwise: the fallback
    should a cut not be found."""
    tris = shapely.constrained_delaunay_triangles(ShapelyPolygon(v))
    return [orient_ccw(np.asarray(t.exterior.coords)[:-1]) for t in tris.geoms]


def _merge_pieces(pieces: list[np.ndarray]) -> list[np.ndarray]:
    """Hertel-Mehlhorn-style pass: join two pieces that share a whole edge while the union is
    still convex with at most four vertices."""
    merged = True
    while merged:
        merged = False
        for a in range(len(pieces)):
            for b in range(a + 1, len(pieces)):
                union = _join(pieces[a], pieces[b])
                if union is not None and len(union) <= 4 and is_convex(union):
                    pieces[a] = union
                    del pieces[b]
                    merged = True
                    break
            if merged:
                break
    return pieces


def _join(p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """The union of two CCW polygons sharing an edge (p's edge i, i+1 is q's edge j+1, j)."""
    n, m = len(p), len(q)
    for i in range(n):
        for j in range(m):
            if np.array_equal(p[i], q[(j + 1) % m]) and np.array_equal(p[(i + 1) % n], q[j]):
                ring = [p[(i + 1 + k) % n] for k in range(n)]  # p from i+1 round to i
                ring += [q[(j + 2 + k) % m] for k in range(m - 2)]  # q strictly between
                return _drop_straight(np.array(ring))
    return None


def convex_decomposition(vertices) -> tuple[np.ndarray, ...]:
    """Split a simple polygon into strictly convex pieces of 3 or 4 vertices.

    The pieces are the MPC's obstacle slot shape. A strictly convex polygon of 3 or 4 vertices
    is returned as itself (``orient_ccw``). Otherwise, straight corners are dropped and each
    reflex corner is resolved by a cut: a diagonal to another vertex or the extension of one of
    its edges to the far side (a new vertex there), choosing the cut that resolves the most
    reflex corners, then the one whose new corners are widest (up to a right angle: the
    padded pieces then have no long mitre spikes; an L or a comb of rectangles is cut into
    rectangles), then the shortest. Convex pieces of more than 4 vertices have quadrilaterals
    cut off (the fewest pieces: ceil((m - 2) / 2)). Last, pieces sharing a whole edge are
    joined where the union stays convex with at most 4 vertices. Deterministic.

    Parameters
    ----------
    vertices : array_like, shape (m, 2)
        A simple polygon (``check_simple_polygon``), either orientation.

    Returns
    -------
    tuple of np.ndarray, each shape (3, 2) or (4, 2)
        Counter-clockwise, strictly convex, interiors disjoint, union the polygon.

    Raises
    ------
    ValueError
        If the vertices are not a simple polygon.
    """
    v = _checked_vertices(vertices, "convex_decomposition")
    return tuple(p.copy() for p in _decomposition(_polygon_key(v)))


@lru_cache(maxsize=256)
def _decomposition(key: tuple) -> tuple[np.ndarray, ...]:
    """`convex_decomposition` of one polygon (its vertices as a tuple), cached: the loader
    checks each shape, then the map builders take them; read-only arrays."""
    v = np.array(key, dtype=float)
    problem = check_simple_polygon(v)
    if problem is not None:
        raise ValueError(f"convex_decomposition: {problem}")
    if np.array_equal(v[0], v[-1]):
        v = v[:-1]
    v = orient_ccw(v)
    pieces = _decompose(v)
    for piece in pieces:
        piece.setflags(write=False)
    return pieces


def _decompose(v: np.ndarray) -> tuple[np.ndarray, ...]:
    """The pieces of a simple CCW polygon (see `convex_decomposition`)."""
    if len(v) <= 4 and is_convex(v):
        return (v,)
    pieces, todo = [], [_drop_straight(v)]
    while todo:
        p = todo.pop(0)
        reflex = np.flatnonzero(_turns(p) < -_straight_tol(p))
        if len(reflex) == 0:
            if len(p) <= 4:
                pieces.append(p)
            else:
                todo.extend(_split_at(p, *_quad_cut(p)))
            continue
        cut = _best_cut(p, reflex)
        if cut is None:  # not expected for a simple polygon; triangles always exist
            pieces.extend(_triangles(p))
            continue
        poly, i, j = cut
        todo.extend(_split_at(poly, i, j))
    return tuple(_merge_pieces(pieces))


def convex_hull_ccw(vertices) -> np.ndarray:
    """The strictly convex hull of a polygon's vertices, counter-clockwise; a strictly convex
    polygon is returned as ``orient_ccw`` of itself (same first vertex)."""
    v = _checked_vertices(vertices, "convex_hull_ccw")
    if is_convex(v):
        return orient_ccw(v)
    pts = sorted(set(map(tuple, v.tolist())))
    tol = _EPS * max(_scale(v), 1.0) ** 2

    def chain(points):
        out: list = []
        for p in points:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= tol:
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return _drop_straight(np.array(lower[:-1] + upper[:-1], dtype=float))


def boundary_notches(boundary) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """A simple boundary polygon as its convex hull minus notches.

    Returns
    -------
    hull : np.ndarray, shape (h, 2)
        ``convex_hull_ccw(boundary)``; the boundary itself when it is strictly convex.
    notches : tuple of np.ndarray
        The pieces of hull minus boundary, each a simple polygon (counter-clockwise) made of the
        boundary's own vertices: a run of boundary vertices strictly inside the hull and the
        hull chord that closes it. Empty for a convex boundary. Interiors are disjoint from
        each other and from the boundary; hull = boundary + notches exactly.
    """
    v = orient_ccw(_checked_vertices(boundary, "boundary_notches"))
    if np.array_equal(v[0], v[-1]):
        v = v[:-1]
    hull = convex_hull_ccw(v)
    m, h = len(v), len(hull)
    tol = _EPS * max(_scale(v), 1.0) ** 2
    on_hull = []
    for k in range(m):
        for e in range(h):
            a, b = hull[e], hull[(e + 1) % h]
            if abs(_cross(a, b, v[k])) <= tol and np.dot(v[k] - a, v[k] - b) <= 0:
                on_hull.append(k)
                break
    notches = []
    for n, i in enumerate(on_hull):
        j = on_hull[(n + 1) % len(on_hull)]
        if (j - i) % m > 1:
            notches.append(orient_ccw(v[[(i + k) % m for k in range((j - i) % m + 1)]]))
    return hull, tuple(notches)


@dataclass(frozen=True, eq=False)
class HarborPieces:
    """A harbor as convex pieces of 3 or 4 vertices (``convex_pieces``).

    Attributes
    ----------
    hull : np.ndarray, shape (h, 2)
        The boundary's convex hull, counter-clockwise: the MPC's boundary half-spaces.
    notches : tuple of np.ndarray
        Hull minus boundary (`boundary_notches`): water the boundary leaves out.
    pieces : tuple of np.ndarray
        Strictly convex, counter-clockwise, 3 or 4 vertices: every obstacle's pieces in obstacle
        order, then every notch's.
    owner : tuple of (str, int)
        Per piece: ``("obstacle", i)`` for ``harbor.obstacles[i]``, ``("notch", k)`` for
        ``notches[k]``.
    """

    hull: np.ndarray
    notches: tuple[np.ndarray, ...]
    pieces: tuple[np.ndarray, ...]
    owner: tuple[tuple[str, int], ...]

    def of_obstacle(self, i: int) -> tuple[np.ndarray, ...]:
        """The pieces of ``harbor.obstacles[i]``."""
        return tuple(p for p, o in zip(self.pieces, self.owner) if o == ("obstacle", i))


def convex_pieces(harbor: HarborShape) -> HarborPieces:
    """The harbor's obstacles and boundary notches as convex pieces (cached per shape).

    ``harbor.obstacles`` keep the original shapes: clearance is measured on them, and on the
    real boundary. The pieces are what the MPC's static slots take.
    """
    key = (_polygon_key(harbor.boundary), tuple(_polygon_key(o) for o in harbor.obstacles))
    return _convex_pieces(key)


def _polygon_key(poly) -> tuple:
    return tuple((float(x), float(y)) for x, y in np.asarray(poly, dtype=float).reshape(-1, 2))


@lru_cache(maxsize=64)
def _convex_pieces(key) -> HarborPieces:
    boundary, obstacles = key
    hull, notches = boundary_notches(boundary)
    pieces, owner = [], []
    for kind, shapes in (("obstacle", obstacles), ("notch", notches)):
        for i, shape in enumerate(shapes):
            for piece in _decomposition(_polygon_key(shape)):
                pieces.append(piece)
                owner.append((kind, i))
    for a in (hull, *notches):
        a.setflags(write=False)
    return HarborPieces(hull=hull, notches=notches, pieces=tuple(pieces), owner=tuple(owner))
